"""Rendering: the offline view of a bake (rbvk render)."""
