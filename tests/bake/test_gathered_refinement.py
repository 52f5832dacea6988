"""The gathered light's own resolution (rbvk.bake.refinement.gathered_scales and
rbvk.bake.pipeline._exchange_again), end to end: an emissive shelf, a 1 m x 10 cm strip
2 cm from a 4 m wall, glowing downwards, is the only source, so all the wall's light is
gathered by the exchange; under the shelf it rises from 0 to its peak within a few
default texels, on a panel of the wall much smaller than the scene. Baked with the CLI's defaults and rendered, against Lambert's closed
form for a polygon's irradiance (nothing else reflects: the shelf is black apart from
its emission)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.bake.test_refinement_bake import VIEW

SIZE = 64  # pixels a side; the view covers the wall exactly
DEPTH = 2.0
SHELF_Y, SHELF_X = 0.3, (-0.5, 0.5)
SHELF_Z = (-DEPTH + 0.02, -DEPTH + 0.12)
EMISSION, ALBEDO = 10.0, 0.5
# The wall is two meshes: a panel around the shelf, where the light varies, and the rest
# (a frame around it): only a mesh much smaller than the scene can have its gathered
# light refined at the default bundles' cost (rbvk.bake.refinement.gathered_scales).
PANEL_X, PANEL_Y = (-0.7, 0.7), (-0.3, 0.5)
FRAME = [(-2, 2, PANEL_Y[1], 2), (-2, 2, -2, PANEL_Y[0]), (-2, PANEL_X[0], *PANEL_Y), (PANEL_X[1], 2, *PANEL_Y)]

STAGE = VIEW + f'''def Mesh "Panel" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [({PANEL_X[0]}, {PANEL_Y[0]}, -2), ({PANEL_X[1]}, {PANEL_Y[0]}, -2), ({PANEL_X[1]}, {PANEL_Y[1]}, -2), ({PANEL_X[0]}, {PANEL_Y[1]}, -2)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/Wall>
}}
def Mesh "Wall" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    int[] faceVertexCounts = [4, 4, 4, 4]
    int[] faceVertexIndices = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]
    point3f[] points = [{", ".join(f"({x:g}, {y:g}, -2)" for x0, x1, y0, y1 in FRAME for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))}]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/Wall>
}}
def Mesh "Shelf" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [{", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in (
        (SHELF_X[0], SHELF_Y, SHELF_Z[0]), (SHELF_X[1], SHELF_Y, SHELF_Z[0]), (SHELF_X[1], SHELF_Y, SHELF_Z[1]),
        (SHELF_X[0], SHELF_Y, SHELF_Z[1])))}]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/Shelf>
}}
def Scope "Looks"
{{
    def Material "Wall"
    {{
        token outputs:surface.connect = </Looks/Wall/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = ({ALBEDO}, {ALBEDO}, {ALBEDO})
            token outputs:surface
        }}
    }}
    def Material "Shelf"
    {{
        token outputs:surface.connect = </Looks/Shelf/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0, 0, 0)
            color3f inputs:emissiveColor = ({EMISSION}, {EMISSION}, {EMISSION})
            token outputs:surface
        }}
    }}
}}
'''


def shelf_corners() -> np.ndarray:
    """The shelf's corners in the stage's order (its normal faces down, -y)."""
    (x0, x1), (z0, z1), y = SHELF_X, SHELF_Z, SHELF_Y
    return np.array([(x0, y, z0), (x1, y, z0), (x1, y, z1), (x0, y, z1)])


def polygon_irradiance(points: np.ndarray, normal: np.ndarray, corners: np.ndarray, radiance: float) -> np.ndarray:
    """Lambert's formula: E = L / 2 |sum_i theta_i n . unit(v_i x v_i+1)|, v_i the
    corners seen from each point (n, 3), theta_i the angle between consecutive ones."""
    v = corners[None, :, :] - points[:, None, :]
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    w = np.roll(v, -1, axis=1)
    cross = np.cross(v, w)
    theta = np.arctan2(np.linalg.norm(cross, axis=-1), (v * w).sum(axis=-1))
    gamma = cross / np.maximum(np.linalg.norm(cross, axis=-1, keepdims=True), 1e-300)
    return radiance / 2 * np.abs((theta * (gamma @ normal)).sum(axis=1))


def wall_points(supersample: int) -> np.ndarray:
    s = (np.arange(SIZE * supersample) + 0.5) / supersample
    px, py = np.meshgrid(DEPTH * (2 * s / SIZE - 1), -DEPTH * (2 * s / SIZE - 1))
    return np.stack([px, py, np.full_like(px, -DEPTH)], axis=-1)


def analytic_image(supersample: int = 8) -> np.ndarray:
    """Each pixel's mean wall radiance albedo / pi E over its square (0 above the shelf,
    which sees only its back)."""
    points = wall_points(supersample)
    e = polygon_irradiance(points.reshape(-1, 3), np.array([0.0, 0.0, 1.0]), shelf_corners(), EMISSION)
    e = np.where(points.reshape(-1, 3)[:, 1] < SHELF_Y, e, 0.0)
    radiance = ALBEDO / math.pi * e.reshape(points.shape[:2])
    return radiance.reshape(SIZE, supersample, SIZE, supersample).mean(axis=(1, 3))


def off_the_shelf(supersample: int = 8) -> np.ndarray:
    """(SIZE, SIZE) pixels no part of which sees the shelf (the metric leaves out emitters
    seen directly): where the camera ray to a wall point crosses the shelf's plane."""
    points = wall_points(supersample)
    at = points * (SHELF_Y / points[..., 1:2])  # the ray from the camera (origin) at the shelf's height
    inside = (at[..., 0] >= SHELF_X[0]) & (at[..., 0] <= SHELF_X[1]) & (at[..., 2] >= SHELF_Z[0]) \
        & (at[..., 2] <= SHELF_Z[1]) & (points[..., 1] > SHELF_Y)
    seen = inside.reshape(SIZE, supersample, SIZE, supersample).any(axis=(1, 3))
    return ~seen


def test_lamberts_formula_against_quadrature():
    """The reference itself: Lambert's closed form against a midpoint quadrature of
    L cos cos / r^2 over the shelf, just under it and further down beside it."""
    corners = shelf_corners()
    n = 1000
    gx, gz = np.meshgrid(np.linspace(*SHELF_X, n + 1)[:-1] + 0.5 / n * (SHELF_X[1] - SHELF_X[0]),
                         np.linspace(*SHELF_Z, n + 1)[:-1] + 0.5 / n * (SHELF_Z[1] - SHELF_Z[0]))
    shelf = np.stack([gx.ravel(), np.full(gx.size, SHELF_Y), gz.ravel()], axis=1)
    cell = (SHELF_X[1] - SHELF_X[0]) * (SHELF_Z[1] - SHELF_Z[0]) / n ** 2
    for p in (np.array([0.1, SHELF_Y - 0.05, -DEPTH]), np.array([0.7, SHELF_Y - 0.4, -DEPTH])):
        d = shelf - p
        r2 = (d * d).sum(axis=1)
        cos_wall, cos_shelf = d[:, 2] / np.sqrt(r2), d[:, 1] / np.sqrt(r2)  # normals +z and -y
        quad = EMISSION * (cos_wall * cos_shelf / r2).sum() * cell
        closed = polygon_irradiance(p[None], np.array([0.0, 0.0, 1.0]), corners, EMISSION)[0]
        assert closed == pytest.approx(quad, rel=1e-3)


@pytest.fixture(scope="module")
def bakes(tmp_path_factory):
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    folder = tmp_path_factory.mktemp("gathered")
    src = folder / "shelf.usda"
    src.write_text(STAGE)
    default_texel = 2 * math.sqrt(8) / 128  # the scene's default: 1/128 of its bounding sphere's diameter
    quick = dict(target_error=0.03, directions=4096)  # the refinement's goal: half of 3 %
    refined = bake_stage(src, BakeOptions(output=folder / "refined.usda", **quick))
    fixed = bake_stage(src, BakeOptions(output=folder / "fixed.usda", texel_size=default_texel, **quick))
    return refined, fixed


def test_the_gathered_light_gets_finer_texels_where_it_varies(device, commands, bakes):
    """The bake at the default texel size runs the exchange again on finer panel texels
    (it has no direct light to refine by), and its render is closer to Lambert's image
    than the same bake at the default texel size given explicitly (kept as given):
    9.6 % against 14.3 % when written. Each printed estimate errs high, within 3x: this
    bake is noisy (a 4096-direction cap on a small emitter) and the render's 64^2 pixels,
    each over about two texels, average part of the texel noise the chains' spread counts
    (the headline's 512^2 pixels do not)."""
    from rbvk.render.offline import render_baked

    want = analytic_image()
    mask = off_the_shelf()
    errors = {}
    for name, summary in zip(("refined", "fixed"), bakes):
        image = render_baked(device, commands, summary.output, "/Cam", SIZE, SIZE).astype(np.float64)[..., 0]
        errors[name] = float(np.sqrt(np.mean((image - want)[mask] ** 2)) / want[mask].mean())
    refined, fixed = bakes
    assert errors["refined"] < errors["fixed"] / 1.3, errors
    assert refined.texels > 1.5 * fixed.texels
    for name, summary in zip(("refined", "fixed"), bakes):
        assert 1 / 1.5 <= summary.error / errors[name] <= 3.0, (name, summary.error, errors)
