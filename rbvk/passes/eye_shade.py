"""The eye half of the bidirectional estimator: MIS-weighted one-bounce irradiance at
every G-buffer point from the eye atlas (rbvk/passes/eye_bundle.py), once the direct
pass has lit the atlas' bounce points (glsl/passes/eye_shade.comp has the estimator and
the two strategies' densities). It reads the frame's VPLs (the ISM set) for the VPL
strategy's density and writes `atlas.irradiance`, optionally adding it into the VPL
gather's irradiance before the geometry-aware filter."""
from __future__ import annotations

import vulkan as vk

from ..layouts import EYE_SHADE_PUSH, ISM_BINDINGS
from ..vk import sync
from ..vk.descriptors import DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from ..vk.query import mark_if

#: Solid-angle density of one eye direction at x: a uniform bundle direction d is used as
#: +d or -d, whichever side x's normal faces, so it is uniform over x's hemisphere.
EYE_DIRECTION_PDF = 1.0 / (2.0 * 3.141592653589793)


class EyeShadePass:
    def __init__(self, device, atlas, mis_beta: float = 2.0):
        self.atlas, self.mis_beta = atlas, float(mis_beta)
        self.ism_layout = DescriptorSetLayout(device, ISM_BINDINGS, "eye_shade/ism_set_layout")
        self.layout = PipelineLayout(device, [self.ism_layout, atlas.set_layout], EYE_SHADE_PUSH.size,
                                     "eye_shade/layout")
        self.pipeline = ComputePipeline(device, self.layout, "passes/eye_shade.comp")

    @property
    def eye_density(self) -> float:
        """K p_w: what the VPL gather's `mis_eye_density` must be for the weights to sum to one."""
        return self.atlas.directions * EYE_DIRECTION_PDF

    def record(self, cmd, ism, interleave: int, mis: bool = True, add_to_gathered: bool = False,
               timer=None) -> None:
        """`ism`: the frame's ImperfectShadowMaps (its VPLs; with vpl_count 0 the eye
        strategy takes every path); `interleave`: the gather's n."""
        a = self.atlas
        push = EYE_SHADE_PUSH.zeros()
        push["width"], push["height"], push["directions"], push["columns"] = a.width, a.height, a.directions, a.columns
        push["interleave"], push["vpl_count"] = max(int(interleave), 1), ism.vpl_count
        push["mis"], push["add_to_gathered"] = int(mis), int(add_to_gathered)
        push["direction_pdf"], push["mis_beta"] = EYE_DIRECTION_PDF, self.mis_beta
        push["bounce_light"] = int(a.bounce_radiance is not None)
        bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER, sync.COMPUTE, sync.SHADER_RW | sync.TRANSFER_RW,
                            sync.SHADER_RW)
        mark_if(timer, cmd, "eye_shade")
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, bind, ism.descriptors)
        self.layout.bind(cmd, bind, a.descriptors)
        self.layout.push(cmd, push)
        vk.vkCmdDispatch(cmd, -(-a.width // 8), -(-a.height // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def destroy(self) -> None:
        for r in (self.pipeline, self.layout, self.ism_layout):
            r.destroy()
