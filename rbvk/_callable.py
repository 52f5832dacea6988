"""Packages that are also the API's calls: `rbvk.bake(...)` and `rbvk.render(...)` (rbvk/api.py)
are the packages rbvk.bake and rbvk.render called, so the one name serves both, whichever
was imported first."""
from __future__ import annotations

import sys
import types


def make_callable(name: str, call: str) -> None:
    """Let the module `name` be called as rbvk.api's function `call`."""

    class CallableModule(types.ModuleType):
        def __call__(self, *args, **kwargs):
            from . import api

            return getattr(api, call)(*args, **kwargs)

    CallableModule.__call__.__doc__ = f"rbvk.api.{call}: see its docstring."
    sys.modules[name].__class__ = CallableModule
