"""Light-leak fixing: texels whose sample point lies inside or behind geometry.

A texel of a floor under a box standing on it, or of a wall end that runs into another
wall, has part or all of its surface enclosed: bilinear lookups next to the box would
average in its black (or, through a thin wall, the far side's) value. As Bakery and
Unity do, each texel is tested and fixed, not averaged in:

1. **test** surface points: a point is *enclosed* when more than `ENCLOSED_TOLERANCE`
   of the rays of its front hemisphere first meet a back face (inside a closed mesh
   every ray does, in open space none), or more than `BEHIND_TOLERANCE` meet one within
   BACKFACE_NEAR_PIXELS bundle pixels (just behind a single-sided wall, which a texel
   straddling it would leak through). On the GPU the rays are the lines of ray-bundles
   (rbvk.passes.backface_test); `backface_fractions_numpy` is the exact reference.
2. **probe** each texel's centre and its four corner sub-cells; where any probe is
   enclosed, the texel and its 8 neighbours get all their sub-cells (the atlas's 4x4
   supersampling) tested.
3. **fix**: an enclosed centre moves to the open sub-cell nearest to it on the texel's
   own surface (Bakery's approach); the texel keeps only the sub-cells connected to its
   sample point through open ones (`mask`), so the exchange deposits nothing from the
   enclosed part nor from the far side of a wall it straddles, and its estimate is
   normalised by that visible area. A texel with no open sub-cell, or with open cells on
   both sides of a wall thinner than a texel, is *invalid*: it gets no deposits and
   `fill_invalid` gives it its darkest valid neighbour, as gutters are dilated.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..layouts import CONSTANTS
from .atlas import SUPERSAMPLE, Atlas, subsample_area, surface_points, texel_points

log = logging.getLogger("rbvk.bake")

ENCLOSED_TOLERANCE = 0.5  # enclosed above this fraction of back-face hits (inside a closed mesh: 1)
BEHIND_TOLERANCE = 0.1  # or above this fraction of near back-face hits (behind a single-sided wall)
NEAR_PIXELS = CONSTANTS["BACKFACE_NEAR_PIXELS"]
PROBE_DIRECTIONS = 32  # bundle directions of the test: one ray of each point's hemisphere each
LIFT_PIXELS = 1.5  # the tested point is lifted this many bundle pixels (glsl/passes/backface_test.comp)
ALL_CELLS = (1 << SUPERSAMPLE ** 2) - 1
CORNER_CELLS = (0, SUPERSAMPLE - 1, SUPERSAMPLE * (SUPERSAMPLE - 1), SUPERSAMPLE ** 2 - 1)


@dataclass
class TexelValidity:
    points: np.ndarray  # (H*W, 2, 4) fixed sample points and normals (world), as atlas.texel_points
    valid: np.ndarray  # (H, W) covered texels whose value is their own
    mask: np.ndarray  # (H, W) bit k: sub-cell k (row-major) deposits into the texel
    visible_area: np.ndarray  # (H, W) world area of the masked sub-cells
    moved: int = 0  # texels whose sample point moved out of geometry
    trimmed: int = 0  # texels that keep only part of their sub-cells
    invalid: int = 0  # covered texels filled from their neighbours

    def without(self, texels: np.ndarray) -> "TexelValidity":
        """These covered texels (H, W) made invalid too (a cutout's cut-away part: nothing
        there receives or is seen), so `fill_invalid` fills them from their neighbours."""
        drop = texels & self.valid
        if not drop.any():
            return self
        points = self.points.copy()
        points[drop.ravel(), 1, 3] = 0.0
        return TexelValidity(points, self.valid & ~drop, np.where(drop, 0, self.mask), np.where(drop, 0.0,
                             self.visible_area), self.moved, self.trimmed, self.invalid + int(drop.sum()))

    def sample_points(self) -> np.ndarray:
        """`points` with the normal's w = 1 + the bits of the cut-off sub-cells where
        covered (0 stays uncovered or invalid), as the exchange pass reads them
        (glsl/include/lightmap.glsl: cell_deposits); the other passes test w == 0 only."""
        out = self.points.copy()
        out[:, 1, 3] = np.where(out[:, 1, 3] > 0, 1 + (ALL_CELLS & ~self.mask.ravel()), 0)
        return out


def ray_first_hits(origins: np.ndarray, dirs: np.ndarray, triangles: np.ndarray):
    """Exact first hits of rays (n, 3) along `dirs` (n, 3) with triangles (T, 3, 3)
    (Moeller-Trumbore, both sides): (t (n,), inf where none; triangle index (n,), -1)."""
    a = triangles[:, 0]
    e1, e2 = triangles[:, 1] - a, triangles[:, 2] - a
    best_t = np.full(len(origins), np.inf)
    best = np.full(len(origins), -1)
    for start in range(0, len(triangles), 256):
        sl = slice(start, start + 256)
        p = np.cross(dirs[:, None], e2[None, sl])
        det = np.einsum("tj,ntj->nt", e1[sl], p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = origins[:, None] - a[None, sl]
        u = np.einsum("ntj,ntj->nt", s, p) * inv
        q = np.cross(s, e1[None, sl])
        v = np.einsum("nj,ntj->nt", dirs, q) * inv
        t = np.einsum("tj,ntj->nt", e2[sl], q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        t = np.where(hit, t, np.inf)
        k = np.argmin(t, axis=1)
        tk = t[np.arange(len(t)), k]
        closer = tk < best_t
        best_t[closer], best[closer] = tk[closer], k[closer] + start
    return best_t, best


def backface_fractions_numpy(points: np.ndarray, triangles: np.ndarray, directions: np.ndarray,
                             lift: float, near: float) -> np.ndarray:
    """The reference of the GPU test: for points (n, 2, 4) (world position, normal),
    lifted `lift` metres along their normals, the fractions (n, 2) of the lines
    `directions` (m, 3), each followed into the point's front hemisphere, whose first
    hit is a back face (a triangle whose normal faces along the ray), and a back face
    within `near` metres."""
    x = points[:, 0, :3] + lift * points[:, 1, :3]
    normals = points[:, 1, :3]
    tri_n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    back, close, tested = np.zeros(len(points)), np.zeros(len(points)), np.zeros(len(points))
    for d in np.asarray(directions, float):
        side = np.sign(normals @ d)
        w = side[:, None] * d
        t, tri = ray_first_hits(x, w, triangles)
        hit = np.isfinite(t) & (side != 0)
        facing_away = np.einsum("nj,nj->n", tri_n[np.maximum(tri, 0)], w) > 0
        back += hit & facing_away
        close += hit & facing_away & (t <= near)
        tested += side != 0
    counts = np.stack([back, close], axis=1)
    return np.divide(counts, tested[:, None], out=np.zeros_like(counts), where=tested[:, None] > 0)


def is_enclosed(fractions: np.ndarray) -> np.ndarray:
    """(n,) bool from (n, 2) back-face fractions (any distance, near)."""
    return (fractions[:, 0] > ENCLOSED_TOLERANCE) | (fractions[:, 1] > BEHIND_TOLERANCE)


def _cell_uv(atlas: Atlas, texels: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Atlas positions (n, 2) of sub-cell centres `cells` (n,) of texels (n,) (flat index)."""
    s = SUPERSAMPLE
    ys, xs = np.divmod(texels, atlas.width)
    cy, cx = np.divmod(cells, s)
    return np.stack([(xs + (cx + 0.5) / s) / atlas.width, (ys + (cy + 0.5) / s) / atlas.height], axis=1)


def _connected(open_cells: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """(n, s*s) bool: the cells 4-connected to `seed` (n,) through `open_cells`."""
    s = SUPERSAMPLE
    grid = open_cells.reshape(-1, s, s)
    reach = np.zeros_like(grid)
    reach.reshape(-1, s * s)[np.arange(len(seed)), seed] = True
    reach &= grid
    for _ in range(s * s):
        grown = reach.copy()
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown[:, :, 1:] |= reach[:, :, :-1]
        grown[:, :, :-1] |= reach[:, :, 1:]
        grown &= grid
        if np.array_equal(grown, reach):
            break
        reach = grown
    return reach.reshape(-1, s * s)


def classify_texels(atlas: Atlas, triangles: np.ndarray, backface_fractions, displacement=None,
                    near: float | None = None) -> TexelValidity:
    """Test, move and mask the atlas's texels; `backface_fractions(points (n, 2, 4))`
    gives each world point's (n, 2) back-face fractions (the GPU pass or the numpy
    reference). Texels of displaced triangles keep their (displaced) sample points
    untested: their cells' points would lie on the undisplaced surface. With `near`
    (the test's near distance in metres), points less than that behind a triangle their
    own passes through are enclosed too (rbvk.bake.crossings: the lifted ray test cannot
    see them)."""
    s2 = SUPERSAMPLE ** 2
    h, w = atlas.height, atlas.width
    points = texel_points(atlas, triangles, displacement)
    # an atlas made without sub-cell owners: each covered texel's cells are its triangle's
    cells = atlas.subsample_triangle
    if cells is None:
        cells = np.repeat(atlas.texel_triangle[..., None], s2, axis=2)
    owner = cells.reshape(h * w, s2)
    displaced = np.zeros(len(triangles), bool) if displacement is None else displacement.mask(len(triangles))
    covered = np.flatnonzero(atlas.texel_triangle.ravel() >= 0)
    cell_area = subsample_area(atlas, triangles).reshape(h * w, s2)
    mask = np.zeros(h * w, np.int64)
    mask[covered] = ALL_CELLS
    visible = atlas.texel_area.ravel().copy()
    valid = np.zeros(h * w, bool)
    valid[covered] = True

    # 1. probes: the centre and the four corner sub-cells that lie on a triangle
    covered = covered[~displaced[atlas.texel_triangle.ravel()[covered]]]
    corner_texel = np.repeat(covered, len(CORNER_CELLS))
    corner_cell = np.tile(CORNER_CELLS, len(covered))
    on = owner[corner_texel, corner_cell] >= 0
    corner_texel, corner_cell = corner_texel[on], corner_cell[on]
    probes = np.concatenate([points[covered], surface_points(atlas, triangles, owner[corner_texel, corner_cell],
                                                             _cell_uv(atlas, corner_texel, corner_cell))])
    enclosed = is_enclosed(backface_fractions(probes))
    behind = _CrossingTest(atlas, triangles, displaced, near)
    enclosed[:len(covered)] |= behind(points[covered, 0, :3], atlas.texel_triangle.ravel()[covered])
    suspect = np.zeros(h * w, bool)
    suspect[covered[enclosed[:len(covered)]]] = True
    suspect[corner_texel[enclosed[len(covered):]]] = True
    suspect |= behind.cells_behind(owner)
    if not suspect.any():
        return TexelValidity(points, valid.reshape(h, w), mask.reshape(h, w), visible.reshape(h, w))
    centre_enclosed = np.zeros(h * w, bool)
    centre_enclosed[covered[enclosed[:len(covered)]]] = True

    # 2. every sub-cell of the suspects and their 8 neighbours
    grid = suspect.reshape(h, w)
    near = grid.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= np.roll(np.roll(grid, dy, 0), dx, 1)
    owners = atlas.texel_triangle.ravel()
    tested = np.flatnonzero(near.ravel() & (owners >= 0) & ~displaced[np.maximum(owners, 0)])
    cell_texel, cell = np.repeat(tested, s2), np.tile(np.arange(s2), len(tested))
    cell_owner = owner[cell_texel, cell]
    on = (cell_owner >= 0) & ~displaced[np.maximum(cell_owner, 0)]
    shut = np.zeros(len(cell), bool)
    cell_points = surface_points(atlas, triangles, cell_owner[on], _cell_uv(atlas, cell_texel[on], cell[on]))
    shut[on] = is_enclosed(backface_fractions(cell_points)) | behind(cell_points[:, 0, :3], cell_owner[on])
    open_cells = (~shut).reshape(-1, s2)
    owned_open = (on & ~shut).reshape(-1, s2)

    # 3. the sample point: the centre where open, else the open owned sub-cell nearest it
    s = SUPERSAMPLE
    cy, cx = np.divmod(np.arange(s2), s)
    dist = (cx + 0.5 - s / 2) ** 2 + (cy + 0.5 - s / 2) ** 2
    seed = np.argmin(np.where(owned_open, dist, np.inf), axis=1)
    has_open = owned_open.any(axis=1)
    moving = centre_enclosed[tested] & has_open
    if moving.any():
        t, c = tested[moving], seed[moving]
        points[t] = surface_points(atlas, triangles, owner[t, c], _cell_uv(atlas, t, c))
    keep = _connected(open_cells, seed) & has_open[:, None]
    # Open cells cut off from the sample point: the texel straddles a wall thinner than a
    # texel, and whichever side it kept, bilinear lookups on the other side would blend
    # it in (light through the wall). Such texels take their darkest neighbour instead.
    split = (owned_open & ~keep).any(axis=1)
    trimmed = has_open & ~moving & (on.reshape(-1, s2) & ~keep).any(axis=1)
    mask[tested] = (keep * (1 << np.arange(s2))).sum(axis=1)
    visible[tested] = (cell_area[tested] * keep).sum(axis=1)
    invalid = ~has_open | split | (visible[tested] <= 0)
    moving &= ~invalid
    valid[tested[invalid]] = False
    mask[tested[invalid]] = 0
    points[tested[invalid], 1, 3] = 0.0  # no direct light either: filled from neighbours
    return TexelValidity(points, valid.reshape(h, w), mask.reshape(h, w), visible.reshape(h, w),
                         moved=int(moving.sum()), trimmed=int((trimmed & ~invalid).sum()), invalid=int(invalid.sum()))


class _CrossingTest:
    """Points just behind a triangle their own crosses (rbvk.bake.crossings), or none
    when `near` is None or nothing crosses."""

    def __init__(self, atlas: Atlas, triangles: np.ndarray, displaced: np.ndarray, near: float | None):
        from .crossings import Crossings, find_crossings

        self.atlas, self.triangles, self.near = atlas, triangles, near
        empty = Crossings(np.zeros(len(triangles) + 1, np.int64), np.zeros(0, np.int64))
        self.crossings = find_crossings(triangles) if near else empty
        self.crossing = self.crossings.crossing() & ~displaced

    def __call__(self, points: np.ndarray, owners: np.ndarray) -> np.ndarray:
        from .crossings import behind_partner

        out = np.zeros(len(points), bool)
        on = self.crossing[np.maximum(owners, 0)] & (owners >= 0)
        if on.any():
            out[on] = behind_partner(points[on], owners[on], self.triangles, self.crossings, self.near)
        return out

    def cells_behind(self, owner: np.ndarray) -> np.ndarray:
        """(H*W,) bool: texels with a sub-cell (owners (H*W, s^2)) behind a crossing."""
        texel, cell = np.nonzero((owner >= 0) & self.crossing[np.maximum(owner, 0)])
        out = np.zeros(len(owner), bool)
        if len(texel):
            pts = surface_points(self.atlas, self.triangles, owner[texel, cell], _cell_uv(self.atlas, texel, cell))
            out[texel[self(pts[:, 0, :3], owner[texel, cell])]] = True
        return out



def probe_directions(seed: int = 0) -> np.ndarray:
    """The bundle directions of the test (spherical Fibonacci, seeded rotation)."""
    from ..bundle.directions import bundle_directions

    return bundle_directions(PROBE_DIRECTIONS, seed * 31 + 17)


def bundle_backface_test(device, commands, tracer, seed: int = 0):
    """`backface_fractions` for classify_texels on ray-bundles: PROBE_DIRECTIONS
    directions through `tracer` (its consumers are restored afterwards)."""
    from ..passes.backface_test import BackfaceTestPass

    rng = np.random.default_rng(seed + 7777)
    directions = probe_directions(seed)

    def fractions(points: np.ndarray) -> np.ndarray:
        if len(points) == 0:
            return np.zeros((0, 2))
        rel = points.copy()
        rel[:, 0, :3] -= tracer.geometry.center
        previous = list(tracer.consumers)
        with BackfaceTestPass(device, commands, tracer, rel) as test:
            tracer.set_consumers([test])
            try:
                tracer.trace_batch(directions, rng.uniform(-0.5, 0.5, (len(directions), 2)))
            finally:
                tracer.set_consumers(previous)
            return test.fractions()

    return fractions


def fill_invalid(image: np.ndarray, validity: TexelValidity, covered: np.ndarray) -> np.ndarray:
    """Covered invalid texels take their darkest valid (or already filled) covered
    4-neighbour, ring by ring, as gutters are dilated: never across uncovered texels,
    so charts do not bleed into each other, and never the mean of both sides of a wall,
    so light does not leak through it (a dark junction texel is the lesser error)."""
    from .textures import dilate

    todo = covered & ~validity.valid
    if not todo.any():
        return image
    flat = image.reshape(image.shape[:2] + (-1,))
    filled = dilate(flat, validity.valid, texels=int(max(image.shape[:2])), region=covered, darkest=True)
    return np.where(todo[..., None], filled, flat).reshape(image.shape)


def log_counts(validity: TexelValidity, covered: int) -> None:
    log.info("light leaks: %d covered texels; %d sample points moved out of geometry, %d trimmed to their "
             "visible part, %d invalid (filled from their neighbours)", covered, validity.moved, validity.trimmed,
             validity.invalid)
