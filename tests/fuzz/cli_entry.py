"""`python tests/fuzz/cli_entry.py ARGS...` runs `rbvk ARGS...` from this checkout.

The fuzz corpus needs each case in its own process (a crash, hang or leak of one case
must not reach the next), and the checkout's sources, not whatever `rbvk` is installed;
tests/conftest.py holds the package-dir mapping and turns validation on.
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import tests.conftest  # noqa: E402,F401 - maps rbvk.cli and rbvk.usd_io onto cli/ and usd_io/

from rbvk.cli.main import main  # noqa: E402

if __name__ == "__main__":
    main(prog_name="rbvk")
