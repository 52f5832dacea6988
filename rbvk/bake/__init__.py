"""Light-map baking on ray-bundles: atlas layout, radiance exchange, bounces.

Called, the package is the Python API's bake (rbvk.api.bake): `rbvk.bake("scene.usda")`."""
from .._callable import make_callable

make_callable(__name__, "bake")
