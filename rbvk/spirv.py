"""Minimal pure-Python SPIR-V reflection.

Why this exists: the renderer checks that the buffer layouts declared in Python
(``rbvk.layouts``) match what glslang actually laid out, and builds descriptor
set layouts from the shaders themselves.  Only the handful of instructions that
describe interface resources and their memory layout are decoded; everything
else in the word stream is skipped, so this stays dependency-free and fast.

Reference: SPIR-V specification, sections 2.3 (physical layout) and 3 (enums).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Iterator

MAGIC = 0x07230203
_HEADER_WORDS = 5

# Opcodes (spec section 3.49, only those we decode).
_OP_NAME = 5
_OP_MEMBER_NAME = 6
_OP_ENTRY_POINT = 15
_OP_EXECUTION_MODE = 16
_OP_TYPE_BOOL = 20
_OP_TYPE_INT = 21
_OP_TYPE_FLOAT = 22
_OP_TYPE_VECTOR = 23
_OP_TYPE_MATRIX = 24
_OP_TYPE_IMAGE = 25
_OP_TYPE_SAMPLER = 26
_OP_TYPE_SAMPLED_IMAGE = 27
_OP_TYPE_ARRAY = 28
_OP_TYPE_RUNTIME_ARRAY = 29
_OP_TYPE_STRUCT = 30
_OP_TYPE_POINTER = 32
_OP_CONSTANT = 43
_OP_CONSTANT_COMPOSITE = 44
_OP_SPEC_CONSTANT = 50
_OP_SPEC_CONSTANT_COMPOSITE = 51
_OP_VARIABLE = 59
_OP_DECORATE = 71
_OP_MEMBER_DECORATE = 72
_OP_TYPE_ACCELERATION_STRUCTURE = 5341

_TYPE_OPS = frozenset({
    _OP_TYPE_BOOL, _OP_TYPE_INT, _OP_TYPE_FLOAT, _OP_TYPE_VECTOR,
    _OP_TYPE_MATRIX, _OP_TYPE_IMAGE, _OP_TYPE_SAMPLER, _OP_TYPE_SAMPLED_IMAGE,
    _OP_TYPE_ARRAY, _OP_TYPE_RUNTIME_ARRAY, _OP_TYPE_STRUCT, _OP_TYPE_POINTER,
    _OP_TYPE_ACCELERATION_STRUCTURE,
})
_ARRAY_OPS = frozenset({_OP_TYPE_ARRAY, _OP_TYPE_RUNTIME_ARRAY})

# Decorations (spec section 3.20).
_DEC_BUFFER_BLOCK = 3
_DEC_ARRAY_STRIDE = 6
_DEC_BUILTIN = 11
_DEC_BINDING = 33
_DEC_DESCRIPTOR_SET = 34
_DEC_OFFSET = 35
_BUILTIN_WORKGROUP_SIZE = 25

# Execution modes (spec section 3.6).
_MODE_LOCAL_SIZE = 17
_MODE_LOCAL_SIZE_ID = 38

# Image dimensionality (spec section 3.8) and the GLSL spelling of each.
_DIM_BUFFER = 5
_DIM_SUBPASS_DATA = 6
_DIM_NAMES = {0: "1D", 1: "2D", 2: "3D", 3: "Cube", 4: "2DRect", 5: "Buffer"}

EXECUTION_MODELS = {
    0: "Vertex", 1: "TessellationControl", 2: "TessellationEvaluation",
    3: "Geometry", 4: "Fragment", 5: "GLCompute", 6: "Kernel",
    5267: "TaskNV", 5268: "MeshNV", 5313: "RayGenerationKHR",
    5314: "IntersectionKHR", 5315: "AnyHitKHR", 5316: "ClosestHitKHR",
    5317: "MissKHR", 5318: "CallableKHR", 5364: "TaskEXT", 5365: "MeshEXT",
}

STORAGE_CLASSES = {
    0: "UniformConstant", 1: "Input", 2: "Uniform", 3: "Output",
    4: "Workgroup", 5: "CrossWorkgroup", 6: "Private", 7: "Function",
    8: "Generic", 9: "PushConstant", 10: "AtomicCounter", 11: "Image",
    12: "StorageBuffer",
}
# Storage classes whose variables are bound by the host (descriptors, push constants).
_RESOURCE_CLASSES = frozenset({"UniformConstant", "Uniform", "StorageBuffer", "PushConstant"})

_SCALAR_PREFIX = {"float": "", "int": "i", "uint": "u", "bool": "b", "double": "d"}


@dataclass
class Member:
    """One member of a struct; ``offset`` is None for structs without explicit layout."""

    name: str
    offset: int | None
    type_id: int


@dataclass
class StructType:
    """A struct type and its members, in declaration order."""

    name: str
    members: list[Member]
    type_id: int = 0


@dataclass
class Resource:
    """A host-bound interface variable: a descriptor or a push-constant block."""

    name: str  # OpName of the variable ("" for anonymous blocks)
    type_name: str  # key of the block struct in Reflection.structs, or the GLSL image/sampler type
    storage_class: str  # "Uniform", "StorageBuffer", "UniformConstant", "PushConstant"
    set: int | None
    binding: int | None
    descriptor_kind: str  # "uniform_buffer", "storage_buffer", "storage_image", ...
    count: int = 1  # descriptor array size; 0 for a runtime-sized array


@dataclass
class Reflection:
    """What a SPIR-V module declares about its interface and memory layouts."""

    execution_models: list[str]
    resources: list[Resource]
    structs: dict[str, StructType]  # by OpName; see _Parser._add_structs for name clashes
    array_strides: dict[int, int]  # type id -> ArrayStride
    _types: dict[int, tuple[int, tuple[int, ...]]] = field(default_factory=dict, repr=False)
    _constants: dict[int, int] = field(default_factory=dict, repr=False)
    _struct_keys: dict[int, str] = field(default_factory=dict, repr=False)
    _local_size: tuple[int, int, int] | None = field(default=None, repr=False)

    def struct_layout(self, name: str) -> list[tuple[str, int]]:
        """(member name, byte offset) pairs of a struct with explicit layout."""
        members = self._struct(name).members
        layout = [(m.name, m.offset) for m in members if m.offset is not None]
        if len(layout) != len(members):
            raise ValueError(f"struct {name!r} has members without an explicit Offset")
        return layout

    def runtime_array_stride(self, block_name: str) -> int | None:
        """ArrayStride of the block's trailing runtime array member, if it has one."""
        members = self._struct(block_name).members
        if not members:
            return None
        last = members[-1].type_id
        if self._types.get(last, (None,))[0] != _OP_TYPE_RUNTIME_ARRAY:
            return None
        return self.array_strides.get(last)

    def member_struct_name(self, block_name: str, member_index: int) -> str | None:
        """Key in ``structs`` of the struct a member holds (through any arrays), else None."""
        type_id = self._strip_arrays(self._struct(block_name).members[member_index].type_id)
        return self._struct_keys.get(type_id)

    def local_size(self) -> tuple[int, int, int] | None:
        """Compute workgroup size; the WorkgroupSize built-in wins, as the spec requires."""
        return self._local_size

    def type_name(self, type_id: int) -> str:
        """GLSL-like spelling of a type: "float", "uvec2", "mat4", "Node[]", "uimage2D"."""
        base, dims = self._split_arrays(type_id)
        return base + dims

    def resource(self, name: str) -> Resource:
        """The resource whose variable (or, failing that, block type) is called ``name``."""
        for attr in ("name", "type_name"):
            for res in self.resources:
                if getattr(res, attr) == name:
                    return res
        raise KeyError(name)

    # -- helpers -------------------------------------------------------------

    def _struct(self, name: str) -> StructType:
        """Struct by key, falling back to the block type of a variable of that name."""
        if name in self.structs:
            return self.structs[name]
        return self.structs[self.resource(name).type_name]

    def _strip_arrays(self, type_id: int) -> int:
        while self._types.get(type_id, (None,))[0] in _ARRAY_OPS:
            type_id = self._types[type_id][1][0]
        return type_id

    def _split_arrays(self, type_id: int) -> tuple[str, str]:
        """(element type name, "[2][3]" suffix) so nested arrays read in GLSL order."""
        op, operands = self._types.get(type_id, (None, ()))
        if op == _OP_TYPE_RUNTIME_ARRAY:
            base, dims = self._split_arrays(operands[0])
            return base, "[]" + dims
        if op == _OP_TYPE_ARRAY:
            base, dims = self._split_arrays(operands[0])
            length = self._constants.get(operands[1])
            return base, f"[{'' if length is None else length}]" + dims
        return self._element_name(type_id), ""

    def _element_name(self, type_id: int) -> str:
        op, operands = self._types.get(type_id, (None, ()))
        if op == _OP_TYPE_STRUCT:
            return self._struct_keys[type_id]
        if op == _OP_TYPE_POINTER:
            return self.type_name(operands[1])
        if op in (_OP_TYPE_VECTOR, _OP_TYPE_MATRIX):
            return self._vector_name(op, operands)
        if op in (_OP_TYPE_IMAGE, _OP_TYPE_SAMPLED_IMAGE):
            return self._image_name(op, operands)
        if op == _OP_TYPE_SAMPLER:
            return "sampler"
        if op == _OP_TYPE_ACCELERATION_STRUCTURE:
            return "accelerationStructureEXT"
        return _scalar_name(op, operands) or f"%{type_id}"

    def _vector_name(self, op: int, operands: tuple[int, ...]) -> str:
        if op == _OP_TYPE_VECTOR:
            scalar = self.type_name(operands[0])
            return f"{_SCALAR_PREFIX.get(scalar, scalar)}vec{operands[1]}"
        column = self._types[operands[0]][1]
        rows, cols = column[1], operands[1]
        prefix = _SCALAR_PREFIX.get(self.type_name(column[0]), "")
        return f"{prefix}mat{cols}" if rows == cols else f"{prefix}mat{cols}x{rows}"

    def _image_name(self, op: int, operands: tuple[int, ...]) -> str:
        image_id = operands[0] if op == _OP_TYPE_SAMPLED_IMAGE else None
        if image_id is not None:
            operands = self._types[image_id][1]
        sampled_type, dim, depth, arrayed, multisampled, sampled = operands[:6]
        prefix = _SCALAR_PREFIX.get(self.type_name(sampled_type), "")
        if dim == _DIM_SUBPASS_DATA:
            return f"{prefix}subpassInput{'MS' if multisampled else ''}"
        kind = "sampler" if image_id is not None else ("image" if sampled == 2 else "texture")
        suffix = ("MS" if multisampled else "") + ("Array" if arrayed else "")
        shadow = "Shadow" if depth == 1 and kind == "sampler" else ""
        return f"{prefix}{kind}{_DIM_NAMES.get(dim, str(dim))}{suffix}{shadow}"


def _scalar_name(op: int | None, operands: tuple[int, ...]) -> str | None:
    if op == _OP_TYPE_BOOL:
        return "bool"
    if op == _OP_TYPE_FLOAT:
        return {32: "float", 64: "double"}.get(operands[0], f"float{operands[0]}_t")
    if op == _OP_TYPE_INT:
        width, signed = operands
        if width == 32:
            return "int" if signed else "uint"
        return f"{'' if signed else 'u'}int{width}_t"
    return None


def reflect(spv: bytes) -> Reflection:
    """Decode the interface and layout information of a SPIR-V binary."""
    parser = _Parser()
    for opcode, operands in _instructions(_words(spv)):
        parser.handle(opcode, operands)
    return parser.result()


def _words(spv: bytes) -> tuple[int, ...]:
    """The module as 32-bit words in host order; the magic number tells the file's byte order."""
    if len(spv) % 4 or len(spv) < _HEADER_WORDS * 4:
        raise ValueError(f"not a SPIR-V module: {len(spv)} bytes is not a whole header + words")
    for order in "<>":
        if struct.unpack_from(f"{order}I", spv)[0] == MAGIC:
            return struct.unpack(f"{order}{len(spv) // 4}I", spv)
    raise ValueError("not a SPIR-V module: bad magic number")


def _instructions(words: tuple[int, ...]) -> Iterator[tuple[int, tuple[int, ...]]]:
    """(opcode, operand words) for each instruction after the header."""
    pos = _HEADER_WORDS
    while pos < len(words):
        count, opcode = words[pos] >> 16, words[pos] & 0xFFFF
        if count == 0 or pos + count > len(words):
            raise ValueError(f"corrupt SPIR-V: bad instruction length at word {pos}")
        yield opcode, words[pos + 1:pos + count]
        pos += count


def _string(words: tuple[int, ...]) -> str:
    """A nul-terminated literal string; octets are packed little-endian within each word."""
    raw = b"".join(w.to_bytes(4, "little") for w in words)
    return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")


class _Parser:
    """Collects the raw tables from the instruction stream, then assembles a Reflection."""

    def __init__(self) -> None:
        self.names: dict[int, str] = {}
        self.member_names: dict[tuple[int, int], str] = {}
        self.decorations: dict[int, dict[int, tuple[int, ...]]] = {}
        self.member_offsets: dict[tuple[int, int], int] = {}
        self.types: dict[int, tuple[int, tuple[int, ...]]] = {}
        self.constants: dict[int, int] = {}
        self.composites: dict[int, tuple[int, ...]] = {}
        self.variables: list[tuple[int, int, int]] = []  # (pointer type, id, storage class)
        self.models: list[str] = []
        self.local_size: tuple[int, int, int] | None = None
        self.local_size_ids: tuple[int, ...] | None = None

    def handle(self, opcode: int, ops: tuple[int, ...]) -> None:
        if opcode == _OP_NAME:
            self.names[ops[0]] = _string(ops[1:])
        elif opcode == _OP_MEMBER_NAME:
            self.member_names[(ops[0], ops[1])] = _string(ops[2:])
        elif opcode == _OP_ENTRY_POINT:
            self.models.append(EXECUTION_MODELS.get(ops[0], f"ExecutionModel{ops[0]}"))
        elif opcode == _OP_EXECUTION_MODE:
            self._execution_mode(ops[1], ops[2:])
        elif opcode == _OP_DECORATE:
            self.decorations.setdefault(ops[0], {})[ops[1]] = ops[2:]
        elif opcode == _OP_MEMBER_DECORATE and ops[2] == _DEC_OFFSET:
            self.member_offsets[(ops[0], ops[1])] = ops[3]
        elif opcode in _TYPE_OPS:
            self.types[ops[0]] = (opcode, ops[1:])
        elif opcode in (_OP_CONSTANT, _OP_SPEC_CONSTANT):
            self.constants[ops[1]] = ops[2]
        elif opcode in (_OP_CONSTANT_COMPOSITE, _OP_SPEC_CONSTANT_COMPOSITE):
            self.composites[ops[1]] = ops[2:]
        elif opcode == _OP_VARIABLE:
            self.variables.append((ops[0], ops[1], ops[2]))

    def _execution_mode(self, mode: int, literals: tuple[int, ...]) -> None:
        if mode == _MODE_LOCAL_SIZE:
            self.local_size = (literals[0], literals[1], literals[2])
        elif mode == _MODE_LOCAL_SIZE_ID:
            self.local_size_ids = literals[:3]

    def result(self) -> Reflection:
        refl = Reflection(
            execution_models=self.models,
            resources=[],
            structs={},
            array_strides={
                tid: dec[_DEC_ARRAY_STRIDE][0]
                for tid, dec in self.decorations.items() if _DEC_ARRAY_STRIDE in dec
            },
            _types=self.types,
            _constants=self.constants,
            _local_size=self._workgroup_size(),
        )
        self._add_structs(refl)
        refl.resources = [
            self._resource(refl, ptr, var, STORAGE_CLASSES.get(sc, f"StorageClass{sc}"))
            for ptr, var, sc in self.variables
            if STORAGE_CLASSES.get(sc) in _RESOURCE_CLASSES
        ]
        return refl

    def _workgroup_size(self) -> tuple[int, int, int] | None:
        for tid, dec in self.decorations.items():
            if dec.get(_DEC_BUILTIN) == (_BUILTIN_WORKGROUP_SIZE,) and tid in self.composites:
                return self._constant_triple(self.composites[tid])
        if self.local_size_ids is not None:
            return self._constant_triple(self.local_size_ids)
        return self.local_size

    def _constant_triple(self, ids: tuple[int, ...]) -> tuple[int, int, int]:
        x, y, z = (self.constants[i] for i in ids[:3])
        return (x, y, z)

    def _add_structs(self, refl: Reflection) -> None:
        """Index structs by OpName.

        glslang emits one struct type per layout it is used under (e.g. "Node"
        inside both a std140 and a std430 block).  Copies with an identical
        layout share the name; a copy whose layout differs gets "Name#2", ...
        so every key identifies exactly one layout.
        """
        signatures: dict[str, tuple] = {}
        # Types are defined before use, so nested structs get their keys first.
        for tid, (op, member_types) in self.types.items():
            if op != _OP_TYPE_STRUCT:
                continue
            members = [
                Member(self.member_names.get((tid, i), ""), self.member_offsets.get((tid, i)), mt)
                for i, mt in enumerate(member_types)
            ]
            signature = tuple(
                (m.name, m.offset, refl.type_name(m.type_id), refl.array_strides.get(m.type_id))
                for m in members
            )
            base = self.names.get(tid) or f"%{tid}"
            key, n = base, 1
            while key in signatures and signatures[key] != signature:
                n += 1
                key = f"{base}#{n}"
            if key not in signatures:
                signatures[key] = signature
                refl.structs[key] = StructType(base, members, tid)
            refl._struct_keys[tid] = key

    def _resource(self, refl: Reflection, pointer: int, var: int, storage: str) -> Resource:
        pointee = self.types[pointer][1][1]
        count, element = self._descriptor_count(pointee)
        dec = self.decorations.get(var, {})
        return Resource(
            name=self.names.get(var, ""),
            type_name=refl.type_name(element),
            storage_class=storage,
            set=dec[_DEC_DESCRIPTOR_SET][0] if _DEC_DESCRIPTOR_SET in dec else None,
            binding=dec[_DEC_BINDING][0] if _DEC_BINDING in dec else None,
            descriptor_kind=self._descriptor_kind(element, storage),
            count=count,
        )

    def _descriptor_count(self, type_id: int) -> tuple[int, int]:
        """(descriptor count, element type) for possibly arrayed descriptors."""
        count = 1
        while self.types[type_id][0] in _ARRAY_OPS:
            op, operands = self.types[type_id]
            count = 0 if op == _OP_TYPE_RUNTIME_ARRAY else count * self.constants.get(operands[1], 1)
            type_id = operands[0]
        return count, type_id

    def _descriptor_kind(self, type_id: int, storage: str) -> str:
        if storage == "PushConstant":
            return "push_constant"
        if storage == "StorageBuffer":
            return "storage_buffer"
        if storage == "Uniform":
            is_buffer_block = _DEC_BUFFER_BLOCK in self.decorations.get(type_id, {})
            return "storage_buffer" if is_buffer_block else "uniform_buffer"
        op, operands = self.types[type_id]
        if op == _OP_TYPE_SAMPLER:
            return "sampler"
        if op == _OP_TYPE_ACCELERATION_STRUCTURE:
            return "acceleration_structure"
        if op == _OP_TYPE_SAMPLED_IMAGE:
            image = self.types[operands[0]][1]
            return "uniform_texel_buffer" if image[1] == _DIM_BUFFER else "combined_image_sampler"
        if op == _OP_TYPE_IMAGE:
            return _image_descriptor_kind(dim=operands[1], sampled=operands[5])
        return "unknown"


def _image_descriptor_kind(dim: int, sampled: int) -> str:
    """Vulkan descriptor type of a bare OpTypeImage (Sampled=2 means used without a sampler)."""
    if dim == _DIM_SUBPASS_DATA:
        return "input_attachment"
    storage = sampled == 2
    if dim == _DIM_BUFFER:
        return "storage_texel_buffer" if storage else "uniform_texel_buffer"
    return "storage_image" if storage else "sampled_image"
