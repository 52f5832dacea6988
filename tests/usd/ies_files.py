"""Small IES LM-63 files written by the tests (nothing fetched): a writer and profiles."""
from __future__ import annotations

import numpy as np


def ies_text(vertical, horizontal, candela, *, multiplier: float = 1.0, ballast: float = 1.0,
             kind: int = 1, tilt: str = "NONE", header: str = "IESNA:LM-63-2002", per_line: int = 7) -> str:
    """The text of an LM-63 file with these angles (degrees) and candela[h][v] (before the
    multiplier), numbers wrapped `per_line` to a line as real files are."""
    vertical, horizontal = np.asarray(vertical, float), np.asarray(horizontal, float)
    candela = np.asarray(candela, float).reshape(len(horizontal), len(vertical))

    def rows(values):
        values = [f"{v:.9g}" for v in np.ravel(values)]
        return "\n".join(" ".join(values[i:i + per_line]) for i in range(0, len(values), per_line))

    return "\n".join([
        header,
        "[TEST] written by rbvk's tests",
        "[MANUFAC] none",
        f"TILT={tilt}",
        f"1 -1 {multiplier:.9g} {len(vertical)} {len(horizontal)} {kind} 2 0.1 0.2 0.05",
        f"{ballast:.9g} 1 40",
        rows(vertical),
        rows(horizontal),
        *(rows(row) for row in candela),
    ]) + "\n"


def write_ies(path, *args, **kwargs):
    path.write_text(ies_text(*args, **kwargs))
    return path


def downlight(n_h: int = 5, top: float = 90.0):
    """A downlight over vertical 0..`top`, bilaterally symmetric (horizontal 0..180):
    brightest straight down, its width varying with the horizontal angle."""
    vertical = np.array([0, 10, 25, 40, 55, 70, 80, 90.0])
    vertical = vertical[vertical <= top]
    horizontal = np.linspace(0, 180, n_h)
    v, h = np.meshgrid(vertical, horizontal)
    # one value at the nadir, whatever the horizontal angle (the pole is one direction)
    candela = 400 * np.cos(np.radians(v)) ** 2 * (1 + 0.9 * np.sin(np.radians(v)) * np.cos(np.radians(2 * h))) + 20
    return vertical, horizontal, candela


def downlight_prim(file: str, height: float, intensity: float) -> str:
    """A treatAsPoint SphereLight prim `height` m over the origin, aimed down, with the IES
    profile `file` turned 30 degrees about its axis (a downlight() profile's width then
    varies across the floor)."""
    return f"""def SphereLight "Downlight" (
    prepend apiSchemas = ["ShapingAPI"]
)
{{
    float inputs:intensity = {intensity}
    float inputs:radius = 0.02
    bool treatAsPoint = 1
    asset inputs:shaping:ies:file = @{file}@
    float3 xformOp:rotateXYZ = (-90, 0, 30)
    double3 xformOp:translate = (0, {height}, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
"""
