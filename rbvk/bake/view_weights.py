"""Where the stage's cameras look: each light-map texel's share of the image a renderer
draws from them, so the bake's error estimate measures what the headline metric
measures (the RMSE of the rendered image over its mean, emitters seen directly left
out) instead of an average over surface area.

The two differ most where the view is uneven: a corridor's camera sees its bright end
wall at 40 times the mean radiance and its ceiling barely, a top view of a small bright
quad gives the quad a tenth of the image's squared signal. An area-weighted estimate was
0.18 to 0.6 of the measured error there (BENCHMARKS.md section 22).

How: the bake's own renderer (rbvk.render.offline.draw_lightmap, the lookup `rbvk render`
does) draws the scene from each camera with a "light map" whose texel (i, j) holds its
own coordinates (j, i). A bilinear lookup of a linear function returns it exactly, so
each pixel reads the continuous texel position its lookup uses; the pixel's bilinear
weights are splatted back onto the four texels. Light shapes (UsdLux lights, drawn from
their sampling maps) and emissive triangles are drawn as occluders that mark their
pixels, which the metric leaves out. Each camera's weights sum to one; several cameras
count alike.
"""
from __future__ import annotations

import dataclasses
import logging

import numpy as np

log = logging.getLogger(__name__)

VIEW_PIXELS = 512  # the longer side of the image the weights are drawn at (the headline's 512^2)
LIGHT_GRID = 16  # each light shape drawn as LIGHT_GRID^2 quads of its sampling map
EXCLUDED = -1.0e3  # the occluders' "emission" in the blue channel: a pixel left out


def stage_cameras(stage) -> list[str]:
    """Paths of the stage's perspective UsdGeom.Cameras, in traversal order."""
    from pxr import Usd, UsdGeom

    out = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Camera):
            cam = UsdGeom.Camera(prim)
            if cam.GetProjectionAttr().Get() in (None, UsdGeom.Tokens.perspective):
                out.append(str(prim.GetPath()))
    return out


def image_size(stage, camera: str, frame=None) -> tuple[int, int]:
    """(width, height) with the camera's aperture aspect and VIEW_PIXELS on the longer side."""
    from pxr import UsdGeom

    from ..usd_io.common import resolve_time

    gf = UsdGeom.Camera(stage.GetPrimAtPath(camera)).GetCamera(resolve_time(frame))
    aspect = float(gf.horizontalAperture) / max(float(gf.verticalAperture), 1e-30)
    if not np.isfinite(aspect) or aspect <= 0:
        aspect = 1.0  # load_camera names what is wrong with such a camera
    if aspect >= 1:
        return VIEW_PIXELS, max(int(round(VIEW_PIXELS / aspect)), 1)
    return max(int(round(VIEW_PIXELS * aspect)), 1), VIEW_PIXELS


def light_triangles(lights, grid: int = LIGHT_GRID) -> np.ndarray:
    """(n, 3, 3) triangles over the shapes of area lights (solver.AreaSource: `draw` maps
    the unit square onto the surface), grid x grid quads each; a point light's collapse."""
    s = (np.arange(grid + 1) + 0.0) / grid
    u, v = np.meshgrid(s, s, indexing="xy")
    corners = np.stack([u.ravel(), v.ravel()], axis=1)
    i = np.arange(grid)
    a = (i[None, :] + (grid + 1) * i[:, None]).ravel()
    quads = np.stack([a, a + 1, a + grid + 2, a + grid + 1], axis=1)
    out = []
    for light in lights:
        p = np.asarray(light.draw(corners)[0], float)
        out += [p[quads[:, [0, 1, 2]]], p[quads[:, [0, 2, 3]]]]
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _lookup_scene(triangles, uvs, atlas_shape, emitting, presence, displacement, occluders) -> tuple:
    """rbvk.render.offline.draw_lightmap's scene: the bake's triangles with their atlas
    uvs, albedo pi (so a pixel returns the looked-up value itself), a coordinates map,
    and the occluders (light shapes, emissive triangles) marked by their emission."""
    from ..layouts import MATERIAL_TEXTURE
    from ..render.offline import SHMaps
    from .texel_materials import PackedTextures

    h, w = atlas_shape
    tris = np.concatenate([np.asarray(triangles, float), occluders])
    n, extra = len(tris), len(occluders)
    uv = np.concatenate([np.asarray(uvs, float), np.zeros((extra, 3, 2))])
    marked = np.concatenate([np.asarray(emitting, bool), np.ones(extra, bool)])
    albedo = np.where(marked[:, None], 0.0, np.pi) * np.ones((n, 3))
    emission = np.where(marked[:, None], [0.0, 0.0, EXCLUDED], 0.0)
    jj, ii = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    coordinates = np.stack([jj, ii, np.ones_like(jj)], axis=-1)
    opacity = np.zeros((n, 2), np.float32)
    opacity[:, 0] = 1.0
    if presence is not None:
        opacity[:len(triangles), 0] = np.asarray(presence, float)
    packed = PackedTextures(np.zeros((0, 4), np.float32), np.zeros(0, MATERIAL_TEXTURE.dtype),
                            np.full((n, 4), -1, np.int32), *(np.zeros((n, 3, 2), np.float32) for _ in range(3)),
                            opacity, np.zeros((n, 3, 2), np.float32), np.zeros((n, 4), np.float32))
    if displacement is not None:  # the occluders are drawn flat
        mask = np.concatenate([displacement.mask(len(triangles)), np.zeros(extra, bool)])
        pad = [np.zeros((extra,) + np.shape(a)[1:]) for a in (displacement.normals, displacement.uvs)]
        displacement = dataclasses.replace(
            displacement, displaced=mask,
            normals=np.concatenate([displacement.normals, pad[0]]) if displacement.displaced is None
            else displacement.normals, uvs=np.concatenate([displacement.uvs, pad[1]])
            if displacement.displaced is None else displacement.uvs)
    return tris, uv, albedo, emission, coordinates, SHMaps(np.zeros(n, np.int32)), packed, displacement


def splat(lookups: np.ndarray, atlas_shape: tuple[int, int]) -> np.ndarray:
    """(H, W) weights: each pixel of `lookups` (h, w, 4: texel x, y, marker, coverage)
    that sees a lit surface gives its four bilinear weights to the texels it reads."""
    h, w = atlas_shape
    x, y, marker, covered = (lookups[..., k].ravel().astype(np.float64) for k in range(4))
    seen = (covered > 0.5) & (marker > 0)  # hit, and not an occluder's mark
    x, y = np.clip(x[seen], 0, w - 1), np.clip(y[seen], 0, h - 1)
    x0, y0 = np.minimum(np.floor(x).astype(int), w - 2 if w > 1 else 0), \
        np.minimum(np.floor(y).astype(int), h - 2 if h > 1 else 0)
    fx, fy = x - x0, y - y0
    out = np.zeros(h * w)
    for dy, dx, wt in ((0, 0, (1 - fx) * (1 - fy)), (0, 1, fx * (1 - fy)), (1, 0, (1 - fx) * fy), (1, 1, fx * fy)):
        yy, xx = np.minimum(y0 + dy, h - 1), np.minimum(x0 + dx, w - 1)
        np.add.at(out, yy * w + xx, wt)
    return out.reshape(h, w)


@dataclasses.dataclass
class View:
    """What the error cameras see: `weight` (H, W) each texel's share (each camera's
    summing to 1), and the pixels wholly on lit surfaces: `pixels` (P, SUBPIXELS^2, 2)
    the continuous texel positions their sub-pixel lookups read (x, y; texel centres at
    integers), `pixel_weight` (P,) each one's share of its camera's image (rbvk.bake.
    lookup_probes draws its probes from them)."""
    weight: np.ndarray
    pixels: np.ndarray
    pixel_weight: np.ndarray


SUBPIXELS = 2  # the view is drawn at 2 x 2 lookups a pixel: a probe averages what its pixel does


def view_weights(device, commands, stage, cameras: list[str], triangles, uvs, atlas_shape, emitting, presence=None,
                 displacement=None, lights=(), frame=None) -> np.ndarray | None:
    """(H, W) texel weights of the image seen from `cameras` (paths on `stage`), each
    camera's summing to 1; None when no camera sees a lit surface (`camera_view`'s)."""
    view = camera_view(device, commands, stage, cameras, triangles, uvs, atlas_shape, emitting, presence,
                       displacement, lights, frame)
    return None if view is None else view.weight


MIN_VIEW_PIXELS = 64  # the view's longer side, at the least, when device memory refuses a larger one


def _drawn_within_memory(device, commands, scene, stage, camera: str, width: int, height: int, frame,
                         shrunk: set):
    """(lookups, width, height): the camera's texel lookups at SUBPIXELS^2 a pixel of a
    width x height image, or, where device memory (the bake's budget) refuses its render
    targets, of one half as wide and high, down to MIN_VIEW_PIXELS, with a warning (once
    for each (camera, size) in `shrunk`, which a bake keeps for all its atlases): the view
    only weighs the texels, and a coarser image weighs them nearly alike."""
    from ..render.offline import draw_lightmap
    from ..usd_io.camera import load_camera
    from ..vk.errors import OutOfDeviceMemory

    s = SUBPIXELS
    while True:
        view = dataclasses.replace(load_camera(stage, camera, s * width, s * height, frame), exposure=1.0)
        try:
            with device.released_on_error():
                return draw_lightmap(device, commands, scene, view, s * width, s * height, samples=1), width, height
        except OutOfDeviceMemory as exc:
            if max(width, height) // 2 < MIN_VIEW_PIXELS:
                raise
            said = (camera, width, height) in shrunk
            shrunk.add((camera, width, height))
            (log.debug if said else log.warning)(
                "%s: out of device memory for the error estimate's %dx%d view (%s): drawing it at %dx%d", camera,
                width, height, exc, max(width // 2, 1), max(height // 2, 1))
            width, height = max(width // 2, 1), max(height // 2, 1)


def camera_view(device, commands, stage, cameras: list[str], triangles, uvs, atlas_shape, emitting, presence=None,
                displacement=None, lights=(), frame=None, shrunk: set | None = None) -> View | None:
    """The View from `cameras` (paths on `stage`); None when no camera sees a lit surface.
    `shrunk`: the views already said to be drawn smaller (a bake's, across its atlases)."""
    from ..usd_io.common import SceneError

    occluders = light_triangles(lights)
    scene = _lookup_scene(triangles, uvs, atlas_shape, emitting, presence, displacement, occluders)
    total = np.zeros(atlas_shape)
    pixels, pixel_weight = [], []
    s = SUBPIXELS
    for camera in cameras:
        try:
            width, height = image_size(stage, camera, frame)
            lookups, width, height = _drawn_within_memory(device, commands, scene, stage, camera, width, height,
                                                          frame, set() if shrunk is None else shrunk)
        except SceneError as exc:  # a broken camera does not stop the bake, it only has no view
            log.warning("%s; left out of the error estimate's view", exc)
            continue
        weights = splat(lookups, atlas_shape)
        if weights.sum() > 0:
            total += weights / weights.sum()
        else:
            log.warning("%s: sees no lit surface of the bake; left out of the error estimate's view", camera)
            continue
        blocks = lookups[: s * height, : s * width].reshape(height, s, width, s, -1).transpose(0, 2, 1, 3, 4)
        blocks = blocks.reshape(height * width, s * s, -1)
        whole = ((blocks[..., 3] > 0.5) & (blocks[..., 2] > 0)).all(axis=1)
        if whole.any():
            pixels.append(blocks[whole][..., :2].astype(np.float64))
            pixel_weight.append(np.full(int(whole.sum()), 1.0 / whole.sum()))
    if total.sum() <= 0:
        return None
    if not pixels:
        return View(total, np.zeros((0, s * s, 2)), np.zeros(0))
    return View(total, np.concatenate(pixels), np.concatenate(pixel_weight))
