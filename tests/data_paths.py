"""Where the shared test assets are: the public UsdLux test scenes (CC BY 4.0) live in
the workspace's shared/ folder beside the checkout, not in the repository;
RBVK_LUXTEST overrides. Tests that need them skip, naming the path, when absent."""
from __future__ import annotations

import os
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent


def luxtest_dir() -> Path:
    candidates = [os.environ.get("RBVK_LUXTEST"), _ROOT.parent / "shared" / "scenes" / "luxtest",
                  Path("/work/shared/scenes/luxtest")]
    for c in candidates:
        if c and Path(c).exists():
            return Path(c)
    return _ROOT.parent / "shared" / "scenes" / "luxtest"


LUXTEST = luxtest_dir()
