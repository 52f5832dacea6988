"""Writes the small test stages of ``benchmarks/bench_accuracy.py`` (the .usda files beside this script).

    python benchmarks/scenes/make_accuracy_scenes.py

Every stage: metres, Y up, Lambertian UsdPreviewSurface materials, UsdLux lights, a /Camera.
Rooms face inwards (counter-clockwise seen from inside), blocks and the thin wall outwards.

* ``box2.usda``: a Cornell-type box built independently of examples/cornell_box.usda
  (2.4 x 2.0 x 2.2 m, open towards +z, one RectLight just under the ceiling, a tall and
  a short block, red and blue side walls);
* ``indirect.usda``: a closed 4 x 2.6 x 3 m room whose only light, a 1 m RectLight, faces the
  left wall 0.7 m in front of it: the camera sees mostly bounced light;
* ``sunsky.usda``: an open ground with blocks and a wall under a DistantLight sun
  (angle 0.53 degrees, normalize: intensity = illuminance 3) and a constant DomeLight sky;
* ``spherewall.usda``: a small bright SphereLight (r = 3 cm) 12 cm in front of the back
  wall of a room;
* ``corridor.usda``: a 16 m corridor lit by a RectLight on its end wall, the light
  grazing the floor towards the camera;
* ``tworooms.usda``: two rooms without roof and front wall that share a 2 cm wall (no door); only room A has
  a light (a RectLight facing down): the leak check reads the luminance of room B.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

COLOURS = {"White": (0.73, 0.73, 0.73), "Red": (0.62, 0.07, 0.06), "Blue": (0.08, 0.16, 0.58),
           "Green": (0.12, 0.45, 0.15), "Grey": (0.5, 0.5, 0.5), "Sand": (0.6, 0.5, 0.35)}


def material(name: str, rgb) -> str:
    return f"""        def Material "{name}"
        {{
            token outputs:surface.connect = </World/Looks/{name}/Surface.outputs:surface>
            def Shader "Surface"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = ({rgb[0]:g}, {rgb[1]:g}, {rgb[2]:g})
                float inputs:roughness = 1
                float inputs:metallic = 0
                token outputs:surface
            }}
        }}
"""


def quad_mesh(name: str, quads: list, mat: str, indent: str = "    ") -> str:
    """A Mesh of quads, each four (x, y, z) corners counter-clockwise seen from its front."""
    pts = [p for q in quads for p in q]
    counts = ", ".join("4" for _ in quads)
    idx = ", ".join(str(i) for i in range(len(pts)))
    points = ", ".join(f"({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g})" for p in pts)
    return f"""{indent}def Mesh "{name}" (
{indent}    prepend apiSchemas = ["MaterialBindingAPI"]
{indent})
{indent}{{
{indent}    int[] faceVertexCounts = [{counts}]
{indent}    int[] faceVertexIndices = [{idx}]
{indent}    point3f[] points = [{points}]
{indent}    uniform token subdivisionScheme = "none"
{indent}    rel material:binding = </World/Looks/{mat}>
{indent}}}
"""


def box_faces(lo, hi, inward: bool = False, skip=(), angle_y: float = 0.0) -> list:
    """The six faces of an axis-aligned box (optionally turned about Y around its centre),
    counter-clockwise seen from outside (or inside with ``inward``), without those named in ``skip``
    (names: -x +x -y +y -z +z)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    faces = {
        "-x": [(x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0)],
        "+x": [(x1, y0, z1), (x1, y0, z0), (x1, y1, z0), (x1, y1, z1)],
        "-y": [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],
        "+y": [(x0, y1, z1), (x1, y1, z1), (x1, y1, z0), (x0, y1, z0)],
        "-z": [(x1, y0, z0), (x0, y0, z0), (x0, y1, z0), (x1, y1, z0)],
        "+z": [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],
    }
    c = np.array([(x0 + x1) / 2, 0.0, (z0 + z1) / 2])
    a = math.radians(angle_y)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    out = {}
    for k, q in faces.items():
        if k in skip:
            continue
        q = [tuple((rot @ (np.array(p) - c) + c).tolist()) for p in q]
        out[k] = q[::-1] if inward else q
    return out


def room(prefix: str, lo, hi, mats: dict, skip=()) -> str:
    """Inward-facing walls of a room, one mesh each: Floor, Ceiling, Left, Right, Back, Front."""
    names = {"-y": "Floor", "+y": "Ceiling", "-x": "LeftWall", "+x": "RightWall", "-z": "BackWall",
             "+z": "FrontWall"}
    faces = box_faces(lo, hi, inward=True, skip=skip)
    return "".join(quad_mesh(prefix + names[k], [q], mats.get(k, "White")) for k, q in faces.items())


def look_at(eye, target, up=(0, 1, 0)) -> str:
    """USD row-vector matrix of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    yaxis = np.cross(back, right)
    rows = [list(right) + [0], list(yaxis) + [0], list(back) + [0], list(eye) + [1]]
    return "(" + ", ".join("(" + ", ".join(f"{v:.9g}" for v in r) + ")" for r in rows) + ")"


def camera(eye, target, focal: float = 24.0, aperture: float = 36.0) -> str:
    return f"""def Camera "Camera"
{{
    float focalLength = {focal:g}
    float horizontalAperture = {aperture:g}
    float verticalAperture = {aperture:g}
    float2 clippingRange = (0.05, 200)
    matrix4d xformOp:transform = {look_at(eye, target)}
    uniform token[] xformOpOrder = ["xformOp:transform"]
}}
"""


def rect_light(name: str, width: float, height: float, intensity: float, xform: str, colour=(1, 1, 1)) -> str:
    return f"""    def RectLight "{name}"
    {{
        float inputs:width = {width:g}
        float inputs:height = {height:g}
        float inputs:intensity = {intensity:g}
        color3f inputs:color = ({colour[0]:g}, {colour[1]:g}, {colour[2]:g})
{xform}
    }}
"""


def stage(doc: str, body: str, cam: str, mats=COLOURS) -> str:
    looks = "".join(material(n, c) for n, c in mats.items())
    return f"""#usda 1.0
(
    doc = \"\"\"{doc}\"\"\"
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
    startTimeCode = 1
    endTimeCode = 1
)

def Xform "World"
{{
    def Scope "Looks"
    {{
{looks}    }}
{body}}}

{cam}"""


def down(translate) -> str:
    """xformOps of a light at ``translate`` shining down (-90 degrees about X)."""
    return (f"        double3 xformOp:translate = ({translate[0]:g}, {translate[1]:g}, {translate[2]:g})\n"
            "        float xformOp:rotateX = -90\n"
            '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]')


def block(name, lo, hi, angle, mat="White") -> str:
    return quad_mesh(name, list(box_faces(lo, hi, skip=("-y",), angle_y=angle).values()), mat)


def box2() -> str:
    body = room("", (0, 0, 0), (2.4, 2.0, 2.2), {"-x": "Red", "+x": "Blue"}, skip=("+z",))
    body += block("TallBlock", (0.45, 0, 0.45), (1.05, 1.25, 1.05), 22)
    body += block("ShortBlock", (1.35, 0, 1.1), (1.95, 0.55, 1.7), -15)
    body += rect_light("CeilingLight", 0.6, 0.5, 14.0, down((1.2, 1.99, 1.1)))
    return stage("Cornell-type box built independently of examples/cornell_box.usda.", body,
                 camera((1.2, 1.0, 5.6), (1.2, 1.0, 0.0), focal=30, aperture=24))


def indirect() -> str:
    body = room("", (0, 0, 0), (4.0, 2.6, 3.0), {"+x": "Green"})
    body += block("Table", (1.6, 0, 1.2), (2.4, 0.75, 1.8), 10, "Sand")
    body += block("Cabinet", (3.2, 0, 0.2), (3.8, 1.8, 0.7), 0, "Red")
    # faces the left wall (x = 0) from 0.7 m: its local -Z turned onto world -X
    xf = ("        double3 xformOp:translate = (0.7, 1.5, 1.5)\n        float xformOp:rotateY = 90\n"
          '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]')
    body += rect_light("WallWasher", 1.0, 1.0, 10.0, xf)
    return stage("A closed room lit by a RectLight aimed at its left wall from 0.7 m: mostly indirect light.",
                 body, camera((3.7, 1.5, 2.85), (0.4, 0.9, 0.6)))


def sunsky() -> str:
    body = quad_mesh("Ground", [[(-15, 0, 15), (15, 0, 15), (15, 0, -15), (-15, 0, -15)]], "Sand")
    body += block("BlockA", (-1.5, 0, -1.0), (-0.3, 1.2, 0.2), 20, "White")
    body += block("BlockB", (0.6, 0, -0.6), (1.4, 0.6, 0.2), -30, "Red")
    body += quad_mesh("Wall", list(box_faces((-3, 0, -2.6), (3, 2.2, -2.4), skip=("-y",)).values()), "White")
    body += """    def DistantLight "Sun"
    {
        float inputs:angle = 0.53
        float inputs:intensity = 3
        bool inputs:normalize = 1
        color3f inputs:color = (1, 0.95, 0.85)
        float3 xformOp:rotateXYZ = (-50, 35, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
    def DomeLight "Sky"
    {
        float inputs:intensity = 0.25
        color3f inputs:color = (0.6, 0.75, 1)
    }
"""
    return stage("Open ground under a sun (DistantLight, 0.53 degrees) and a constant sky (DomeLight).", body,
                 camera((3.5, 2.2, 5.0), (0, 0.5, -0.8)))


def spherewall() -> str:
    body = room("", (0, 0, 0), (3.0, 2.5, 3.0), {"-x": "Red"}, skip=("+z",))
    body += block("Box", (1.8, 0, 0.8), (2.4, 0.5, 1.4), 15)
    body += """    def SphereLight "Bulb"
    {
        float inputs:radius = 0.03
        float inputs:intensity = 3000
        color3f inputs:color = (1, 0.9, 0.75)
        double3 xformOp:translate = (1.2, 1.4, 0.12)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
"""
    return stage("A room (open at +z) with a small bright SphereLight 12 cm in front of its back wall.", body,
                 camera((1.5, 1.3, 5.5), (1.5, 1.1, 0.0)))


def corridor() -> str:
    body = room("", (0, 0, 0), (2.0, 2.5, 16.0), {"-x": "Grey", "+x": "Grey", "-y": "White"})
    # on the end wall (z = 0) facing +z: its light grazes the floor down the corridor
    xf = ("        double3 xformOp:translate = (1.0, 1.0, 0.01)\n        float xformOp:rotateY = 180\n"
          '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]')
    body += rect_light("EndLight", 1.4, 1.2, 30.0, xf)
    return stage("A 16 m corridor lit from its end wall: light grazing the floor.", body,
                 camera((1.0, 1.6, 15.8), (1.0, 0.5, 0.0), focal=20))


def tworooms() -> str:
    body = '    def Xform "RoomA"\n    {\n'
    body += room("", (0, 0, 0), (3.0, 2.5, 3.0), {"-x": "Red"}, skip=("+y", "+x", "+z"))
    body += rect_light("Light", 0.6, 0.6, 20.0, down((1.5, 2.2, 1.5)))
    body += '    }\n    def Xform "RoomB"\n    {\n'
    body += room("", (3.02, 0, 0), (6.02, 2.5, 3.0), {"+x": "Green"}, skip=("+y", "-x", "+z"))
    body += "    }\n"
    body += quad_mesh("ThinWall", list(box_faces((3.0, 0, 0), (3.02, 2.5, 3.0), skip=("-y",)).values()), "White")
    return stage("Two roofless rooms sharing a 2 cm wall; the light is in room A (x 0..3), room B (x 3.02..6.02) "
                 "is dark but for what comes over the wall.", body,
                 camera((3.01, 7.5, 6.5), (3.01, 0.0, 1.3), focal=20))


SCENES = {"box2": box2, "indirect": indirect, "sunsky": sunsky, "spherewall": spherewall, "corridor": corridor,
          "tworooms": tworooms}


def main() -> None:
    for name, make in SCENES.items():
        (HERE / f"{name}.usda").write_text(make())
        print(HERE / f"{name}.usda")


if __name__ == "__main__":
    main()
