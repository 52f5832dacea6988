"""A USD stage as a Mitsuba 3 scene: diffuse meshes, UsdLux lights, the USD camera.

Two halves, so that neither environment needs the other's packages:

* ``describe_stage`` runs with rbvk (usd-core): it reads the stage with rbvk's own loaders
  (``rbvk.usd_io``: triangles in metres, UsdPreviewSurface diffuse and emissive colours,
  UsdLux radiance as the spec gives it, the camera) into a JSON-able description;
* ``scene_dict`` runs with ``mitsuba`` imported (numpy only besides): it turns that
  description into an ``mi.load_dict`` dictionary.

Mapping (every quantity keeps its UsdLux value, no unit factor is needed: Mitsuba's RGB
"radiance" and rbvk's are both per channel, W m^-2 sr^-1):

* mesh -> ``mi.Mesh`` of its world-space triangles (flat normals, counter-clockwise front
  as in USD), ``diffuse`` BSDF of the material's diffuseColor (one-sided, like rbvk's
  light maps of the front face); an emissiveColor becomes an ``area`` emitter;
* RectLight -> ``rectangle`` (Mitsuba's [-1, 1]^2, normal +Z) scaled by width/2,
  height/2 and turned 180 degrees about X so it emits towards the light's local -Z;
  DiskLight -> ``disk`` scaled by the radius, turned the same way; SphereLight ->
  ``sphere`` (outward), or a ``point`` emitter of intensity radiance x pi r^2 with
  treatAsPoint; each ``area`` emitter has radiance ``Light.radiance x diffuse``. The
  light's shape gets a ``null`` BSDF: UsdLux lights do not occlude or reflect, and the
  camera sees through them, as rbvk's renderer (meshes only) does (Mitsuba then counts
  their emission through light sampling only, which is unbiased for the surfaces they
  light; ``hide_lights=False`` instead makes them black occluders the camera sees, for
  tests);
* DistantLight of angle 0 -> ``directional`` of irradiance radiance (the spec's value);
  of an angle up to 5 degrees -> ``directional`` of irradiance radiance x pi sin^2(angle / 2)
  (the cone's irradiance, exact on every surface that sees all of it; shadows are sharp,
  the sun's 0.53 degrees blur them by ~1 cm a metre, and a warning says so);
  constant DomeLight -> ``constant``;
* camera -> ``perspective`` at the camera's position looking down its -Z with its +Y up,
  horizontal fov from the aperture conformed to the image aspect by expanding it (the
  same ``conformed_window`` as rbvk's renderer), the same near/far, a box pixel filter
  on the same W x H grid; the camera's linear exposure is kept as ``exposure`` and
  applied to the image by the caller.

Anything else (textured lights or materials, ShapingAPI, cylinder lights, aperture
offsets) raises ``NotImplementedError`` naming the prim: a reference must not silently
differ from the stage.
"""
from __future__ import annotations

import math

import numpy as np


MAX_DISTANT_ANGLE = 5.0  # degrees: a wider DistantLight's penumbrae would matter


def describe_stage(stage_path, camera: str, width: int, height: int, frame=None) -> dict:
    """The stage as plain data (lists and floats, world space in metres)."""
    from pxr import UsdGeom

    from rbvk.bake.pipeline import surface_constants
    from rbvk.usd_io.camera import conformed_window
    from rbvk.usd_io.common import gf_matrix, open_stage, resolve_time, stage_units
    from rbvk.usd_io.lights import distant_irradiance, load_lights
    from rbvk.usd_io.materials import load_materials
    from rbvk.usd_io.mesh import load_triangles

    stage, file = open_stage(stage_path)
    meshes = load_triangles(stage, frame)
    materials = load_materials(stage, meshes.prim_paths, frame)
    warnings: list[str] = []
    albedo, emission, _ = surface_constants(meshes, materials, warnings)
    for prim in meshes.prim_paths:
        mat = materials.get(prim)
        if mat is not None and (mat.diffuse_color.is_textured or mat.emissive_color.is_textured):
            raise NotImplementedError(f"{file}: {prim}: textured diffuseColor/emissiveColor not converted")
    shapes = []
    for i, prim in enumerate(meshes.prim_paths):
        sel = meshes.tri_prim == i
        first = int(np.flatnonzero(sel)[0])
        shapes.append({"name": prim, "triangles": meshes.triangles[sel].tolist(),
                       "reflectance": albedo[first].tolist(), "emission": emission[first].tolist()})

    lights = []
    for light in load_lights(stage, frame):
        where = f"{file}: {light.path}"
        if light.shaping is not None or light.texture_file:
            raise NotImplementedError(f"{where}: ShapingAPI / light textures not converted")
        entry = {"name": light.path, "kind": light.kind, "radiance": (light.radiance * light.diffuse).tolist(),
                 "to_world": light.transform.T.tolist(),  # column vectors, metres
                 "width": light.width, "height": light.height, "radius": light.radius, "angle": light.angle,
                 "treat_as_point": light.treat_as_point, "axis": light.axis.tolist()}
        if light.kind in ("cylinder",) or (light.kind == "distant" and light.angle > MAX_DISTANT_ANGLE):
            raise NotImplementedError(f"{where}: {light.type_name} (angle {light.angle}) not converted")
        if light.kind == "distant" and light.angle > 0:
            # a cone of half-angle t of radiance L: irradiance L pi sin^2 t on any surface that
            # sees all of it (exact); Mitsuba's directional emitter gives that with sharp shadows
            entry["irradiance"] = distant_irradiance(light).tolist()
            warnings.append(f"{light.path}: DistantLight of {light.angle:g} degrees as a directional light of its "
                            "irradiance (no penumbra)")
        lights.append(entry)

    t = resolve_time(frame)
    prim = stage.GetPrimAtPath(camera)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise ValueError(f"{file}: {camera}: not a UsdGeom.Camera")
    mpu, _ = stage_units(stage, file, [])
    cam = UsdGeom.Camera(prim)
    gf = cam.GetCamera(t)
    if gf.horizontalApertureOffset or gf.verticalApertureOffset:
        raise NotImplementedError(f"{file}: {camera}: aperture offsets not converted")
    xf = gf_matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))  # row vectors
    xf[3, :3] *= mpu
    l, r, b, tp = conformed_window(gf.horizontalAperture, gf.verticalAperture, 0.0, 0.0, gf.focalLength,
                                   width / height)
    sensor = {"origin": xf[3, :3].tolist(), "forward": (-xf[2, :3] / np.linalg.norm(xf[2, :3])).tolist(),
              "up": (xf[1, :3] / np.linalg.norm(xf[1, :3])).tolist(),
              "fov_x": math.degrees(2 * math.atan(r)), "fov_y": math.degrees(2 * math.atan(tp)),
              "near": float(gf.clippingRange.min) * mpu, "far": float(gf.clippingRange.max) * mpu,
              "width": int(width), "height": int(height), "exposure": float(cam.ComputeLinearExposureScale(t))}
    return {"file": str(file), "shapes": shapes, "lights": lights, "sensor": sensor, "warnings": warnings}


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(v) for v in value]}


def _light_shape(mi, light: dict, hide: bool) -> dict:
    """Mitsuba shape (+ area emitter) or emitter dict of one described light."""
    to_world = np.asarray(light["to_world"], dtype=np.float64)
    # Mitsuba's path tracer counts a null-BSDF emitter through light sampling only (right for
    # every surface it lights, invisible to the camera); a visible one is black and occludes
    surface = {"type": "null"} if hide else {"type": "diffuse", "reflectance": _rgb((0, 0, 0))}
    turn = np.diag([1.0, -1.0, -1.0, 1.0])  # 180 degrees about X: Mitsuba's +Z normal onto local -Z
    emitter = {"type": "area", "radiance": _rgb(light["radiance"])}
    kind = light["kind"]
    if kind == "rect":
        m = to_world @ turn @ np.diag([light["width"] / 2, light["height"] / 2, 1.0, 1.0])
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f(m.tolist()), "bsdf": surface,
                "emitter": emitter}
    if kind == "disk":
        m = to_world @ turn @ np.diag([light["radius"], light["radius"], 1.0, 1.0])
        return {"type": "disk", "to_world": mi.ScalarTransform4f(m.tolist()), "bsdf": surface,
                "emitter": emitter}
    if kind == "sphere":
        if light["treat_as_point"]:
            r = light["radius"] * abs(np.linalg.det(to_world[:3, :3])) ** (1 / 3)
            return {"type": "point", "position": to_world[:3, 3].tolist(),
                    "intensity": _rgb(np.asarray(light["radiance"]) * math.pi * r * r)}
        m = to_world @ np.diag([light["radius"]] * 3 + [1.0])
        return {"type": "sphere", "to_world": mi.ScalarTransform4f(m.tolist()), "bsdf": surface,
                "emitter": emitter}
    if kind == "distant":
        return {"type": "directional", "direction": light["axis"],
                "irradiance": _rgb(light.get("irradiance", light["radiance"]))}
    if kind == "dome":
        return {"type": "constant", "radiance": _rgb(light["radiance"])}
    raise NotImplementedError(f"{light['name']}: {kind} light not converted")


def mesh_object(mi, shape: dict):
    """An ``mi.Mesh`` of one described mesh: unshared vertices, face normals."""
    tris = np.asarray(shape["triangles"], dtype=np.float32).reshape(-1, 3)
    props = mi.Properties()
    props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": _rgb(shape["reflectance"])})
    if any(shape["emission"]):
        props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(shape["emission"])})
    mesh = mi.Mesh(shape["name"], len(tris), len(tris) // 3, props, has_vertex_normals=False)
    params = mi.traverse(mesh)
    # flat buffers of the variant's own array types (scalar or JIT)
    params["vertex_positions"] = type(params["vertex_positions"])(tris.reshape(-1))
    params["faces"] = type(params["faces"])(np.arange(len(tris), dtype=np.uint32))
    params.update()
    return mesh


def scene_dict(mi, desc: dict, spp: int, max_depth: int, seed: int = 0, hide_lights: bool = True,
               sampler: str = "independent") -> dict:
    """``mi.load_dict`` input for a described stage (a diffuse-only path tracer). ``sampler``:
    Mitsuba's sampler plugin; ``multijitter`` stratifies each pass's samples (pixel area and
    light samples), which on the corridor's floor beside its light cuts the direct light's
    variance about 5x; passes of different seeds stay independent either way."""
    s = desc["sensor"]
    origin = np.asarray(s["origin"])
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": int(max_depth), "hide_emitters": bool(hide_lights)},
        "sensor": {
            "type": "perspective", "fov": s["fov_x"], "fov_axis": "x",
            "near_clip": s["near"], "far_clip": s["far"],
            "to_world": mi.ScalarTransform4f().look_at(origin=origin.tolist(),
                                                      target=(origin + np.asarray(s["forward"])).tolist(),
                                                      up=s["up"]),
            "film": {"type": "hdrfilm", "width": s["width"], "height": s["height"], "pixel_format": "rgb",
                     "rfilter": {"type": "box"}},
            "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)},
        },
    }
    for i, shape in enumerate(desc["shapes"]):
        scene[f"mesh{i}"] = mesh_object(mi, shape)
    for i, light in enumerate(desc["lights"]):
        scene[f"light{i}"] = _light_shape(mi, light, hide_lights)
    return scene
