"""`rbvk render --samples N` of a bake (rbvk.render.offline, rbvk.render.pixel_samples):
each pixel the box-filtered mean over its square, against analytic coverage.

The stages are black emissive quads seen from a camera at the origin looking down -Z
with a 90-degree view (window [-1, 1] at distance 1), so a pixel's red is its covered
fraction and nothing else; pixel (i, j) is the square [i, i + 1] x [j, j + 1] of the
image (x right, y down), its centre at +0.5."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.render.pixel_samples import DEFAULT_SAMPLES, pixel_samples, sample_grid, shifted_projection
from rbvk.vk.errors import RbvkError

SIZE = 32  # pixels a side
DEPTH = 2.0  # the quads' distance from the camera (m)

CAMERA = '''def Camera "Cam"
{
    float focalLength = 10
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
}
'''


def world(px, py):
    """The point at image position (px, py) on the plane z = -DEPTH."""
    return (DEPTH * (2 * px / SIZE - 1), -DEPTH * (2 * py / SIZE - 1), -DEPTH)


def emissive_polygon(name: str, corners_px, texture: str | None = None) -> str:
    """A convex polygon (corners in image pixels) with black diffuse and emission 1 (or an
    emissive texture of st = image position / SIZE, t up)."""
    pts = ", ".join("({:.9g}, {:.9g}, {:.9g})".format(*world(*c)) for c in corners_px)
    st = ", ".join(f"({c[0] / SIZE:.9g}, {1 - c[1] / SIZE:.9g})" for c in corners_px)
    if texture is None:
        emission, nodes = "            color3f inputs:emissiveColor = (1, 1, 1)\n", ""
    else:
        emission = f"            color3f inputs:emissiveColor.connect = </Looks_{name}/M/Tex.outputs:rgb>\n"
        nodes = f'''        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @{texture}@
            token inputs:sourceColorSpace = "raw"
            float2 inputs:st.connect = </Looks_{name}/M/Reader.outputs:result>
            float3 outputs:rgb
        }}
        def Shader "Reader"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
'''
    n = len(corners_px)
    return f'''def Mesh "{name}" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    int[] faceVertexCounts = [{n}]
    int[] faceVertexIndices = [{", ".join(map(str, range(n)))}]
    point3f[] points = [{pts}]
    texCoord2f[] primvars:st = [{st}] (interpolation = "vertex")
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks_{name}/M>
}}
def Scope "Looks_{name}"
{{
    def Material "M"
    {{
        token outputs:surface.connect = </Looks_{name}/M/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0, 0, 0)
{emission}            token outputs:surface
        }}
{nodes}    }}
}}
'''


def baked(folder, name: str, *parts: str):
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    src = folder / f"{name}.usda"
    src.write_text('#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n' + "\n".join(parts) + CAMERA)
    return bake_stage(src, BakeOptions(output=folder / f"{name}.baked.usda", bounces=0, texel_size=0.5,
                                       directions=64)).output


# the lower right region x > X0, y > Y0 (image coordinates): edges across pixel 20 at 0.3
# and pixel 12 at 0.8 of the pixel
X0, Y0 = 20.3, 12.8
# a half-plane below the line y = A + B x, crossing the image at an angle
A, B = 9.37, 0.431


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    from tests.materials.scenes import write_image

    folder = tmp_path_factory.mktemp("samples")
    corner = baked(folder, "corner", emissive_polygon("Quad", [(X0, Y0), (X0, 60), (60, 60), (60, Y0)]))
    slope = baked(folder, "slope", emissive_polygon(
        "Half", [(-20, A - 20 * B), (-20, 60), (60, 60), (60, A + 60 * B)]))
    # stripes one pixel wide (16 texels each, so bilinear taps blur only 1/32 of a pixel
    # at each boundary): pixel columns alternate 1, 0
    texels = ((np.arange(16 * SIZE) // 16) % 2 == 0).astype(np.float32)
    write_image(folder / "stripes.exr", np.repeat(np.repeat(texels[None, :, None], 3, 2), 2 * SIZE, 0))
    stripes = baked(folder, "stripes", emissive_polygon("Wall", [(0, 0), (0, SIZE), (SIZE, SIZE), (SIZE, 0)],
                                                         texture="stripes.exr"))
    return {"corner": corner, "slope": slope, "stripes": stripes}


def render(device, commands, path, samples):
    from rbvk.render.offline import render_baked

    return render_baked(device, commands, path, "/Cam", SIZE, SIZE, samples=samples).astype(np.float64)


def edge_coverage(edge: float, shift: float = 0.0) -> np.ndarray:
    """Per pixel index, the fraction of [i, i + 1] beyond `edge` (pixel squares moved by
    `shift`: a wrong convention's)."""
    i = np.arange(SIZE) + shift
    return np.clip(i + 1 - edge, 0, 1)


def below_line_coverage(shift=(0.0, 0.0), m: int = 2000) -> np.ndarray:
    """(SIZE, SIZE) area of each pixel square below y = A + B x (y down: y > the line), by
    the midpoint rule across x of the exact coverage of each column (piecewise linear)."""
    i = np.arange(SIZE)[:, None] + shift[0] + (np.arange(m) + 0.5) / m  # (SIZE, m) x positions
    line = A + B * i
    j = np.arange(SIZE)[:, None, None] + shift[1]
    return np.clip(j + 1 - line[None], 0, 1).mean(axis=2)  # [row j, column i]


def test_sample_pattern():
    np.testing.assert_array_equal(pixel_samples(1), [[0.5, 0.5]])
    assert sample_grid(16) == (4, 4) and sample_grid(8) == (4, 2) and sample_grid(7) == (7, 1)
    for n in (4, 8, 9, 16, 64, 7):
        p = pixel_samples(n)
        cols, rows = sample_grid(n)
        assert p.shape == (n, 2) and ((p > 0) & (p < 1)).all()
        np.testing.assert_allclose(p.mean(axis=0), [0.5, 0.5])  # centred: no shift
        cells = set(map(tuple, np.floor(p * [cols, rows]).astype(int)))
        assert len(cells) == n  # one sample in each cell of the grid
        for axis in (0, 1):  # N different positions across and down, 1/N apart
            np.testing.assert_allclose(np.sort(p[:, axis]), (np.arange(n) + 0.5) / n)
    np.testing.assert_array_equal(pixel_samples(16), pixel_samples(16))  # one fixed pattern


def test_sample_pattern_resolves_edges():
    """On random straight edges not used to choose the pattern, 16 samples cover the
    pixel within 1.15x the RMS error of the 4 x 4 grid of cell centres, and edges along
    a pixel column 4x better (the grid's x-positions are only 4)."""
    from rbvk.render.pixel_samples import edge_error, random_edges

    normals, offsets = random_edges(4000, seed=99)
    cols, rows = sample_grid(16)
    cy, cx = np.divmod(np.arange(16), cols)
    grid = np.stack([(cx + 0.5) / cols, (cy + 0.5) / rows], axis=1)
    p = pixel_samples(16)
    assert edge_error(p, normals, offsets) < 1.15 * edge_error(grid, normals, offsets)
    vertical = np.tile([[1.0, 0.0]], (999, 1)), np.linspace(-0.499, 0.499, 999)
    assert edge_error(p, *vertical) < 0.3 * edge_error(grid, *vertical)
    m = np.arange(16.0).reshape(4, 4)
    np.testing.assert_array_equal(shifted_projection(m, (0.5, 0.5), 32, 16), m)
    for bad in (0, -3):
        with pytest.raises(RbvkError, match="samples"):
            pixel_samples(bad)
    assert DEFAULT_SAMPLES > 1


def test_shifted_projection_moves_the_raster_sample(device):
    """A point at the centre of pixel (i, j) under the shifted projection for sub-pixel
    offset o projects to pixel position (i + 0.5 + 0.5 - o): the pixel's raster sample
    (its centre) then sees the point at (i + o)."""
    from rbvk.usd_io.camera import perspective

    clip = perspective(-1, 1, -1, 1, 0.1, 100)
    px, py = 20.5, 7.5
    p = np.array([*world(px, py), 1.0])
    for o in ((0.125, 0.875), (0.5, 0.5), (0.9, 0.1)):
        c = shifted_projection(clip, o, SIZE, SIZE) @ p
        ndc = c[:2] / c[3]
        np.testing.assert_allclose((ndc + 1) / 2 * SIZE, [px + 0.5 - o[0], py + 0.5 - o[1]], atol=1e-9)


def test_edge_pixels_hold_the_covered_fraction(device, commands, stages):
    """Edges across pixel 20 at x = 20.3 and pixel 12 at y = 12.8: with 64 samples the
    edge pixels are their analytic covered fractions (0.7, 0.2) within 1/128, the
    pattern's resolution of an edge along a pixel row or column (all 64 x-positions
    differ, and all 64 y-positions; a grid of cell centres resolves only 1/8, so it put
    0.75 and 0.25 there); the corner pixel, where two edges cut one pattern, within
    1/16; a half-pixel shift of the pattern (or of the projection) would put 0.2 and 0.7
    there; alpha is the same fraction."""
    image = render(device, commands, stages["corner"], 64)
    want = np.outer(edge_coverage(Y0), edge_coverage(X0))
    assert abs(want[12, 20] - 0.14) < 1e-9 and abs(want[20, 20] - 0.7) < 1e-9
    one_edge = (want == np.round(want)) | (np.outer(edge_coverage(Y0), np.ones(SIZE)) == 1) | (
        np.outer(np.ones(SIZE), edge_coverage(X0)) == 1)
    np.testing.assert_allclose(image[..., 0][one_edge], want[one_edge], atol=1 / 128 + 1e-6)
    np.testing.assert_allclose(image[..., 0], want, atol=1 / 16 + 1e-6)
    np.testing.assert_allclose(image[..., 3], want, atol=1 / 16 + 1e-6)
    wrong = np.outer(edge_coverage(Y0, -0.5), edge_coverage(X0, -0.5))
    assert np.abs(image[..., 0] - wrong).max() > 0.4  # what the test would see from a half-pixel shift
    # 45 of the 64 x-positions lie beyond 0.3 and 13 of the y-positions beyond 0.8
    assert abs(image[20, 20, 0] - 45 / 64) < 1e-6 and abs(image[12, 25, 0] - 13 / 64) < 1e-6


def test_one_sample_is_the_pixel_centre(device, commands, stages):
    """--samples 1 is the old single raster sample at the pixel centre: a pixel is covered
    exactly when its centre is (column 20 from 20.5 > 20.3, row 12 not: 12.5 < 12.8)."""
    image = render(device, commands, stages["corner"], 1)
    centre = np.arange(SIZE) + 0.5
    want = np.outer(centre > Y0, centre > X0).astype(float)
    np.testing.assert_array_equal(image[..., 0], want)
    np.testing.assert_array_equal(image[..., 3], want)
    slope = render(device, commands, stages["slope"], 1)[..., 0]
    y, x = np.meshgrid(centre, centre, indexing="ij")
    clear = np.abs(y - (A + B * x)) > 1e-3
    np.testing.assert_array_equal(slope[clear], (y > A + B * x)[clear].astype(float))


def test_slanted_edge_gives_the_area_fraction(device, commands, stages):
    """A half-plane edge at 23 degrees: with the default 16 samples every pixel is the
    fraction of the pattern's samples below the line, and so its analytic area fraction
    within 1/4 and on average far closer; the same fraction moved by half
    a pixel along x or y misses by much more; the mean over the image is the covered area
    (the box filter's integral)."""
    image = render(device, commands, stages["slope"], DEFAULT_SAMPLES)[..., 0]
    want = below_line_coverage()
    edge = (want > 0) & (want < 1)
    assert edge.sum() > 40
    # the pattern's own answer: the fraction of its samples below the line in each pixel
    p = pixel_samples(DEFAULT_SAMPLES)
    i = np.arange(SIZE)
    sampled = (i[:, None, None] + p[None, None, :, 1] > A + B * (i[None, :, None] + p[None, None, :, 0])).mean(axis=2)
    assert np.abs(image - sampled).mean() < 2e-3 and np.abs(image - sampled).max() <= 1 / 16 + 1e-6
    err = np.abs(image - want)
    assert err.max() < 0.25 and err[edge].mean() < 0.04, (err.max(), err[edge].mean())
    assert abs(image.mean() - want.mean()) < 1e-3
    for shift in ((0.5, 0.0), (0.0, 0.5), (-0.5, 0.0), (0.0, -0.5)):
        assert np.abs(image - below_line_coverage(shift))[edge].mean() > max(0.1, 4 * err[edge].mean())
    one = render(device, commands, stages["slope"], 1)[..., 0]
    assert np.abs(one - want)[edge].mean() > 2.5 * err[edge].mean()  # what the samples buy


def test_texture_footprint_and_flat_mean(device, commands, stages):
    """Emissive stripes one pixel wide aligned with the pixel columns: each sample's
    texture footprint is a cell's size around it, so the columns stay 1 and 0 within
    1/16 (the footprints of the samples nearest the pixel's sides, which the pattern
    puts 1/32 of a pixel from them, reach over; plus the bilinear taps' blur, 1.6 %), as
    with one sample; a whole-pixel footprint per sample would give the tent filter's
    0.75 and 0.25. The image mean is unchanged by the samples."""
    many = render(device, commands, stages["stripes"], DEFAULT_SAMPLES)[..., 0]
    one = render(device, commands, stages["stripes"], 1)[..., 0]
    want = np.tile((np.arange(SIZE) % 2 == 0).astype(float), (SIZE, 1))
    inner = (slice(1, -1), slice(1, -1))
    np.testing.assert_allclose(many[inner], want[inner], atol=1 / 16 + 0.02)
    np.testing.assert_allclose(one[inner], want[inner], atol=0.03)
    assert abs(many.mean() - one.mean()) < 3e-3 * one.mean()  # the footprints at the quad's outer sides


def test_cli_samples_option(tmp_path, stages):
    from click.testing import CliRunner

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    runner = CliRunner()
    args = ["render", str(stages["corner"]), "--camera", "/Cam", "--width", str(SIZE), "--height", str(SIZE)]
    for bad in ("0", "-2", "two", "4097"):  # 4097: past MAX_SAMPLES (a billion never ended)
        result = runner.invoke(main, args + ["--samples", bad, "-o", str(tmp_path / "bad.exr")])
        assert result.exit_code == 2, result.output
        assert "Invalid value for '--samples'" in result.output and "Traceback" not in result.output
        assert not (tmp_path / "bad.exr").exists()
    result = runner.invoke(main, args + ["--samples", "4", "-o", str(tmp_path / "four.exr")], catch_exceptions=False)
    assert result.exit_code == 0 and "4 samples a pixel" in result.output, result.output
    # four samples at x = 0.125, 0.375, 0.625, 0.875 of a pixel (three beyond 20.3) and at
    # those y (one beyond 12.8)
    image = read_exr(tmp_path / "four.exr")
    assert image[20, 20, 0] == 0.75 and image[12, 25, 0] == 0.25
    result = runner.invoke(main, args + ["-o", str(tmp_path / "default.exr")], catch_exceptions=False)
    assert result.exit_code == 0 and f"{DEFAULT_SAMPLES} samples a pixel" in result.output, result.output
    assert "--samples" in runner.invoke(main, ["render", "--help"]).output


def test_an_image_past_the_devices_largest_is_one_error(tmp_path, stages):
    """Found by the fuzz corpus: --height 100000000 reached vkCreateImage (validation
    errors, then VkErrorOutOfDeviceMemory) instead of a message naming the options."""
    from click.testing import CliRunner

    from rbvk.cli.main import main

    out = tmp_path / "huge.exr"
    result = CliRunner().invoke(main, ["render", str(stages["corner"]), "--camera", "/Cam", "--width", "8",
                                       "--height", "100000000", "-o", str(out)])
    assert result.exit_code == 1, result.output
    assert "--width 8 --height 100000000: larger than the largest image" in result.output
    assert not out.exists()
