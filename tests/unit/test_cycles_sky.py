"""bench_references.usdlux_sky: what UsdLux says a stage's DistantLights and DomeLight give,
which cycles_bake.py sets in place of Blender's importer conversion (a sun of intensity 3
with `normalize` on came through as strength 12, and the bench's world dropped the dome)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_references import usdlux_sky  # noqa: E402

STAGE = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def DistantLight "Sun"
{
    float inputs:angle = 0.53
    float inputs:intensity = 3
    bool inputs:normalize = %s
    color3f inputs:color = (1, 0.95, 0.85)
}
def DomeLight "Sky"
{
    float inputs:intensity = 0.25
    float inputs:exposure = 1
    color3f inputs:color = (0.6, 0.75, 1)
}
"""


@pytest.mark.parametrize("normalize", [True, False])
def test_the_sun_is_its_spec_irradiance_and_the_dome_its_radiance(tmp_path, normalize):
    path = tmp_path / "sky.usda"
    path.write_text(STAGE % ("1" if normalize else "0"))
    sky = usdlux_sky(path)
    # normalized: intensity is the illuminance; otherwise the radiance over a cone of
    # half-angle 0.265 degrees, whose irradiance is L pi sin^2(theta)
    cone = 1.0 if normalize else math.pi * math.sin(math.radians(0.53) / 2) ** 2
    assert sky["suns"]["Sun"] == pytest.approx([3 * cone, 2.85 * cone, 2.55 * cone], rel=1e-6)
    assert sky["dome"] == pytest.approx([0.6 * 0.5, 0.75 * 0.5, 1.0 * 0.5], rel=1e-6)  # 0.25 x 2^exposure
