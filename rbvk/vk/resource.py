"""Base class for explicitly owned Vulkan objects, with live-object counting."""
from __future__ import annotations

import logging
from collections import Counter
from typing import ClassVar

log = logging.getLogger("rbvk.vk")

#: Live wrapper objects by class name, for leak tests and `rbvk info --debug`.
LIVE: Counter[str] = Counter()


class Resource:
    """Owns one Vulkan handle (or a group of them).

    Subclasses implement `_release()`; `destroy()` is idempotent: the handle is swapped to
    None before releasing, so a second call (or the device's teardown) does nothing.
    The garbage collector is never relied on: `__del__` only warns about a leak.
    """

    kind: ClassVar[str] = "resource"

    def __init__(self, device, name: str, owned: bool = False):
        # `owned` parts (a buffer's memory) are destroyed by their owner, not by the
        # device's teardown, so the reverse-order sweep never frees memory under a buffer.
        self.device = device
        self.name = name
        self.handle = None
        LIVE[type(self).__name__] += 1
        self._counted = True
        self._registered = device is not None and not owned
        if self._registered:
            device._register(self)

    def _release(self, handle) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def alive(self) -> bool:
        return self._counted

    def destroy(self) -> None:
        if not self._counted:
            return
        handle, self.handle = self.handle, None
        self._counted = False
        LIVE[type(self).__name__] -= 1
        if self._registered:
            self.device._unregister(self)
        if handle is not None:
            self._release(handle)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()

    def __del__(self):
        if getattr(self, "_counted", False) and LIVE is not None:
            log.warning("leaked %s %r: destroy() was never called", type(self).__name__, self.name)

    def __repr__(self) -> str:
        state = "alive" if self._counted else "destroyed"
        return f"<{type(self).__name__} {self.name!r} {state}>"
