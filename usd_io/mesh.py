"""World-space triangles from a USD stage, validated, with every problem reported at once.

``load_triangles(path)`` opens the stage read-only (nothing is ever authored on it),
walks every prim including instance proxies, and collects the faces of every visible
``UsdGeom.Mesh`` whose purpose is ``default`` or ``render``:

* polygons of any vertex count are fan-triangulated ``(v0, vi, vi+1)``;
* winding is made counter-clockwise (front face by the right-hand rule) in world space:
  it is reversed when ``orientation`` is ``leftHanded`` XOR the placement mirrors
  (negative determinant), as a renderer would;
* ``ComputeLocalToWorldTransform`` places each mesh (row vectors: ``p_world = p @ M``),
  and the stage's ``metersPerUnit`` turns units into metres;
* ``PointInstancer`` prototypes are placed by ``ComputeInstanceTransformsAtTime``
  (prototype root transform included, ``invisibleIds``/``inactiveIds`` masked out);
  prototypes may contain nested instancers. As in Hydra, the subtree under an
  instancer is only drawn through it, and only the visibility of the prototype subtree
  (root included) counts, not that of the prototype root's ancestors;
* ``holeIndices`` faces are left out.

Errors (non-finite points, face-vertex indices out of range, ``faceVertexCounts`` not
summing to the index count, ...) are collected over the whole stage and raised together
as one :class:`SceneError`, one ``file: prim path: attribute: what is wrong`` line each.
Recoverable oddities (zero-area faces, which are dropped; subdivision surfaces, which are
baked as their control cage; faces with fewer than 3 vertices) become ``warnings``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .common import SceneError, stage_units
from .common import gf_matrix as _mat, open_stage as _open, tf_message as _tf_message  # noqa: F401

__all__ = ["SceneError", "SceneTriangles", "load_triangles"]

#: A triangle is zero-area when |cross(e1, e2)| <= this times its longest edge squared.
ZERO_AREA_REL = 1e-10
#: At most this many face indices are named in one warning.
_NAMED = 5


@dataclass
class SceneTriangles:
    """Every visible, renderable mesh face of a stage as world-space triangles.

    ``tri_prim[i]`` indexes ``prim_paths`` (the mesh prim, or its instance-proxy path);
    ``tri_face[i]`` is the face of that mesh the triangle came from; ``tri_instance[i]``
    is the (innermost) PointInstancer instance index, or -1 when not point-instanced.
    """

    triangles: np.ndarray  # (T, 3, 3) float64, metres, counter-clockwise = front
    prim_paths: list[str]
    tri_prim: np.ndarray  # (T,) int64
    tri_face: np.ndarray  # (T,) int64
    meters_per_unit: float
    up_axis: str
    warnings: list[str] = field(default_factory=list)
    tri_instance: np.ndarray | None = None  # (T,) int64
    file: str = ""
    #: (T, 3) int64: for each triangle corner, its face-vertex index in its mesh (the
    #: position in faceVertexIndices), to write face-varying primvars back (st1)
    tri_corners: np.ndarray | None = None
    #: prim index -> path of the innermost PointInstancer that places it (point-instanced
    #: prims only), to write per-instance data back
    prim_instancer: dict[int, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.triangles)


def load_triangles(path, frame: float | None = None) -> SceneTriangles:
    """Load the triangles of the USD stage at ``path`` (or of an open ``Usd.Stage``).

    ``frame`` is the time code to evaluate; ``None`` means the stage's start time code
    when it authors one, else the earliest time (the first sample, or the default value).
    Raises :class:`SceneError` naming the file when it is missing or unreadable, or
    listing every problem found in its meshes.
    """
    from pxr import Usd

    stage, file = _open(path)
    if frame is not None:
        time = Usd.TimeCode(float(frame))
    elif stage.HasAuthoredTimeCodeRange():
        time = Usd.TimeCode(stage.GetStartTimeCode())
    else:
        time = Usd.TimeCode.EarliestTime()
    return _Loader(stage, file, time).run()


# --------------------------------------------------------------------------- loading
class _Loader:
    def __init__(self, stage, file: str, time):
        self.stage, self.file, self.time = stage, file, time
        self.errors: list[str] = []
        self.warnings: list[str] = []
        self.mpu, self.up = stage_units(stage, file, self.warnings)
        self.paths: list[str] = []
        self._path_index: dict[str, int] = {}
        self.chunks: list[tuple[np.ndarray, int, np.ndarray, np.ndarray, np.ndarray]] = []
        self._instancers: list[str] = []  # the PointInstancers the walk is inside, innermost last
        self.prim_instancer: dict[int, str] = {}

    def error(self, prim, attribute: str, what: str) -> None:
        self.errors.append(f"{self.file}: {prim.GetPath()}: {attribute}: {what}")

    def warn(self, prim, what: str) -> None:
        self.warnings.append(f"{self.file}: {prim.GetPath()}: {what}")

    def run(self) -> SceneTriangles:
        self._walk(self.stage.GetPseudoRoot(), np.eye(4), (np.eye(4)[None], np.full(1, -1, np.int64)))
        # A prototype shared by several instancers is visited once per instancer.
        self.errors = list(dict.fromkeys(self.errors))
        self.warnings = list(dict.fromkeys(self.warnings))
        if self.errors:
            n = len(self.errors)
            raise SceneError(f"{self.file}: {n} problem{'s' if n != 1 else ''} in the scene:", self.errors)
        if self.chunks:
            tris = np.concatenate([c[0] for c in self.chunks])
            tri_prim = np.concatenate([np.full(len(c[0]), c[1], np.int64) for c in self.chunks])
            tri_face = np.concatenate([c[2] for c in self.chunks])
            tri_inst = np.concatenate([c[3] for c in self.chunks])
            tri_corners = np.concatenate([c[4] for c in self.chunks])
        else:
            tris = np.zeros((0, 3, 3))
            tri_prim = tri_face = tri_inst = np.zeros(0, np.int64)
            tri_corners = np.zeros((0, 3), np.int64)
        return SceneTriangles(tris * self.mpu, self.paths, tri_prim, tri_face, self.mpu, self.up,
                              self.warnings, tri_inst, self.file, tri_corners, self.prim_instancer)

    # ------------------------------------------------------------------ traversal
    def _walk(self, root, base_inv: np.ndarray, placements: tuple[np.ndarray, np.ndarray]) -> None:
        """Collect meshes at and under ``root``. ``placements`` = (S (P,4,4), instance ids
        (P,)): a prim X is placed at ``l2w(X) @ base_inv @ S[k]`` for every k."""
        from pxr import Tf, Usd, UsdGeom

        it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies()))
        for prim in it:
            if not prim.IsA(UsdGeom.Imageable):
                continue
            img = UsdGeom.Imageable(prim)
            # Top-down, so an invisible ancestor has already pruned this subtree: the
            # prim's own opinion completes ComputeVisibility (ancestors of a prototype
            # root are deliberately not consulted, as in Hydra).
            if img.GetVisibilityAttr().Get(self.time) == UsdGeom.Tokens.invisible:
                it.PruneChildren()
                continue
            is_instancer = prim.IsA(UsdGeom.PointInstancer)
            if not (is_instancer or prim.IsA(UsdGeom.Mesh)):
                continue
            if img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                if is_instancer:
                    it.PruneChildren()
                continue
            try:
                rel = _mat(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(self.time)) @ base_inv
            except Tf.ErrorException as exc:  # an xformOp holding a value of the wrong type
                self.error(prim, "xformOpOrder", f"the transform cannot be computed: {_tf_message(exc)}")
                it.PruneChildren()
                continue
            if is_instancer:
                it.PruneChildren()  # its subtree is drawn only through the instances
                self._instancer(prim, (rel @ placements[0], placements[1]))
            else:
                self._mesh(prim, (rel @ placements[0], placements[1]))

    def _instancer(self, prim, placements: tuple[np.ndarray, np.ndarray]) -> None:
        from pxr import UsdGeom

        pi = UsdGeom.PointInstancer(prim)
        t = self.time
        targets = pi.GetPrototypesRel().GetForwardedTargets()
        proto_indices = np.asarray(pi.GetProtoIndicesAttr().Get(t) or [], dtype=np.int64)
        if len(proto_indices) == 0:
            return
        if not targets:
            self.error(prim, "prototypes", f"{len(proto_indices)} instances but no prototype targets")
            return
        bad = (proto_indices < 0) | (proto_indices >= len(targets))
        if bad.any():
            first = int(np.argmax(bad))
            self.error(prim, "protoIndices", f"{int(bad.sum())} indices out of range [0, {len(targets)}) "
                       f"(first: {int(proto_indices[first])} at instance {first})")
            return
        xforms = pi.ComputeInstanceTransformsAtTime(t, t, UsdGeom.PointInstancer.IncludeProtoXform,
                                                    UsdGeom.PointInstancer.IgnoreMask)
        if xforms is None or len(xforms) != len(proto_indices):
            self.error(prim, "positions", "instance transforms cannot be computed (positions, orientations or "
                       f"scales do not match the {len(proto_indices)} protoIndices)")
            return
        inst = np.asarray(xforms, dtype=np.float64).reshape(-1, 4, 4)  # Vt.Matrix4dArray: a buffer
        if not np.all(np.isfinite(inst)):
            bad_inst = np.flatnonzero(~np.isfinite(inst).all(axis=(1, 2)))
            self.error(prim, "positions", f"{len(bad_inst)} instances have non-finite transforms "
                       f"(first: instance {int(bad_inst[0])})")
            return
        mask = np.asarray(pi.ComputeMaskAtTime(t) or [True] * len(proto_indices), dtype=bool)
        for p, target in enumerate(targets):
            proto = self.stage.GetPrimAtPath(target)
            if not proto or not proto.IsValid():
                if np.any(proto_indices == p):
                    self.error(prim, "prototypes", f"target {target} does not exist")
                continue
            chosen = np.flatnonzero((proto_indices == p) & mask)
            if not len(chosen):
                continue
            if not proto.IsA(UsdGeom.Imageable):
                self.error(prim, "prototypes", f"target {target} is not an imageable prim")
                continue
            # Points below the prototype root, in the root's own (children's) space.
            proto_inv = np.linalg.inv(_mat(UsdGeom.Imageable(proto).ComputeLocalToWorldTransform(t)))
            # Instance i maps the prototype root's space (its xform included) into the
            # instancer's space; the instancer's placements take it on to world.
            mats = (inst[chosen][None, :] @ placements[0][:, None]).reshape(-1, 4, 4)
            ids = np.tile(chosen.astype(np.int64), len(placements[0]))
            self._instancers.append(str(prim.GetPath()))
            try:
                self._walk(proto, proto_inv, (mats, ids))
            finally:
                self._instancers.pop()

    # ------------------------------------------------------------------ meshes
    def _mesh(self, prim, placements: tuple[np.ndarray, np.ndarray]) -> None:
        local = self._mesh_local(prim)
        if local is None:
            return
        tris, faces, left_handed, corners = local
        if not len(tris):
            return
        mats, ids = placements
        finite = np.isfinite(mats).all(axis=(1, 2))
        if not finite.all():
            self.error(prim, "xformOp", f"the local-to-world transform is not finite ({int((~finite).sum())} of "
                       f"{len(mats)} placements)")
            return
        # (P, n, 3, 3): every placement of every triangle, in one product.
        world = np.matmul(tris[None], mats[:, None, :3, :3]) + mats[:, None, None, 3, :3]
        # Mirroring placements reverse the winding just like leftHanded does.
        flip = (np.linalg.det(mats[:, :3, :3]) < 0) != left_handed
        world[flip] = world[flip][:, :, [0, 2, 1]]
        fv = np.broadcast_to(corners, (len(mats),) + corners.shape).copy()
        fv[flip] = fv[flip][:, :, [0, 2, 1]]  # corners follow the winding
        n = len(tris)
        world, faces, ids, fv = world.reshape(-1, 3, 3), np.tile(faces, len(mats)), np.repeat(ids, n), fv.reshape(-1, 3)
        # A zero scale, or a placement so far out that float64 loses the triangle's own
        # size, flattens triangles the local test kept; the layout cannot chart those.
        zero = _zero_area(world)
        if zero.any():
            self.warn(prim, f"{int(zero.sum())} triangles of zero area once placed (a zero scale, or coordinates "
                      "beyond float precision) dropped")
            world, faces, ids, fv = world[~zero], faces[~zero], ids[~zero], fv[~zero]
        if not len(world):
            return
        path = str(prim.GetPath())
        index = self._path_index.get(path)
        if index is None:
            index = self._path_index[path] = len(self.paths)
            self.paths.append(path)
        if self._instancers:
            self.prim_instancer[index] = self._instancers[-1]
        self.chunks.append((world, index, faces, ids, fv))

    def _mesh_local(self, prim):
        """(triangles (n,3,3) in the mesh's own space, face of each, leftHanded) or None."""
        from pxr import UsdGeom

        mesh = UsdGeom.Mesh(prim)
        t = self.time
        points_v = mesh.GetPointsAttr().Get(t)
        counts_v = mesh.GetFaceVertexCountsAttr().Get(t)
        indices_v = mesh.GetFaceVertexIndicesAttr().Get(t)
        points = np.asarray(points_v if points_v is not None else [], dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(counts_v if counts_v is not None else [], dtype=np.int64).reshape(-1)
        indices = np.asarray(indices_v if indices_v is not None else [], dtype=np.int64).reshape(-1)
        if not len(counts) and not len(indices):
            return None  # an empty mesh draws nothing; not an error
        ok = True
        nonfinite = ~np.isfinite(points).all(axis=1)
        if nonfinite.any():
            first = int(np.argmax(nonfinite))
            self.error(prim, "points", f"{int(nonfinite.sum())} non-finite points (NaN or inf; first: index {first} "
                       f"= {tuple(float(x) for x in points[first])})")
            ok = False
        if (counts < 0).any():
            self.error(prim, "faceVertexCounts", f"{int((counts < 0).sum())} negative counts")
            ok = False
        elif int(counts.sum()) != len(indices):
            self.error(prim, "faceVertexCounts", f"counts sum to {int(counts.sum())} but faceVertexIndices has "
                       f"{len(indices)} entries")
            ok = False
        out = (indices < 0) | (indices >= len(points))
        if out.any():
            first = int(np.argmax(out))
            self.error(prim, "faceVertexIndices", f"{int(out.sum())} indices out of range [0, {len(points)}) "
                       f"(first: {int(indices[first])} at position {first})")
            ok = False
        if not ok:
            return None

        scheme = mesh.GetSubdivisionSchemeAttr().Get(t)
        if scheme is not None and scheme != UsdGeom.Tokens.none:
            self.warn(prim, f"subdivisionScheme is {scheme!r}: baked as its control cage (no subdivision)")
        left_handed = mesh.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded

        keep = counts >= 3
        if not keep.all():
            small = np.flatnonzero(~keep)
            self.warn(prim, f"{len(small)} faces with fewer than 3 vertices ignored (faces {_name(small)})")
        holes = np.asarray(mesh.GetHoleIndicesAttr().Get(t) or [], dtype=np.int64)
        if len(holes):
            valid = (holes >= 0) & (holes < len(counts))
            if not valid.all():
                self.warn(prim, f"holeIndices: {int((~valid).sum())} out-of-range entries ignored")
            keep[holes[valid]] = False

        # Vectorised fan triangulation: face f with n vertices from offset o gives
        # (o, o+k+1, o+k+2) for k in 0..n-3.
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        faces = np.flatnonzero(keep)
        per_face = counts[faces] - 2
        tri_face = np.repeat(faces, per_face)
        starts = np.repeat(offsets[faces], per_face)
        k = np.arange(len(tri_face)) - np.repeat(np.cumsum(per_face) - per_face, per_face)
        corners = np.stack([starts, starts + k + 1, starts + k + 2], axis=1)
        tris = points[indices[corners]]

        zero = _zero_area(tris)
        if zero.any():
            zfaces = np.unique(tri_face[zero])
            self.warn(prim, f"{int(zero.sum())} zero-area triangles dropped (faces {_name(zfaces)})")
            tris, tri_face, corners = tris[~zero], tri_face[~zero], corners[~zero]
        return tris, tri_face.astype(np.int64), left_handed, corners.astype(np.int64)


def _zero_area(tris: np.ndarray) -> np.ndarray:
    """(n,) True where a triangle's area is zero relative to its longest edge."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    longest = np.max(np.linalg.norm(tris - tris[:, [1, 2, 0]], axis=2), axis=1)
    return area2 <= ZERO_AREA_REL * longest**2


def _name(ids: np.ndarray) -> str:
    shown = ", ".join(str(int(i)) for i in ids[:_NAMED])
    return shown + (f", ... {len(ids) - _NAMED} more" if len(ids) > _NAMED else "")
