"""Passes that deposit light into a light-map atlas from a bundle's sorted lists.

Consumers of `RayBundleTracer`, recorded after each direction's walk:
- radiance exchange: per texel, the radiance its front side receives from the next
  fragment along the ray (glsl/passes/radiance_exchange.comp);
- distant light: a bundle along a DistantLight is its shadow map: texels in front of
  every fragment receive the light's irradiance (glsl/passes/distant_light.comp).
Both add into one of two half accumulators, by direction parity, so the bake can
estimate its own error.
"""
from __future__ import annotations

import contextlib

import numpy as np
import vulkan as vk

from ..layouts import CONSTANTS, EXCHANGE_BINDINGS, EXCHANGE_PARAMS, TEXEL_PLANE, TILE_PUSH
from ..vk import buffer as buf
from ..vk.buffer import Buffer, zero_for_compute
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

GROUP = CONSTANTS["WALK_GROUP_SIZE"]


def texel_planes(triangles: np.ndarray, uvs: np.ndarray, width: int, height: int) -> np.ndarray:
    """(T, 3, 4) float32 TexelPlane rows of centre-relative `triangles` (T, 3, 3) with
    light-map `uvs` (T, 3, 2) in [0, 1]^2 of a width x height atlas: the atlas position in
    texels is affine on each triangle's plane, origin.w + grad_x . (p - a) across and
    grad_x.w + grad_y . (p - a) down. For a point off the plane (a displaced surface's hit)
    the gradients lie in the plane, so it is the orthogonal projection's position, the
    least-squares barycentrics of the corners. A degenerate triangle maps to its first
    corner's texel. Computed in float64: the GPU adds only the offset from `a`."""
    tri = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    texels = np.asarray(uvs, np.float64).reshape(-1, 3, 2) * [width, height]
    a, e0, e1 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    denom = d00 * d11 - d01 * d01
    ok = denom > 1e-30 * np.maximum(d00 * d11, 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, denom, 1.0), 0.0)[:, None]
    # rows of the pseudo-inverse of [e0 e1]: the barycentrics w1, w2 of p - a
    r1, r2 = (d11[:, None] * e0 - d01[:, None] * e1) * inv, (d00[:, None] * e1 - d01[:, None] * e0) * inv
    du, dv = texels[:, 1] - texels[:, 0], texels[:, 2] - texels[:, 0]  # (T, 2) each
    grad = r1[:, :, None] * du[:, None, :] + r2[:, :, None] * dv[:, None, :]  # (T, 3 xyz, 2 atlas axes)
    out = np.zeros((len(tri), 3, 4))
    out[:, 0, :3], out[:, 0, 3] = a, texels[:, 0, 0]
    out[:, 1, :3], out[:, 1, 3] = grad[:, :, 0], texels[:, 0, 1]
    out[:, 2, :3] = grad[:, :, 1]
    return np.ascontiguousarray(out, np.float32)


class LightmapTarget:
    """The light-map resources the deposit passes share (descriptor set 1): light-map
    UVs, the texels' outgoing radiance, and two half accumulators of received light.

    `uvs` is (T, 3, 2) light-map UVs in [0, 1]^2 (u right, v down the atlas rows) for the
    tracer's triangles; the atlas is width x height texels.
    """

    def __init__(self, device, commands, tracer, uvs: np.ndarray, width: int, height: int,
                 dome_radiance=(0.0, 0.0, 0.0), texel_points: np.ndarray | None = None,
                 dome_texture: np.ndarray | None = None, dome_world_to_texture: np.ndarray | None = None,
                 sh_order: int = 0, count_samples: bool = False, chains: int = 1):
        """`dome_texture` (H, W, 3): a lat-long DomeLight texture that `dome_radiance`
        scales; `dome_world_to_texture` (3, 3) row-vector map from world directions to
        the texture's frame. `count_samples`: the accumulators' w counts the deposits
        (else it stays 0: the bake reads only rgb, and each count is one more atomic).
        `chains`: independent sources and accumulator pairs, so that one batch can serve
        that many chains of the stochastic iteration (`set_chain_slots`)."""
        if "shaderBufferFloat32AtomicAdd" not in device.enabled_features:
            from ..vk.errors import RbvkError

            raise RbvkError(f"{device.record.name}: radiance exchange needs shaderBufferFloat32AtomicAdd "
                            "(VK_EXT_shader_atomic_float)")
        self.device, self.commands = device, commands
        self.width, self.height = int(width), int(height)
        self.texels = self.width * self.height
        self.chains = int(chains)
        self.set_layout = DescriptorSetLayout(device, EXCHANGE_BINDINGS)
        self.layout = PipelineLayout(device, [tracer.set_layout, self.set_layout], TILE_PUSH.size, "exchange/layout")
        self.descriptors = DescriptorSet(self.set_layout, "exchange/descriptors")
        self.bundle_descriptors = tracer.descriptors

        self.params = Buffer(device, EXCHANGE_PARAMS.size, buf.UNIFORM, "exchange/params", host=True)
        params = self.params.view(EXCHANGE_PARAMS.dtype, 1)
        params[0] = EXCHANGE_PARAMS.zeros()
        params["dome_radiance"][0, :3] = dome_radiance
        params["atlas_width"], params["atlas_height"], params["texel_count"] = self.width, self.height, self.texels
        rows = np.eye(3) if dome_world_to_texture is None else np.asarray(dome_world_to_texture, float)
        params["dome_row0"][0, :3], params["dome_row1"][0, :3], params["dome_row2"][0, :3] = rows
        params["dome_textured"] = int(dome_texture is not None)
        params["sh_order"] = self.sh_order = int(sh_order)
        params["count_samples"] = int(count_samples)
        self._params = params
        from ..vk.image import SAMPLED, TRANSFER_DST, Image, Sampler

        tex = np.zeros((1, 1, 3)) if dome_texture is None else np.asarray(dome_texture, float)
        rgba = np.concatenate([tex, np.ones(tex.shape[:2] + (1,))], axis=2).astype(np.float32)
        self.dome = Image(device, rgba.shape[1], rgba.shape[0], vk.VK_FORMAT_R32G32B32A32_SFLOAT,
                          SAMPLED | TRANSFER_DST, "exchange/dome")
        self.dome.upload(commands, rgba)
        self.dome_sampler = Sampler(device, "exchange/dome_sampler", linear=True, clamp=False)
        geometry = tracer.geometry
        planes = texel_planes(geometry.world_triangles - geometry.center, uvs, self.width, self.height)
        self.planes = Buffer(device, max(planes.nbytes, TEXEL_PLANE.size), buf.STORAGE | buf.TRANSFER_DST,
                             "exchange/texel_planes")
        if planes.size:
            self.planes.upload(commands, planes)
        self.radiance = Buffer(device, self.chains * 16 * self.texels, buf.STORAGE | buf.TRANSFER_DST,
                               "exchange/radiance")
        self.irradiance = Buffer(device, self.chains * 2 * 16 * self.texels, buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                                 "exchange/irradiance")
        # SH accumulators ((order + 1)^2 RGB coefficients a texel and half) only when the
        # bake writes SH light maps; at L0 the irradiance accumulator stands in for the
        # binding, which the shaders then never touch (model only what is needed).
        self.coefficients = (self.sh_order + 1) ** 2
        self.sh = None if not sh_order else Buffer(device, 2 * 12 * self.coefficients * self.texels,
                                                   buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC, "exchange/sh")
        points = np.zeros((self.texels, 2, 4), np.float32) if texel_points is None else texel_points
        self.points = Buffer(device, max(points.nbytes, 32), buf.STORAGE | buf.TRANSFER_DST, "exchange/texel_points")
        self.points.upload(commands, np.ascontiguousarray(points, np.float32))
        for name, resource in (("u_exchange", self.params), ("s_texel_planes", self.planes),
                               ("s_radiance", self.radiance), ("s_irradiance", self.irradiance),
                               ("s_lightmap_points", self.points), ("s_sh", self.irradiance if self.sh is None else self.sh)):
            self.descriptors.write(name, resource)
        self.descriptors.write("u_dome", self.dome, self.dome_sampler)

    def set_light_irradiance(self, rgb) -> None:
        """Perpendicular irradiance the distant-light pass deposits (GPU idle: host write)."""
        self._params["light_irradiance"][0, :3] = rgb

    @contextlib.contextmanager
    def without_dome(self):
        """Exchanges with the DomeLight off (GPU idle: host writes), so that a gather
        returns the transport of its source alone (rbvk.bake.iteration.reflection_ratio);
        a textured dome is scaled by dome_radiance, so it is off too."""
        saved = self._params["dome_radiance"].copy()
        self._params["dome_radiance"] = 0.0
        try:
            yield
        finally:
            self._params["dome_radiance"] = saved

    def set_chain_slots(self, slots: int) -> None:
        """The directions each chain takes in the next batches (slot // slots is a
        direction's chain; 0: every slot chain 0's). GPU idle: a host write."""
        if slots and not slots % 2 == 0:
            raise ValueError(f"a chain's directions must be even (two halves), got {slots}")
        self._params["chain_slots"] = slots

    def set_radiance(self, radiance: np.ndarray) -> None:
        """Outgoing front-side radiance per texel, (height, width, 3)."""
        data = np.zeros((self.texels, 4), np.float32)
        data[:, :3] = np.asarray(radiance, np.float32).reshape(self.texels, 3)
        self.radiance.upload(self.commands, data)

    def clear(self, sh: bool = True) -> None:
        """Zero the half accumulators, and the SH ones unless `sh` is False (they then
        keep summing over several batches)."""
        zero_for_compute(self.commands, "exchange/clear", self.irradiance, self.sh if sh else None)

    def read_sh(self) -> np.ndarray:
        """(2, height, width, (order + 1)^2, 3): per half, summed SH of received radiance."""
        return self.sh.read(self.commands, np.float32).reshape(2, self.height, self.width, self.coefficients, 3)

    def read(self) -> np.ndarray:
        """(2, height, width, 4): per half, summed received radiance (rgb) and sample
        count (0 unless count_samples)."""
        return self.irradiance.read(self.commands, np.float32, 8 * self.texels).reshape(2, self.height, self.width, 4)

    def destroy(self) -> None:
        for r in (self.sh, self.dome_sampler, self.dome, self.points, self.irradiance, self.radiance, self.planes,
                  self.params, self.descriptors, self.layout, self.set_layout):
            if r is not None:
                r.destroy()


class LightmapPass:
    """A tracer consumer: one compute shader that deposits light into a LightmapTarget,
    over the bundle's pixels (per_texel=False) or over the atlas texels."""

    def __init__(self, target: LightmapTarget, source: str, name: str, per_texel: bool = False):
        self.target, self.name, self.per_texel = target, name, per_texel
        self.pipeline = ComputePipeline(target.device, target.layout, source)

    def record(self, cmd, tile, slot: int) -> None:
        t = self.target
        self.pipeline.bind(cmd)
        t.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, t.bundle_descriptors)
        t.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, t.descriptors)
        t.layout.push(cmd, tile_push_values(tile, slot))
        if self.per_texel:
            vk.vkCmdDispatch(cmd, -(-t.texels // 64), 1, 1)
        else:
            vk.vkCmdDispatch(cmd, -(-tile.width // GROUP), -(-tile.height // GROUP), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()


def radiance_exchange(target: LightmapTarget) -> LightmapPass:
    """Exchange between consecutive fragments (glsl/include/radiance_exchange.glsl), with
    the SH accumulators only where the target has them (radiance_exchange_sh.comp)."""
    source = "passes/radiance_exchange_sh.comp" if target.sh_order else "passes/radiance_exchange.comp"
    return LightmapPass(target, source, "exchange")


def distant_light(target: LightmapTarget) -> LightmapPass:
    """A bundle along a DistantLight as its shadow map, over the atlas texels
    (glsl/passes/distant_light.comp)."""
    return LightmapPass(target, "passes/distant_light.comp", "distant_light", per_texel=True)
