"""Light-map baking on ray-bundles: atlas layout, radiance exchange, bounces."""
