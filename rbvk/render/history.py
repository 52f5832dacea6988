"""When the dynamic renderer keeps, reprojects or drops its lighting history (the
temporal pass, rbvk/passes/temporal.py), from what changed since the last frame.

A frame's `HistoryKey` names everything the filtered signals depend on. The rules:

- **temporal reprojection** (`--temporal on`) follows the camera and moving objects
  (motion vectors; disocclusions are rejected per pixel by the shader), so it RESETs
  only when the light changes discontinuously: any light's parameters (position,
  direction, radiance, shape; the window's light moves), the direct-light toggles or
  sample count, the estimator, or the mesh topology differ from the last frame. After a
  reset each pixel's weight is 1 / (frames + 1) until that reaches alpha: the first frame
  after a fast light move shows the new lighting alone (no lag), and the noise falls as
  an equal-weight mean until the exponential blend takes over after 1 / alpha frames.
  Lighting changed indirectly by a moving occluder (its shadow on a static receiver)
  is not detected: it lags by about 1 / alpha frames.
- **the reference estimator** ACCUMULATEs the running mean only while nothing at all
  changes (camera, lights, time, toggles); anything else RESETs it.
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
    time: float | None


def history_mode(previous: HistoryKey | None, key: HistoryKey, reference: bool) -> int:
    if previous is None:
        return RESET
    if reference:
        return ACCUMULATE if previous == key else RESET
    lighting_kept = (previous.lights, previous.switches, previous.triangles) == (key.lights, key.switches,
                                                                                  key.triangles)
    return REPROJECT if lighting_kept else RESET
