"""Comparing a frame of the dynamic renderer with a path-traced image of the same camera
(benchmarks/bench_reference_mode.py and tests/render/test_reference_vs_mitsuba.py).

rbvk shades each pixel's centre; a path tracer with a box filter integrates the pixel's
area. The two agree only where the pixel's footprint is one plane, so comparisons use
`compared_pixels`: surface pixels whose 3x3 neighbours lie on their tangent plane
(`planar_mask`), minus the pixels where the camera looks through an area light's shape
(`behind_lights`: Mitsuba's path integrator counts the pass through the invisible,
null-BSDF light as a bounce, so at a small max_depth the surface behind it loses its
last bounce; rbvk sees the surface as it is).
"""
from __future__ import annotations

import numpy as np


def planar_mask(position: np.ndarray, normal: np.ndarray, eye: np.ndarray, plane_tolerance: float = 2e-3,
                normal_degrees: float = 5.0) -> np.ndarray:
    """(H, W) bool from the G-buffer's position (w = hit) and normal images, `eye` in the
    positions' coordinates: neighbours within `plane_tolerance` x the eye distance of the
    pixel's tangent plane and with normals within `normal_degrees`."""
    hit = position[..., 3] > 0
    p, n = position[..., :3].astype(np.float64), normal[..., :3].astype(np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    dist = np.linalg.norm(p - eye, axis=-1)
    h, w = hit.shape
    core = (slice(1, h - 1), slice(1, w - 1))
    ok = np.zeros_like(hit)
    ok[core] = hit[core]
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near = (slice(1 + dy, h - 1 + dy), slice(1 + dx, w - 1 + dx))
            on_plane = np.abs(np.sum((p[near] - p[core]) * n[core], -1)) <= plane_tolerance * dist[core]
            aligned = np.sum(n[near] * n[core], -1) >= np.cos(np.radians(normal_degrees))
            ok[core] &= hit[near] & on_plane & aligned
    return ok


def behind_lights(lights, world_to_clip: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: pixels whose centre sees a rect or disk light's shape (its bounding
    rectangle), grown by one pixel (the path tracer's box filter reaches that far).
    `lights`: usd_io Light objects; `world_to_clip` from world metres (Vulkan: y down)."""
    ys, xs = np.mgrid[0:height, 0:width]
    pixel = np.stack([(xs + 0.5) / width * 2 - 1, (ys + 0.5) / height * 2 - 1], -1)
    out = np.zeros((height, width), bool)
    for light in lights:
        if light.kind not in ("rect", "disk"):
            continue
        a, b = (light.width / 2, light.height / 2) if light.kind == "rect" else (light.radius, light.radius)
        corners = np.array([[-a, -b, 0, 1], [a, -b, 0, 1], [a, b, 0, 1], [-a, b, 0, 1]]) @ light.transform
        clip = corners @ world_to_clip.T
        if np.any(clip[:, 3] <= 0):
            continue
        ndc = clip[:, :2] / clip[:, 3:4]
        sides = []
        for i in range(4):  # a convex quad: inside where the pixel is on the same side of all edges
            e, d = ndc[(i + 1) % 4] - ndc[i], pixel - ndc[i]
            sides.append(e[0] * d[..., 1] - e[1] * d[..., 0] >= 0)
        out |= np.all(sides, axis=0) | ~np.any(sides, axis=0)
    grown = out.copy()
    grown[1:] |= out[:-1]
    grown[:-1] |= out[1:]
    grown2 = grown.copy()
    grown2[:, 1:] |= grown[:, :-1]
    grown2[:, :-1] |= grown[:, 1:]
    return grown2


def compared_pixels(position, normal, eye, lights, world_to_clip) -> np.ndarray:
    h, w = position.shape[:2]
    return planar_mask(position, normal, eye) & ~behind_lights(lights, world_to_clip, w, h)


def relative_rmse(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """RMS(image - reference) / RMS(reference) over the masked pixels, RGB."""
    d = image[..., :3][mask] - reference[..., :3][mask]
    return float(np.sqrt(np.mean(d * d)) / np.sqrt(np.mean(reference[..., :3][mask] ** 2)))


def channel_ratios(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(3,) mean of the image over the mean of the reference, per channel."""
    return image[..., :3][mask].mean(0) / reference[..., :3][mask].mean(0)


def rmse_over_mean(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """RMS(image - reference) / mean(reference) over the masked pixels, RGB
    (benchmarks/bench_accuracy.py's headline: dark pixels weigh as much as bright ones)."""
    d = image[..., :3][mask] - reference[..., :3][mask]
    return float(np.sqrt(np.mean(d * d)) / np.mean(reference[..., :3][mask]))


def box_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Means of factor x factor pixel blocks (H, W, C) (the low-frequency part of an image)."""
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[:h * factor, :w * factor].reshape(h, factor, w, factor, -1).mean(axis=(1, 3))
