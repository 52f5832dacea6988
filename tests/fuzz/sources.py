"""The valid stages the fuzz corpus mutates: the project's example and benchmark
scenes as they are, plus three small stages written here for what those lack (a
texture, a PointInstancer, the bake test's floor under a rect light).

`write_source(name, folder)` writes source `name` (and any texture it uses) into
`folder` and returns the stage's path; CAMERAS names each source's camera.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.bake.test_bake_cli import STAGE as FLOOR_STAGE
from tests.materials.scenes import plain_mesh, stage, textured_mesh, write_image
from tests.materials.test_textured_render import CAMERA as CAMERA_AND_DOME  # /Cam 1.25 m above, a dome

ROOT = Path(__file__).resolve().parents[2]
QUAD = [(0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)]  # facing +y, up to the dome and the camera
FLOOR = [(-1, -0.5, -1), (-1, -0.5, 2), (2, -0.5, 2), (2, -0.5, -1)]
TEXTURE = "tex.png"  # the textured source's texture, beside the stage


def _textured(folder: Path) -> Path:
    write_image(folder / TEXTURE, np.linspace(0, 1, 4 * 4 * 3).reshape(4, 4, 3))
    grey = "            color3f inputs:diffuseColor = (0.5, 0.5, 0.5)\n"
    return stage(folder / "textured.usda", textured_mesh("Quad", QUAD, [(0, 0), (1, 0), (1, 1), (0, 1)],
                                                          file=f"./{TEXTURE}"),
                 plain_mesh("Floor", FLOOR, grey), CAMERA_AND_DOME)


def _instancer(folder: Path) -> Path:
    pts = ", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in QUAD)
    body = f'''def PointInstancer "PI"
{{
    point3f[] positions = [(0, 0, 0), (-1, 0, 0), (0, 0.2, -1)]
    int[] protoIndices = [0, 1, 0]
    rel prototypes = [</PI/Protos/A>, </PI/Protos/B>]
    def Scope "Protos"
    {{
        def Mesh "A"
        {{
            point3f[] points = [{pts}]
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            uniform token subdivisionScheme = "none"
        }}
        def Mesh "B"
        {{
            point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
            int[] faceVertexCounts = [3]
            int[] faceVertexIndices = [0, 1, 2]
            uniform token subdivisionScheme = "none"
        }}
    }}
}}
'''
    return stage(folder / "instancer.usda", body, plain_mesh("Floor", FLOOR), CAMERA_AND_DOME)


def _floor(folder: Path) -> Path:
    path = folder / "floor.usda"
    path.write_text(FLOOR_STAGE)
    return path


def _copy(src: Path):
    def write(folder: Path) -> Path:
        out = folder / src.name
        out.write_bytes(src.read_bytes())
        return out
    return write


SOURCES = {
    "cornell_box": _copy(ROOT / "examples" / "cornell_box.usda"),
    **{p.stem: _copy(p) for p in sorted((ROOT / "benchmarks" / "scenes").glob("*.usda"))},
    "floor": _floor,
    "textured": _textured,
    "instancer": _instancer,
}
#: Each source's camera.
CAMERAS = {name: "/Camera" for name in SOURCES} | {"floor": "/World/cam", "textured": "/Cam", "instancer": "/Cam"}


def write_source(name: str, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return SOURCES[name](folder)
