"""What one bake of one atlas needs, built once from the scene: `BakePlan`.

The bake loop (rbvk.bake.loop) reads everything from a plan; the pipeline builds one per
atlas (rbvk.bake.pipeline._transport): the whole scene's, a refined atlas's, each sector's.
Its parts say what each stage takes: the surfaces (triangles, materials, opacity,
displacement), the lights, the direction schedule and stop rule, the SH orders, the part
of a vast scene this atlas is (`Sector`), and what the estimate weighs (the cameras' view).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .atlas import Atlas


@dataclass(frozen=True)
class Surfaces:
    """The geometry and materials: triangles (T, 3, 3); albedo and emission (T, 3) per
    triangle or (H, W, 3) per texel (outgoing radiance); presence (T,) the probability
    that a ray meets each triangle (None: all opaque), opacity textures and each texel's
    present fraction (rbvk.bake.opacity); displacement (rbvk.bundle.geometry.Displacement)."""

    triangles: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    presence: np.ndarray | None = None
    opacity_textures: object = None
    texel_presence: np.ndarray | None = None
    displacement: object = None


@dataclass(frozen=True)
class Lights:
    """The lights: a constant dome (radiance rgb) or a lat-long dome texture, DistantLights
    (rbvk.bake.solver.DistantSource) and area lights (AreaSource)."""

    dome_radiance: tuple = (0.0, 0.0, 0.0)
    dome_texture: np.ndarray | None = None
    dome_world_to_texture: np.ndarray | None = None
    distant: tuple = ()
    area: tuple = ()

    @property
    def explicit(self) -> bool:
        """Whether any light is sampled explicitly (the direct-light stage has work)."""
        return bool(self.distant or self.area)


@dataclass(frozen=True)
class Schedule:
    """The exchange loop and when it stops: `solver` "iteration" or "jacobi" (default:
    Jacobi when `bounces` > 0 is given), the most directions (None: the solver's default),
    Jacobi's bounces (None: until a bounce adds less than `bounce_threshold`; 0: direct
    light only), the target error and time limit, the seed, and the exchange batch's
    submission form (`chain_step`)."""

    directions: int | None = None
    bounces: int | None = None
    target_error: float | None = None
    time_limit: float | None = None
    bounce_threshold: float = 0.01
    seed: int = 0
    solver: str | None = None
    chain_step: str = "fused"

    @property
    def method(self) -> str:
        return self.solver or ("jacobi" if self.bounces is not None and self.bounces > 0 else "iteration")


@dataclass(frozen=True)
class Sector:
    """One sector of a vast scene (rbvk.bake.sectors): the bundles aim at `focus` (centre,
    radius); texels where `held` (H, W) keep `held_radiance` (H, W, 3), a coarser whole-scene
    solution's outgoing radiance (sources only, out of the estimates)."""

    focus: tuple | None = None
    held: np.ndarray | None = None
    held_radiance: np.ndarray | None = None


@dataclass
class BakePlan:
    """One atlas's bake: surfaces, lights, schedule, SH orders (`sh_order` for the maps,
    `triangle_sh_order` (T,) each mesh's own, at most that), the bundle resolution, the
    sector, what the estimate weighs (`view`, rbvk.bake.view_weights.View, and its
    texel weights `view_weight`), the refinement (rbvk.bake.refinement.Refinement), the
    checkpoint (rbvk.bake.checkpoint.Checkpoint) and the light probes' grid
    (rbvk.bake.light_probes.probe_grid; None: no probes)."""

    surfaces: Surfaces
    atlas: Atlas
    resolution: int
    lights: Lights = field(default_factory=Lights)
    schedule: Schedule = field(default_factory=Schedule)
    sh_order: int = 0
    triangle_sh_order: np.ndarray | None = None
    sector: Sector = field(default_factory=Sector)
    view: object = None
    view_weight: np.ndarray | None = None
    refine: object = None
    checkpoint: object = None
    probes: tuple | None = None

    @classmethod
    def of(cls, triangles, albedo, emission, atlas: Atlas, directions: int | None = None, bounces: int | None = None,
           resolution: int = 256, seed: int = 0, dome_radiance=(0.0, 0.0, 0.0), distant=(), area_lights=(),
           target_error: float | None = None, time_limit: float | None = None, bounce_threshold: float = 0.01,
           dome_texture=None, dome_world_to_texture=None, sh_order: int = 0, triangle_sh_order=None, focus=None,
           held=None, held_radiance=None, displacement=None, presence=None, opacity_textures=None,
           texel_presence=None, solver: str | None = None, chain_step: str = "fused", refine=None,
           view_weight=None, checkpoint=None, view=None, probes=None) -> "BakePlan":
        """A plan from flat keywords (tests and one-off bakes)."""
        return cls(Surfaces(triangles, albedo, emission, presence, opacity_textures, texel_presence, displacement),
                   atlas, resolution,
                   Lights(dome_radiance, dome_texture, dome_world_to_texture, tuple(distant), tuple(area_lights)),
                   Schedule(directions, bounces, target_error, time_limit, bounce_threshold, seed, solver,
                            chain_step),
                   sh_order, triangle_sh_order, Sector(focus, held, held_radiance),
                   view, view_weight if view_weight is not None or view is None else view.weight, refine, checkpoint,
                   probes)
