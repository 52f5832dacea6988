"""Cycles side of the benchmark: run with the Python of an environment that has ``bpy``.

    python cycles_bake.py STAGE OUT.npz --uv st1 --width W --height H --samples 16 64 256 --bounces 64

The bake a Blender user would run: Blender's USD importer reads STAGE (lights with their
default unit conversion, UsdPreviewSurface -> Principled BSDF); every mesh is joined
into one object (one bake, so margins of one chart never cover another's texels) and
baked with Cycles on the CPU into one float image on the UV map ``--uv``: bake type
DIFFUSE with DIRECT and INDIRECT and without COLOR, i.e. the lighting that multiplies
the diffuse colour, which is the outgoing radiance of a white Lambertian surface, E / pi.
The caller turns it into irradiance (times pi; checked against an analytic RectLight
in bench_references.py).

Flat faces (see ``prepare``) and diffuse only, as the rbvk bake and the Mitsuba
reference: each Principled BSDF becomes a
Diffuse BSDF of its Base Color (the importer's Principled keeps a 4 % specular layer that
the other two do not model). Converged settings: ``--bounces`` for total and diffuse
bounces (Blender's default of 4 leaves a Cornell box a few per cent dark), no clamping,
no denoising. Rows of the saved images run top to bottom (Blender's run bottom up), as in
rbvk's light-map EXRs. The seconds are those of each ``bpy.ops.object.bake`` call.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def prepare(stage: str, uv: str, width: int, height: int, bounces: int, sky: dict | None = None):
    """``sky``: {"suns": {name: irradiance RGB}, "dome": radiance RGB or None}, UsdLux's values
    for the DistantLights and a constant DomeLight (the caller computes them with rbvk's
    light loader): Blender 5.0.1's importer gives a DistantLight of intensity 3 with
    ``normalize`` on a sun strength of 12 (UsdLux: illuminance 3), and the world this script
    sets is black, so without them an open scene's bake is 3x bright and has no sky."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=stage)
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    for name, irradiance in (sky or {}).get("suns", {}).items():
        sun = bpy.data.objects.get(name)
        if sun is None or sun.type != "LIGHT" or sun.data.type != "SUN":
            raise SystemExit(f"{stage}: no imported sun named {name!r}")
        sun.data.energy = max(irradiance)  # Blender's sun strength: irradiance in W/m^2
        sun.data.color = [c / max(irradiance) for c in irradiance] if max(irradiance) > 0 else (1.0, 1.0, 1.0)
    lights = [(o.name, o.data.type, o.data.energy, tuple(o.data.color), getattr(o.data, "normalize", None))
              for o in bpy.data.objects if o.type == "LIGHT"]
    for m in bpy.data.materials:
        nodes, links = m.node_tree.nodes, m.node_tree.links
        for p in [n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]:
            d = nodes.new("ShaderNodeBsdfDiffuse")
            d.inputs["Color"].default_value = p.inputs["Base Color"].default_value
            d.inputs["Roughness"].default_value = 0.0  # Lambert
            for link in list(p.outputs["BSDF"].links):
                links.new(d.outputs["BSDF"], link.to_socket)
            nodes.remove(p)
    # Unbound meshes get UsdPreviewSurface's fallback (diffuse 0.18, as rbvk and the Mitsuba
    # converter give them), before the join: a mesh without a slot would take the first
    # slot of the joined object, and an empty slot has no node tree to bake into.
    fallback = None
    for o in meshes:
        if not o.material_slots or any(slot.material is None for slot in o.material_slots):
            if fallback is None:
                fallback = bpy.data.materials.new("UsdPreviewSurface_fallback")
                fallback.use_nodes = True
                nodes = fallback.node_tree.nodes
                for n in list(nodes):
                    if n.bl_idname != "ShaderNodeOutputMaterial":
                        nodes.remove(n)
                d = nodes.new("ShaderNodeBsdfDiffuse")
                d.inputs["Color"].default_value = (0.18, 0.18, 0.18, 1.0)
                d.inputs["Roughness"].default_value = 0.0  # Lambert
                output = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
                fallback.node_tree.links.new(d.outputs["BSDF"], output.inputs["Surface"])
            if not o.material_slots:
                o.data.materials.append(fallback)
            for slot in o.material_slots:
                if slot.material is None:
                    slot.material = fallback
    # The importer shades meshes without authored normals smooth (the cubes' 8 shared points
    # then get corner-averaged normals: tops ~20 % dark, sides up to 2x bright); rbvk and the
    # Mitsuba reference use the flat geometric normal, so every face is made flat here.
    for o in meshes:
        for poly in o.data.polygons:
            poly.use_smooth = False
    bpy.ops.object.select_all(action="DESELECT")
    for o in meshes:
        o.select_set(True)
    bpy.context.view_layer.objects.active = meshes[0]
    if len(meshes) > 1:
        bpy.ops.object.join()
    obj = bpy.context.view_layer.objects.active
    if uv not in obj.data.uv_layers:
        raise SystemExit(f"{stage}: no UV map {uv!r} after import (have {[u.name for u in obj.data.uv_layers]})")
    obj.data.uv_layers[uv].active = True
    image = bpy.data.images.new("lightmap", width, height, alpha=True, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    for slot in obj.material_slots:
        nodes = slot.material.node_tree.nodes
        node = nodes.new("ShaderNodeTexImage")
        node.image = image
        nodes.active = node
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.max_bounces = c.diffuse_bounces = bounces
    c.glossy_bounces = c.transmission_bounces = c.volume_bounces = c.transparent_max_bounces = 0
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.use_denoising = False
    # the world: the DomeLight's constant radiance where ``sky`` has one, else black (a new
    # world's background is 0.05 grey)
    dome = (sky or {}).get("dome")
    scene.world = bpy.data.worlds.new("sky" if dome else "black")
    scene.world.use_nodes = True
    for node in scene.world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (*dome, 1.0) if dome else (0.0, 0.0, 0.0, 1.0)
            node.inputs["Strength"].default_value = 1.0 if dome else 0.0
    scene.world.color = tuple(dome) if dome else (0.0, 0.0, 0.0)
    return bpy, scene, obj, image, lights


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("stage")
    ap.add_argument("out")
    ap.add_argument("--uv", default="st1")
    ap.add_argument("--width", type=int, required=True)
    ap.add_argument("--height", type=int, required=True)
    ap.add_argument("--samples", type=int, nargs="+", default=[64])
    ap.add_argument("--bounces", type=int, default=64)
    ap.add_argument("--margin", type=int, default=4)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--sky", default=None, help="JSON: UsdLux's sun irradiances and dome radiance (see prepare).")
    args = ap.parse_args(argv[1:] if argv else sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None)
    sky = json.loads(args.sky) if args.sky else None
    bpy, scene, obj, image, lights = prepare(args.stage, args.uv, args.width, args.height, args.bounces, sky)
    if args.threads:
        scene.render.threads_mode, scene.render.threads = "FIXED", args.threads
    images, seconds = [], []
    for n in args.samples:
        scene.cycles.samples = n
        scene.cycles.seed = n
        start = time.perf_counter()
        bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "INDIRECT"}, margin=args.margin,
                            margin_type="EXTEND", use_clear=True, target="IMAGE_TEXTURES")
        seconds.append(time.perf_counter() - start)
        px = np.array(image.pixels[:], dtype=np.float32).reshape(args.height, args.width, 4)
        images.append(px[::-1].copy())
        print(f"cycles: {n} samples in {seconds[-1]:.1f} s", file=sys.stderr, flush=True)
        # after every bake, so an interrupted run keeps what it has (written, then renamed)
        tmp = f"{args.out}.tmp.npz"
        np.savez(tmp, images=np.stack(images), seconds=np.array(seconds), samples=np.array(args.samples[:len(images)]),
                 bounces=args.bounces, blender=bpy.app.version_string, lights=np.array(repr(lights)))
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
