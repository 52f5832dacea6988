"""When the dynamic renderer keeps, reprojects or drops its lighting history (the
temporal pass, rbvk/passes/temporal.py), from what changed since the last frame.

A frame's `HistoryKey` names everything the filtered signals depend on. The rules:

- **temporal reprojection** (`--temporal on`, the default) follows the camera and moving
  objects (motion vectors; disocclusions are rejected per pixel by the shader) and
  ACCUMULATEs the running mean of the re-randomised frames while nothing at all changes
  (camera, lights, geometry, toggles: the key is the same; a time step that moves
  nothing changes nothing), so a still view converges as
  1 / sqrt(frames) instead of settling at the blend's noise. Anything that changes ends the
  mean: a camera move or moving geometry REPROJECTs (the history where it was, blended with
  weight max(alpha, 1 / (frames + 1))) and the next still frame starts a new mean on top of
  it; the reprojected history counts as at most 1 / alpha frames there (the shader caps its
  length), so it weighs what an exponential blend of weight alpha is worth, not the frames
  it has seen. It RESETs when the light changes discontinuously: any light's parameters
  (position, direction, radiance, shape; the window's light moves), the direct-light
  toggles or sample count, the estimator, or the mesh topology differ from the last
  frame. After a reset each pixel's weight is 1 / (frames + 1): the first frame after a
  fast light move shows the new lighting alone (no lag). Lighting changed indirectly by a
  moving occluder (its shadow on a static receiver) is not detected: it lags by about
  1 / alpha frames.
- **the reference estimator** ACCUMULATEs the same way while nothing changes, and RESETs
  on any change (no reprojection).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..passes.temporal import ACCUMULATE, REPROJECT, RESET


@dataclass(frozen=True)
class HistoryKey:
    lights: bytes  # FrameLights.signature: every light's un-jittered parameters
    switches: tuple  # estimator, direct on, shadows on, light samples, GI stage present, bundle geometry
    triangles: int
    camera: bytes  # camera-to-world and projection
    geometry: int  # bumped when a time sample moved the triangles (not when it re-read the same ones)


def history_mode(previous: HistoryKey | None, key: HistoryKey, reference: bool) -> int:
    if previous is None:
        return RESET
    if previous == key:
        return ACCUMULATE
    if reference:
        return RESET
    lighting_kept = (previous.lights, previous.switches, previous.triangles) == (key.lights, key.switches,
                                                                                  key.triangles)
    return REPROJECT if lighting_kept else RESET
