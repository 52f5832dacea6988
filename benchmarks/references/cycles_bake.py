"""Cycles side of the benchmark: run with the Python of an environment that has ``bpy``.

    python cycles_bake.py STAGE OUT.npz --uv st1 --width W --height H --samples 16 64 256 --bounces 64

The bake a Blender user would run: Blender's USD importer reads STAGE (UsdPreviewSurface
-> Principled BSDF); with ``--lights FILE`` (bench_references.blender_lights: every UsdLux
light as rbvk's loader reads it at the frame rbvk bakes, in Cycles' measured units) each
light is set from the file instead of the importer's conversion, which takes no time sample
at that frame and gives a DistantLight's sun 4x its intensity (``set_lights``); every mesh is joined
into one object (one bake, so margins of one chart never cover another's texels) and
baked with Cycles on the CPU into one float image on the UV map ``--uv``: bake type
DIFFUSE with DIRECT and INDIRECT and without COLOR, i.e. the lighting that multiplies
the diffuse colour, which is the outgoing radiance of a white Lambertian surface, E / pi.
The caller turns it into irradiance (times pi; checked against closed forms for each
light type in bench_references.cycles_analytic_check).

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
import math
import os
import sys
import time

import numpy as np


def set_lights(bpy, spec: dict) -> list[dict]:
    """Make the scene's lights those of ``spec`` (bench_references.blender_lights): each one
    set on the imported light of its prim's name (its parent, Transform Cache constraint and
    animation dropped, its type changed where the importer chose another, e.g. a spot for a
    SphereLight with ShapingAPI), or a new light where the importer made none; imported
    lights that ``spec`` does not name are removed. Normalized units (Cycles: radiance
    strength / (pi x area)), no soft falloff (a true sphere), full spread, no MIS (so that
    the light is no surface, as UsdLux's are not). Returns what was
    done, light by light, with the distance between the importer's position and the one set."""
    from mathutils import Matrix

    imported = {o.name: o for o in bpy.data.objects if o.type == "LIGHT"}
    done = []
    for light in spec["lights"]:
        obj = imported.pop(light["name"], None)
        before = None
        if obj is None:
            obj = bpy.data.objects.new(light["name"], bpy.data.lights.new(light["name"], light["type"]))
            bpy.context.scene.collection.objects.link(obj)
        else:
            before = (obj.data.type, obj.data.energy, list(obj.matrix_world.translation))
            for c in list(obj.constraints):
                obj.constraints.remove(c)
            obj.animation_data_clear()
            obj.parent = None
            if obj.data.users > 1:
                obj.data = obj.data.copy()
            obj.data.animation_data_clear()
            obj.data.type = light["type"]
        obj.matrix_world = Matrix(light["matrix"])
        d = obj.data
        d.energy, d.exposure, d.color, d.normalize = light["energy"], 0.0, light["color"], True
        d.use_temperature, d.diffuse_factor = False, 1.0
        # UsdLux lights are not surfaces (Mitsuba's reference gives them a null BSDF). With MIS
        # a Cycles light is one that BSDF-sampled rays end on at its front: a black occluder of
        # what lies behind it (the corridor's RectLight made it 5.7 % dark; the analytic check's
        # "rect under the dome" 17-19 %); without, rays pass it.
        d.cycles.use_multiple_importance_sampling = False
        if light["type"] == "POINT":
            d.shadow_soft_size, d.use_soft_falloff = light["radius"], False
        elif light["type"] == "AREA":
            d.shape, d.size, d.size_y, d.spread = light["shape"], light["size"], light["size_y"], math.pi
        elif light["type"] == "SUN":
            d.angle = light["angle"]
        moved = None if before is None else math.dist(before[2], obj.matrix_world.translation)
        done.append({"name": light["name"], "path": light["path"], "set": light["type"], "importer": before,
                     "moved_m": moved})
    for name, obj in imported.items():
        done.append({"name": name, "removed": obj.data.type, "why": "no UsdLux light of that name rbvk reads"})
        bpy.data.objects.remove(obj)
    for d in done:
        print(f"cycles_bake light: {d}", file=sys.stderr)
    return done


def prepare(stage: str, uv: str, width: int, height: int, bounces: int, lights: dict | None = None):
    """``lights``: bench_references.blender_lights(stage, frame), set in place of the
    importer's (``set_lights``); its "dome", a constant DomeLight's radiance, is the world's
    colour. Without it the importer's lights stay and the world is black."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=stage)
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    imported = [(o.name, o.data.type, o.data.energy, tuple(o.data.color), o.data.normalize)
                for o in bpy.data.objects if o.type == "LIGHT"]
    done = set_lights(bpy, lights) if lights is not None else None
    for why in (lights or {}).get("unsupported", []):
        print(f"cycles_bake: not represented in Cycles, left out: {why}", file=sys.stderr)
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
    # the world: the DomeLight's constant radiance where ``lights`` has one, else black (a new
    # world's background is 0.05 grey)
    dome = (lights or {}).get("dome")
    scene.world = bpy.data.worlds.new("sky" if dome else "black")
    scene.world.use_nodes = True
    for node in scene.world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (*dome, 1.0) if dome else (0.0, 0.0, 0.0, 1.0)
            node.inputs["Strength"].default_value = 1.0 if dome else 0.0
    scene.world.color = tuple(dome) if dome else (0.0, 0.0, 0.0)
    return bpy, scene, obj, image, {"imported": imported, "set": done}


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
    ap.add_argument("--lights", default=None, help="JSON file: bench_references.blender_lights (see set_lights).")
    args = ap.parse_args(argv[1:] if argv else sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None)
    spec = json.loads(open(args.lights).read()) if args.lights else None
    bpy, scene, obj, image, lights = prepare(args.stage, args.uv, args.width, args.height, args.bounces, spec)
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
                 bounces=args.bounces, blender=bpy.app.version_string, lights=np.array(json.dumps(lights)))
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
