"""The light map's resolution where the light needs it (rbvk.bake.refinement), end to
end: a point light 10 cm in front of a 4 m wall, its hot spot about 3 default texels
wide, baked with the CLI's defaults and rendered, against the analytic irradiance
I cos(theta) / d^2 (nothing else reflects, so that is the whole answer)."""
from __future__ import annotations

import math

import numpy as np
import pytest

SIZE = 64  # pixels a side; the view covers the wall exactly
DEPTH = 2.0
LIGHT = np.array([0.3, 0.2, -DEPTH + 0.1])
RADIUS, RADIANCE, ALBEDO = 0.02, 200.0, 0.5

# A 90-degree camera at the origin looking down -z: at DEPTH it sees the 4 m wall exactly
# (tests/bake/test_gathered_refinement.py views its wall with it too).
VIEW = '''#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Camera "Cam"
{
    float focalLength = 10
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
}
'''

STAGE = VIEW + f'''def Mesh "Wall" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, -2, -2), (2, -2, -2), (2, 2, -2), (-2, 2, -2)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}}
def Scope "Looks"
{{
    def Material "M"
    {{
        token outputs:surface.connect = </Looks/M/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = ({ALBEDO}, {ALBEDO}, {ALBEDO})
            token outputs:surface
        }}
    }}
}}
def SphereLight "Bulb"
{{
    float inputs:intensity = {RADIANCE}
    float inputs:radius = {RADIUS}
    bool treatAsPoint = 1
    double3 xformOp:translate = ({LIGHT[0]}, {LIGHT[1]}, {LIGHT[2]})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
'''


def analytic_image(supersample: int = 8) -> np.ndarray:
    """Each pixel's mean wall radiance albedo / pi * pi r^2 L cos / d^2 over its square."""
    s = (np.arange(SIZE * supersample) + 0.5) / supersample
    x = DEPTH * (2 * s / SIZE - 1)
    y = -DEPTH * (2 * s / SIZE - 1)
    px, py = np.meshgrid(x, y)
    v = LIGHT - np.stack([px, py, np.full_like(px, -DEPTH)], axis=-1)
    d2 = (v * v).sum(axis=-1)
    e = math.pi * RADIUS ** 2 * RADIANCE * v[..., 2] / np.sqrt(d2) / d2
    radiance = ALBEDO / math.pi * e
    return radiance.reshape(SIZE, supersample, SIZE, supersample).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def bakes(tmp_path_factory):
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    folder = tmp_path_factory.mktemp("refine")
    src = folder / "wall.usda"
    src.write_text(STAGE)
    default_texel = 2 * math.sqrt(8) / 128  # the scene's default: 1/128 of its bounding sphere's diameter
    refined = bake_stage(src, BakeOptions(output=folder / "refined.usda"))
    fixed = bake_stage(src, BakeOptions(output=folder / "fixed.usda", texel_size=default_texel))
    return refined, fixed


def test_refinement_takes_the_hot_spot_error_down_and_the_estimate_follows(device, commands, bakes):
    """The default bake puts finer texels on the wall (4x the texels, the budget) and its
    render is at least 3x closer to the analytic image than the same bake at the default
    texel size given explicitly (kept as given); each printed estimate is within 1.5x of
    its measured error (here the error is all resolution: a point light has no noise)."""
    from rbvk.render.offline import render_baked

    want = analytic_image()
    errors = {}
    for name, summary in zip(("refined", "fixed"), bakes):
        image = render_baked(device, commands, summary.output, "/Cam", SIZE, SIZE).astype(np.float64)[..., 0]
        errors[name] = float(np.sqrt(np.mean((image - want) ** 2)) / want.mean())
        assert 1 / 1.5 <= summary.error / errors[name] <= 1.5, (name, summary.error, errors[name])
    refined, fixed = bakes
    assert refined.texels > 3 * fixed.texels
    assert errors["refined"] < errors["fixed"] / 3, errors


def grid_stage(quads: int) -> str:
    """STAGE with its wall made of quads x quads faces (one mesh, the same square)."""
    edge = np.linspace(-2, 2, quads + 1)
    points = ", ".join(f"({x:g}, {y:g}, -2)" for y in edge for x in edge)
    faces = [(j * (quads + 1) + i, j * (quads + 1) + i + 1, (j + 1) * (quads + 1) + i + 1, (j + 1) * (quads + 1) + i)
             for j in range(quads) for i in range(quads)]
    indices = ", ".join(str(k) for f in faces for k in f)
    return STAGE.replace("int[] faceVertexCounts = [4]", f"int[] faceVertexCounts = [{', '.join(['4'] * len(faces))}]") \
        .replace("int[] faceVertexIndices = [0, 1, 2, 3]", f"int[] faceVertexIndices = [{indices}]") \
        .replace("point3f[] points = [(-2, -2, -2), (2, -2, -2), (2, 2, -2), (-2, 2, -2)]", f"point3f[] points = [{points}]")


def test_a_large_mesh_is_refined_only_where_its_light_varies(device, commands, bakes, tmp_path):
    """The same wall as 8 x 8 faces of one mesh: the refinement scales patches of it
    (rbvk.bake.patches), so the faces around the hot spot get the finest texels. For the
    same texel budget as the whole wall's refinement, the render is over twice as close
    to the analytic image as that one's (about 10x closer than the default texels'), and
    the estimate still follows within 1.5x."""
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked

    src = tmp_path / "grid.usda"
    src.write_text(grid_stage(8))
    grid = bake_stage(src, BakeOptions(output=tmp_path / "grid_baked.usda"))
    want = analytic_image()
    errors = {}
    for name, summary in zip(("grid", "refined", "fixed"), (grid,) + tuple(bakes)):
        image = render_baked(device, commands, summary.output, "/Cam", SIZE, SIZE).astype(np.float64)[..., 0]
        errors[name] = float(np.sqrt(np.mean((image - want) ** 2)) / want.mean())
    refined, fixed = bakes
    assert 1 / 1.5 <= grid.error / errors["grid"] <= 1.5, (grid.error, errors)
    assert errors["grid"] < errors["fixed"] / 3, errors
    assert errors["grid"] < errors["refined"] / 2, errors
    assert grid.texels <= 1.05 * refined.texels, (grid.texels, refined.texels, fixed.texels)


def zoomed_stage(half_width: float) -> str:
    """STAGE with its camera moved in front of the light, seeing 2 half_width metres of
    the wall around the hot spot."""
    focal = 10 * DEPTH / half_width
    return STAGE.replace(
        "    float focalLength = 10\n",
        f"    float focalLength = {focal:g}\n    double3 xformOp:translate = ({LIGHT[0]}, {LIGHT[1]}, 0)\n"
        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n')


def zoomed_analytic_image(half_width: float, supersample: int = 8) -> np.ndarray:
    s = (np.arange(SIZE * supersample) + 0.5) / supersample
    x = LIGHT[0] + half_width * (2 * s / SIZE - 1)
    y = LIGHT[1] - half_width * (2 * s / SIZE - 1)
    px, py = np.meshgrid(x, y)
    v = LIGHT - np.stack([px, py, np.full_like(px, -DEPTH)], axis=-1)
    d2 = (v * v).sum(axis=-1)
    radiance = ALBEDO / math.pi * math.pi * RADIUS ** 2 * RADIANCE * v[..., 2] / np.sqrt(d2) / d2
    return radiance.reshape(SIZE, supersample, SIZE, supersample).mean(axis=(1, 3))


def test_the_estimate_is_of_what_the_camera_sees(device, commands, tmp_path):
    """The same light map seen whole and from close in front of its hot spot, at the
    default texel size (no refinement) and direct light only (a point light: no noise,
    the error is all resolution). Seen whole, the image's mean is low (most of the 4 m
    wall is dark) and the hot spot's lookup error is 30 % of it; the close view is mostly
    hot spot, its mean high, its error 7 %. The estimate weighs texels by the camera's
    view (rbvk.bake.view_weights) and follows both within 1.5x; weighed by area
    (--error-camera none) it is one figure, 35 %, for both."""
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked

    texel = 2 * math.sqrt(8) / 128
    out = {}
    for name, text, want in (("whole", STAGE, analytic_image()),
                             ("close", zoomed_stage(0.3), zoomed_analytic_image(0.3))):
        src = tmp_path / f"{name}.usda"
        src.write_text(text)
        summaries = [bake_stage(src, BakeOptions(output=tmp_path / f"{name}_{cam}.usda", texel_size=texel, bounces=0,
                                                 error_camera=cam)) for cam in ("all", "none")]
        image = render_baked(device, commands, summaries[0].output, "/Cam", SIZE, SIZE).astype(np.float64)[..., 0]
        measured = float(np.sqrt(np.mean((image - want) ** 2)) / want.mean())
        out[name] = (measured, summaries[0].error, summaries[1].error)
    for name, (measured, seen, area) in out.items():
        assert 1 / 1.5 <= seen / measured <= 1.5, (name, out)
    assert out["whole"][0] > 2 * out["close"][0], out  # the views differ ...
    assert out["close"][2] > 2 * out["close"][0], out  # ... which area weights miss
