"""Malformed and hostile stages generated from the valid sources (tests/fuzz/sources.py).

A case is (mutation class, source, seed). `build(case, folder)` writes the source into
`folder/input`, applies the class's mutation with a generator seeded by the case (so
each case is reproducible and the corpus is the product classes x sources x seeds, not
a hand-written file each), and returns the stage with the command-line arguments the
case adds to `rbvk bake` and `rbvk render`. Mutations edit the layer through Sdf, so a
mutant is always a well-formed layer holding the bad value (a layer that does not parse
is its own class, `corrupt_layer`); file-level classes (textures, UDIM tiles, cycles,
escaping paths) live in tests/fuzz/file_mutations.py.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tests.fuzz.sources import CAMERAS, SOURCES, write_source

BAD_FLOATS = (float("nan"), float("inf"), float("-inf"), 1e30, -1e30, 3.4e38)
GEOMETRY = ("Mesh",)
ALL = tuple(SOURCES)
SCENES = tuple(s for s in SOURCES if s not in ("textured", "instancer"))


@dataclass(frozen=True)
class Case:
    klass: str
    source: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.klass}-{self.source}-{self.seed}"


@dataclass
class Mutant:
    """The layer being mutated and what the case adds to the command lines."""
    layer: object  # Sdf.Layer (anonymous) of the source
    folder: Path  # the input folder (the stage and its files)
    stage: Path
    rng: np.random.Generator
    camera: str
    bake_args: list[str] = field(default_factory=list)
    render_args: list[str] = field(default_factory=list)
    text: str | None = None  # set: written as the stage instead of the layer
    notes: list[str] = field(default_factory=list)  # what was done, for the report

    def prims(self, *types: str):
        from pxr import Sdf

        paths = []
        self.layer.Traverse(Sdf.Path.absoluteRootPath, lambda p: paths.append(p) if p.IsPrimPath() else None)
        specs = [self.layer.GetPrimAtPath(p) for p in sorted(paths)]
        return [s for s in specs if not types or s.typeName in types or
                ("Light" in types and s.typeName.endswith("Light"))]

    def pick(self, seq):
        seq = list(seq)
        return seq[int(self.rng.integers(len(seq)))] if seq else None

    def some(self, seq, at_least: int = 1):
        """A random non-empty subset (order kept)."""
        seq = list(seq)
        k = int(self.rng.integers(min(at_least, len(seq)), len(seq) + 1)) if seq else 0
        chosen = set(self.rng.choice(len(seq), size=k, replace=False).tolist()) if k else set()
        return [s for i, s in enumerate(seq) if i in chosen]

    def set(self, prim, name: str, type_name: str, value) -> None:
        """Author `name` on `prim` as `type_name` = value, replacing any spec of it."""
        from pxr import Sdf

        if name in prim.attributes:
            prim.RemoveProperty(prim.attributes[name])
        attr = Sdf.AttributeSpec(prim, name, getattr(Sdf.ValueTypeNames, type_name))
        attr.default = value
        self.notes.append(f"{prim.path}.{name} = {type_name} {_short(value)}")

    def get(self, prim, name: str, fallback=None):
        attr = prim.attributes[name] if name in prim.attributes else None
        return attr.default if attr is not None and attr.default is not None else fallback

    def remove(self, prim) -> None:
        self.notes.append(f"removed {prim.path}")
        parent = prim.nameParent or self.layer.pseudoRoot
        del parent.nameChildren[prim.name]


def _short(value) -> str:
    text = str(value)
    return text if len(text) < 60 else text[:57] + "..."


def _points(m: Mutant, mesh) -> np.ndarray:
    return np.array(m.get(mesh, "points", []), dtype=np.float64).reshape(-1, 3)


def _vec3f_array(points):
    from pxr import Gf, Vt

    return Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in points])


def _int_array(values):
    from pxr import Vt

    return Vt.IntArray([int(v) for v in values])


# ----------------------------------------------------------------------------- geometry
def nonfinite_coords(m: Mutant) -> None:
    """NaN, inf or 1e30 in some points of some meshes (or in a mesh's translate)."""
    for mesh in m.some(m.prims(*GEOMETRY)):
        pts = _points(m, mesh)
        if len(pts) == 0:
            continue
        rows = m.some(range(len(pts)))
        pts[rows, int(m.rng.integers(3))] = m.pick(BAD_FLOATS)
        m.set(mesh, "points", "Point3fArray", _vec3f_array(pts))


def face_counts(m: Mutant) -> None:
    """faceVertexCounts negative, zero, 1 or 2, huge, or summing to more or less than
    the indices."""
    mesh = m.pick(m.prims(*GEOMETRY))
    counts = list(m.get(mesh, "faceVertexCounts", [3]))
    variant = m.pick(("negative", "zero", "line", "huge", "more", "fewer"))
    i = int(m.rng.integers(len(counts)))
    counts[i] = {"negative": -int(m.rng.integers(1, 5)), "zero": 0, "line": int(m.rng.integers(1, 3)),
                 "huge": 2**31 - 1, "more": counts[i] + int(m.rng.integers(1, 4)),
                 "fewer": max(counts[i] - 1, 1)}[variant]
    if variant == "fewer":
        counts = counts[:-1] if len(counts) > 1 else [counts[0]]
    m.set(mesh, "faceVertexCounts", "IntArray", _int_array(counts))


def face_indices(m: Mutant) -> None:
    """faceVertexIndices past the points, negative, 2^31 - 1 or empty."""
    mesh = m.pick(m.prims(*GEOMETRY))
    idx = np.array(m.get(mesh, "faceVertexIndices", [0, 1, 2]), dtype=np.int64)
    n = len(_points(m, mesh))
    variant = m.pick(("past", "negative", "max", "empty"))
    if variant == "empty":
        idx = idx[:0]
    else:
        at = m.some(range(len(idx)))
        idx[at] = {"past": n + int(m.rng.integers(0, 1000)), "negative": -int(m.rng.integers(1, 1000)),
                   "max": 2**31 - 1}[variant]
    m.set(mesh, "faceVertexIndices", "IntArray", _int_array(idx))


def wrong_types(m: Mutant) -> None:
    """A geometry, light or material attribute authored with the wrong type."""
    from pxr import Gf, Vt

    choices = [("Mesh", "points", "FloatArray", Vt.FloatArray([1.0, 2.0, 3.0])),
               ("Mesh", "points", "String", "points"),
               ("Mesh", "faceVertexCounts", "FloatArray", Vt.FloatArray([3.5])),
               ("Mesh", "faceVertexIndices", "StringArray", Vt.StringArray(["0", "1", "2"])),
               ("Mesh", "normals", "Int", 7),
               ("Mesh", "xformOp:translate", "String", "far"),
               ("Light", "inputs:intensity", "String", "bright"),
               ("Light", "inputs:color", "Float", 0.5),
               ("Light", "inputs:exposure", "Bool", True),
               ("Light", "xformOp:translate", "Token", "here"),
               ("Shader", "inputs:diffuseColor", "String", "red"),
               ("Shader", "inputs:emissiveColor", "Float3Array", Vt.Vec3fArray([Gf.Vec3f(1, 1, 1)])),
               ("Shader", "inputs:roughness", "Asset", "rough.png")]
    kind, name, type_name, value = m.pick(choices)
    prims = [p for p in m.prims(kind) if kind != "Shader" or "inputs:diffuseColor" in p.attributes]
    for prim in m.some(prims):
        m.set(prim, name, type_name, value)
        if name.startswith("xformOp:") and "xformOpOrder" not in prim.attributes:
            m.set(prim, "xformOpOrder", "TokenArray", Vt.TokenArray([name]))


def empty_meshes(m: Mutant) -> None:
    """Some or all meshes with no points, no faces, or neither."""
    from pxr import Vt

    for mesh in m.some(m.prims(*GEOMETRY)):
        what = m.pick(("points", "faces", "both"))
        if what in ("points", "both"):
            m.set(mesh, "points", "Point3fArray", Vt.Vec3fArray())
        if what in ("faces", "both"):
            m.set(mesh, "faceVertexCounts", "IntArray", Vt.IntArray())
            m.set(mesh, "faceVertexIndices", "IntArray", Vt.IntArray())


def no_geometry(m: Mutant) -> None:
    """Every mesh removed, made invisible, deactivated or a guide: lights and nothing
    to light (the issue's RectLight-only stage is one of these)."""
    how = m.pick(("remove", "invisible", "inactive", "guide"))
    for mesh in m.prims(*GEOMETRY, "PointInstancer"):
        if how == "remove":
            m.remove(mesh)
        elif how == "inactive":
            mesh.active = False
            m.notes.append(f"{mesh.path} inactive")
        else:
            m.set(mesh, "visibility" if how == "invisible" else "purpose", "Token",
                  "invisible" if how == "invisible" else "guide")
    lights = m.prims("Light")
    for light in list(lights):  # some lights go too, never the last
        if m.rng.random() < 0.3 and len(lights) > 1:
            m.remove(light)
            lights.remove(light)


def no_light(m: Mutant) -> None:
    """Every light removed, inactive, invisible or at zero intensity; maybe the
    emissive colours too (a black scene)."""
    how = m.pick(("remove", "inactive", "zero", "invisible"))
    for light in m.prims("Light"):
        if how == "remove":
            m.remove(light)
        elif how == "inactive":
            light.active = False
            m.notes.append(f"{light.path} inactive")
        elif how == "zero":
            m.set(light, "inputs:intensity", "Float", 0.0)
        else:
            m.set(light, "visibility", "Token", "invisible")
    if m.rng.random() < 0.5:
        from pxr import Gf

        for shader in m.prims("Shader"):
            if "inputs:emissiveColor" in shader.attributes:
                m.set(shader, "inputs:emissiveColor", "Color3f", Gf.Vec3f(0, 0, 0))


def degenerate(m: Mutant) -> None:
    """Zero-area triangles: meshes collapsed to a point or a line, or faces whose
    corners repeat an index."""
    for mesh in m.some(m.prims(*GEOMETRY)):
        pts = _points(m, mesh)
        variant = m.pick(("point", "line", "repeat", "tiny"))
        if variant == "repeat":
            counts = list(m.get(mesh, "faceVertexCounts", []))
            m.set(mesh, "faceVertexIndices", "IntArray", _int_array([0] * int(sum(max(c, 0) for c in counts))))
            continue
        if len(pts) == 0:
            continue
        if variant == "point":
            pts[:] = pts[0]
        elif variant == "line":
            pts[:] = pts[0] + np.outer(np.arange(len(pts)), m.rng.normal(size=3))
        else:  # a triangle of 1e-30 m: area underflows to zero in float32
            pts = pts[0] + (pts - pts[0]) * 1e-30
        m.set(mesh, "points", "Point3fArray", _vec3f_array(pts))


def zero_normals(m: Mutant) -> None:
    """Normals of zero length, NaN, or the wrong count, per vertex or face-varying."""
    for mesh in m.some(m.prims(*GEOMETRY)):
        n_pts = len(_points(m, mesh))
        interp = m.pick(("vertex", "faceVarying", "uniform", "constant"))
        count = {"vertex": n_pts, "faceVarying": len(m.get(mesh, "faceVertexIndices", [])),
                 "uniform": len(m.get(mesh, "faceVertexCounts", [])), "constant": 1}[interp]
        count += m.pick((0, 0, 1, -1))
        value = m.pick(((0, 0, 0), (float("nan"), 0, 1), (0, 1e-30, 0)))
        m.set(mesh, "normals", "Normal3fArray", _vec3f_array([value] * max(count, 0)))
        mesh.attributes["normals"].SetInfo("interpolation", interp)
        if "primvars:normals" in mesh.attributes:  # it would win over `normals`
            mesh.RemoveProperty(mesh.attributes["primvars:normals"])


def light_values(m: Mutant) -> None:
    """A light's intensity, exposure, colour or size NaN, inf, negative, 1e30 or zero."""
    from pxr import Gf

    bad = BAD_FLOATS + (-1.0, 0.0)
    for light in m.some(m.prims("Light")):
        name = m.pick(("inputs:intensity", "inputs:exposure", "inputs:color", "inputs:width", "inputs:height",
                       "inputs:radius", "inputs:angle", "inputs:shaping:cone:angle", "inputs:shaping:focus"))
        v = m.pick(bad)
        if name == "inputs:color":
            m.set(light, name, "Color3f", Gf.Vec3f(v, 1.0, 1.0))
        else:
            m.set(light, name, "Float", v)


def emission_values(m: Mutant) -> None:
    """A material's diffuse or emissive colour, opacity or roughness NaN, inf,
    negative or 1e30."""
    from pxr import Gf

    shaders = [s for s in m.prims("Shader") if "inputs:diffuseColor" in s.attributes]
    for shader in m.some(shaders):
        name = m.pick(("inputs:diffuseColor", "inputs:emissiveColor", "inputs:opacity", "inputs:roughness"))
        v = m.pick(BAD_FLOATS + (-1.0,))
        if name.endswith("Color"):
            m.set(shader, name, "Color3f", Gf.Vec3f(v, v, 0.5))
        else:
            m.set(shader, name, "Float", v)


def stage_metadata(m: Mutant) -> None:
    """metersPerUnit 0, negative, NaN or 1e30; upAxis nonsense; a frame out of range."""
    root = m.layer.pseudoRoot
    variant = m.pick(("mpu", "mpu", "axis", "frame"))
    if variant == "mpu":
        value = m.pick((0.0, -1.0, 1e-30, 1e30) + BAD_FLOATS[:3])
        root.SetInfo("metersPerUnit", value)
        m.notes.append(f"metersPerUnit = {value}")
    elif variant == "axis":
        root.SetInfo("upAxis", "W")
        m.notes.append("upAxis = W")
    else:
        frame = m.pick(("nan", "inf", "-1e30", "1e300"))
        m.bake_args += ["--frame", frame]
        m.notes.append(f"--frame {frame}")


def bad_instancer(m: Mutant) -> None:
    """PointInstancer protoIndices out of range or negative, too few positions, NaN
    positions, zero scales, missing or empty prototypes."""
    from pxr import Sdf

    inst = m.pick(m.prims("PointInstancer"))
    n = len(m.get(inst, "protoIndices", []))
    variant = m.pick(("past", "negative", "short", "nan", "scales", "no_protos", "missing_proto", "orient"))
    if variant in ("past", "negative"):
        idx = list(m.get(inst, "protoIndices", []))
        idx[int(m.rng.integers(n))] = 2 + int(m.rng.integers(100)) if variant == "past" else -1
        m.set(inst, "protoIndices", "IntArray", _int_array(idx))
    elif variant in ("short", "nan"):
        pts = np.array(m.get(inst, "positions", []), dtype=np.float64).reshape(-1, 3)
        if variant == "short":
            pts = pts[: int(m.rng.integers(len(pts)))]
        else:
            pts[int(m.rng.integers(len(pts)))] = m.pick(BAD_FLOATS)
        m.set(inst, "positions", "Point3fArray", _vec3f_array(pts))
    elif variant == "scales":
        m.set(inst, "scales", "Float3Array", _vec3f_array([(0, 0, 0)] * (n + m.pick((0, 1, -1)))))
    elif variant == "orient":
        from pxr import Gf, Vt

        m.set(inst, "orientations", "QuathArray", Vt.QuathArray([Gf.Quath(0, 0, 0, 0)] * n))
    else:
        rel = inst.relationships["prototypes"]
        rel.targetPathList.ClearEdits()
        if variant == "missing_proto":
            rel.targetPathList.explicitItems = [Sdf.Path("/PI/Protos/Nope")]
        m.notes.append(f"{inst.path}.prototypes: {variant}")


def corrupt_layer(m: Mutant) -> None:
    """The stage's text cut short, or with bytes overwritten: a layer that does not parse."""
    text = m.layer.ExportToString()
    if m.rng.random() < 0.5:
        m.text = text[: int(m.rng.integers(len(text) // 4, len(text) - 10))]
        m.notes.append("truncated")
    else:
        chars = list(text)
        for i in m.rng.integers(len(chars), size=8):
            chars[int(i)] = m.pick("{}[]()\"@<>=\x00\xff")
        m.text = "".join(chars)
        m.notes.append("bytes overwritten")


# ----------------------------------------------------------------------------- command lines
def bake_arguments(m: Mutant) -> None:
    """Absurd values for the bake's options: texel size 0, negative, 1e-9 or 1e9;
    bundle resolution, directions, time limit, targets and limits likewise."""
    option, values = m.pick((
        ("--texel-size", ("0", "-1", "1e-9", "1e9", "nan", "inf")),
        ("--bundle-res", ("0", "-5", "1000000000")),
        ("--directions", ("0", "1", "2147483648", "-3")),
        ("--target-error", ("0", "-1", "nan", "1e-12")),
        ("--time-limit", ("0", "-1", "1e-9", "nan")),
        ("--max-texels", ("0", "1000000000000")),
        ("--seed", ("-1", str(2**70))),
    ))
    value = m.pick(values)
    m.bake_args += [option, value]
    m.notes.append(f"{option} {value}")


def render_arguments(m: Mutant) -> None:
    """Absurd render sizes and sample counts, and cameras that are not there."""
    option, values = m.pick((("--width", ("0", "-1", "1000000000")), ("--height", ("0", "100000000")),
                             ("--samples", ("0", "1000000000")), ("--camera", ("/Nope", "/", "bad path", "/World"))))
    value = m.pick(values)
    m.render_args += [option, value]
    m.notes.append(f"render {option} {value}")


def camera_values(m: Mutant) -> None:
    """The render camera with zero aperture or focal length, NaN, an inverted or zero
    clipping range, or a zero-scaled transform."""
    from pxr import Gf, Sdf

    cam = m.layer.GetPrimAtPath(Sdf.Path(m.camera))
    name, type_name, value = m.pick((
        ("horizontalAperture", "Float", 0.0), ("verticalAperture", "Float", 0.0), ("focalLength", "Float", 0.0),
        ("horizontalAperture", "Float", float("nan")), ("focalLength", "Float", -10.0),
        ("clippingRange", "Float2", Gf.Vec2f(10, 1)), ("clippingRange", "Float2", Gf.Vec2f(0, 0)),
        ("exposure", "Float", float("inf")), ("horizontalApertureOffset", "Float", 1e30)))
    m.set(cam, name, type_name, value)


GEOMETRY_CLASSES = {f.__name__: (f, ALL if f is not degenerate else SCENES, 2) for f in (
    nonfinite_coords, face_counts, face_indices, wrong_types, empty_meshes, no_geometry, no_light, degenerate,
    zero_normals, light_values, emission_values, stage_metadata, corrupt_layer)}
#: class -> (mutate(m), sources, seeds per source)
MUTATIONS = {
    **GEOMETRY_CLASSES,
    "bad_instancer": (bad_instancer, ("instancer",), 12),
    "bake_arguments": (bake_arguments, ("floor", "cornell_box"), 10),
    "render_arguments": (render_arguments, ("floor", "cornell_box"), 4),
    "camera_values": (camera_values, ("floor", "cornell_box", "box2"), 4),
}


def register(more: dict) -> None:
    """Add the file-level classes (tests/fuzz/file_mutations.py) to MUTATIONS."""
    MUTATIONS.update(more)


def corpus() -> list[Case]:
    """Every case: each class x its sources x its seeds."""
    from tests.fuzz import file_mutations  # noqa: F401 - registers its classes

    return [Case(k, s, seed) for k, (_, sources, seeds) in MUTATIONS.items() for s in sources
            for seed in range(seeds)]


def build(case: Case, folder: Path) -> Mutant:
    """Write the case's stage (and files) into `folder` and return it as a Mutant."""
    from pxr import Sdf

    from tests.fuzz import file_mutations  # noqa: F401 - registers its classes

    src = write_source(case.source, folder)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(src.read_text())
    rng = np.random.default_rng(zlib.crc32(case.name.encode()))
    m = Mutant(layer, folder, src, rng, CAMERAS[case.source])
    MUTATIONS[case.klass][0](m)
    m.stage.write_text(m.text if m.text is not None else layer.ExportToString())
    return m
