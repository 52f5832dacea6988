"""Blender Cycles' light units, measured: run with the Python of an environment that has ``bpy``.

    python benchmarks/references/cycles_light_units.py [--samples 64] [--json OUT.json]

Each case is a white Lambertian floor (4 m, z = 0, 48 x 48 texels) under one light made in
Blender directly (no USD), baked as cycles_bake.py bakes (DIFFUSE, DIRECT, no COLOR; pi x
that is the irradiance E). ``measured`` is E over the closed-form irradiance of the same
shape at radiance 1 (a point: intensity 1; a sun: irradiance 1 facing it), divided by the
strength S = energy (exposure 0, colour white), summed over the floor: the radiance per
unit strength. ``predicted`` is the convention bench_references.blender_light uses
(normalize on) or the one the USD importer relies on (normalize off):

* normalize on: area light and sphere L = S / (pi A), A the emitting area (rect
  size x size_y, disk/ellipse pi/4 x size x size_y, both times the object's scale; sphere
  4 pi r^2, r = shadow_soft_size, the object's scale ignored); a point of radius 0
  intensity S / (4 pi); a sun irradiance S, whatever its angle;
* normalize off: L = S / pi for every area light and sphere, whatever its size (a point:
  intensity S / pi); a sun's S is its radiance (E = S pi sin^2(angle / 2)).

The closed forms are bench_references' (rect, disk, ellipse; the sphere's pi L (R/d)^2 cos).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench_references import disk_irradiance, ellipse_irradiance, rect_irradiance  # noqa: E402

N, HALF, HEIGHT, CX, CY = 48, 2.0, 1.0, 0.3, -0.2  # texels, floor half width, light at (CX, CY, HEIGHT)


def floor(bpy):
    """A fresh scene: the floor with a white diffuse material and a float bake image; a black world."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_plane_add(size=2 * HALF)
    plane = bpy.context.active_object
    material = bpy.data.materials.new("white")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    for n in [n for n in nodes if n.bl_idname != "ShaderNodeOutputMaterial"]:
        nodes.remove(n)
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (1, 1, 1, 1)
    material.node_tree.links.new(diffuse.outputs["BSDF"], nodes["Material Output"].inputs["Surface"])
    plane.data.materials.append(material)
    image = bpy.data.images.new("bake", N, N, alpha=True, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    nodes.new("ShaderNodeTexImage").image = image
    nodes.active = nodes[-1]
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.max_bounces = "CPU", 1
    scene.cycles.sample_clamp_direct = scene.cycles.sample_clamp_indirect = 0.0
    scene.world = bpy.data.worlds.new("black")  # a new world's background is 0.05 grey
    scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    return plane, image


def bake(bpy, plane, image, samples: int) -> np.ndarray:
    bpy.context.scene.cycles.samples = samples
    bpy.context.view_layer.objects.active = plane
    plane.select_set(True)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, margin=0, use_clear=True, target="IMAGE_TEXTURES")
    return math.pi * np.array(image.pixels[:], dtype=np.float64).reshape(N, N, 4)[..., 0]  # rows bottom up


# the floor's texel centres (rows bottom up, as Blender's pixels), relative to below the light
_u = HALF * (2 * (np.arange(N) + 0.5) / N - 1)
DX, DY = np.meshgrid(_u - CX, _u - CY)
D2 = DX * DX + DY * DY + HEIGHT * HEIGHT


def sphere(r):
    return math.pi * r * r * HEIGHT / D2 ** 1.5  # also a point of intensity pi r^2


def rect(w, h):
    return rect_irradiance(1.0, HEIGHT, -w / 2 - DX, w / 2 - DX, -h / 2 - DY, h / 2 - DY)


SUN_TILT = 0.5  # radians from the zenith

# (label, light type, settings, object scale, E at radiance 1, area A (None: no area), normalize off's factor)
CASES = [
    ("sphere r 0.2", "POINT", {"shadow_soft_size": 0.2}, 1, sphere(0.2), 4 * math.pi * 0.04),
    ("sphere r 0.03", "POINT", {"shadow_soft_size": 0.03}, 1, sphere(0.03), 4 * math.pi * 0.0009),
    ("sphere r 0.2, object scale 2 (ignored)", "POINT", {"shadow_soft_size": 0.2}, 2, sphere(0.2), 4 * math.pi * 0.04),
    ("sphere r 0.2, soft falloff on", "POINT", {"shadow_soft_size": 0.2, "use_soft_falloff": True}, 1, sphere(0.2),
     4 * math.pi * 0.04),
    ("point r 0 (intensity)", "POINT", {"shadow_soft_size": 0.0}, 1, sphere(1 / math.sqrt(math.pi)), None),
    ("rect 0.5 x 0.3", "AREA", {"shape": "RECTANGLE", "size": 0.5, "size_y": 0.3}, 1, rect(0.5, 0.3), 0.15),
    ("rect 0.5 x 0.3, object scale (2, 1.5, 1)", "AREA", {"shape": "RECTANGLE", "size": 0.5, "size_y": 0.3},
     (2, 1.5, 1), rect(1.0, 0.45), 0.45),
    ("disk size 0.6", "AREA", {"shape": "DISK", "size": 0.6}, 1, disk_irradiance(1.0, 0.3, HEIGHT, np.sqrt(D2 - 1)),
     math.pi * 0.09),
    ("ellipse 0.6 x 0.3", "AREA", {"shape": "ELLIPSE", "size": 0.6, "size_y": 0.3}, 1,
     ellipse_irradiance(1.0, 0.3, 0.15, HEIGHT, -DX, -DY, n=96), math.pi * 0.3 * 0.15),
    ("sun angle 0.53 degrees", "SUN", {"angle": math.radians(0.53)}, 1, np.full(DX.shape, math.cos(SUN_TILT)), None),
    ("sun angle 11.5 degrees", "SUN", {"angle": 0.2}, 1, np.full(DX.shape, math.cos(SUN_TILT)), None),
]


def predicted(kind: str, settings: dict, area, normalize: bool) -> float:
    """Radiance (point: intensity; sun: irradiance facing it) per unit strength."""
    if kind == "SUN":
        return 1.0 if normalize else math.pi * math.sin(settings["angle"] / 2) ** 2
    if not normalize:
        return 1 / math.pi
    return 1 / (4 * math.pi) if area is None else 1 / (math.pi * area)


def main(argv=None) -> int:
    import bpy

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    rows = []
    print(f"Blender {bpy.app.version_string}, {args.samples} samples\n\n| light | normalize | measured (per unit "
          "strength) | predicted | measured / predicted |\n|---|---|---|---|---|")
    for label, kind, settings, scale, exact, area in CASES:
        for normalize in (True, False):
            plane, image = floor(bpy)
            light = bpy.data.objects.new("light", bpy.data.lights.new("light", kind))
            bpy.context.scene.collection.objects.link(light)
            light.location = (CX, CY, HEIGHT)
            light.scale = (scale,) * 3 if np.isscalar(scale) else scale
            if kind == "SUN":
                light.rotation_euler = (SUN_TILT, 0, 0)
            light.data.energy, light.data.normalize = 100.0, normalize
            if kind == "POINT":
                light.data.use_soft_falloff = False
            for k, v in settings.items():
                setattr(light.data, k, v)
            measured = bake(bpy, plane, image, args.samples).sum() / exact.sum() / 100.0
            expect = predicted(kind, settings, area, normalize)
            rows.append({"light": label, "normalize": normalize, "measured": measured, "predicted": expect})
            print(f"| {label} | {'on' if normalize else 'off'} | {measured:.6g} | {expect:.6g} "
                  f"| {measured / expect:.4f} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps({"blender": bpy.app.version_string, "samples": args.samples, "rows": rows},
                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
