"""Run a GLSL test kernel (glsl/tests/*.comp) on numpy input and read its output."""
from __future__ import annotations

import numpy as np
import vulkan as vk

from rbvk.layouts import KERNEL_TEST_BINDINGS
from rbvk.vk import buffer as buf
from rbvk.vk.buffer import Buffer
from rbvk.vk.descriptors import DescriptorSet, DescriptorSetLayout
from rbvk.vk.pipeline import ComputePipeline, PipelineLayout


def run_kernel(device, commands, source: str, inputs: np.ndarray, output_dtype, output_count: int,
               push: np.ndarray, groups: int, table=KERNEL_TEST_BINDINGS) -> np.ndarray:
    with DescriptorSetLayout(device, table) as set_layout, \
            PipelineLayout(device, [set_layout], push.nbytes, "test/layout") as layout, \
            ComputePipeline(device, layout, source) as pipeline, \
            DescriptorSet(set_layout, "test/set") as dset, \
            Buffer(device, inputs.nbytes, buf.STORAGE | buf.TRANSFER_DST, "test/in") as b_in, \
            Buffer(device, np.dtype(output_dtype).itemsize * output_count, buf.STORAGE | buf.TRANSFER_SRC,
                   "test/out") as b_out:
        b_in.upload(commands, inputs)
        dset.write("s_input", b_in)
        dset.write("s_output", b_out)
        with commands.one_shot("test/dispatch") as cmd:
            pipeline.bind(cmd)
            layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, dset)
            layout.push(cmd, push)
            vk.vkCmdDispatch(cmd, groups, 1, 1)
            barrier = vk.VkMemoryBarrier(srcAccessMask=vk.VK_ACCESS_SHADER_WRITE_BIT,
                                         dstAccessMask=vk.VK_ACCESS_TRANSFER_READ_BIT)
            vk.vkCmdPipelineBarrier(cmd, vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, vk.VK_PIPELINE_STAGE_TRANSFER_BIT,
                                    0, 1, [barrier], 0, None, 0, None)
        return b_out.read(commands, output_dtype, output_count)
