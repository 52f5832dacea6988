"""Rendering: the offline view of a bake (rbvk render).

Called, the package is the Python API's render (rbvk.api.render): `rbvk.render(stage, "/Camera")`."""
from .._callable import make_callable

make_callable(__name__, "render")
