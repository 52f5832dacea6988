"""Ray-bundle geometry: projection frames and bundle direction sets (pure numpy)."""
