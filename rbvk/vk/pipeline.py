"""Shader modules, pipeline layouts, compute and graphics pipelines, render passes."""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..shaders import load_spv
from .errors import call
from .resource import Resource

STAGE_BITS = {
    "vert": vk.VK_SHADER_STAGE_VERTEX_BIT,
    "tesc": vk.VK_SHADER_STAGE_TESSELLATION_CONTROL_BIT,
    "tese": vk.VK_SHADER_STAGE_TESSELLATION_EVALUATION_BIT,
    "geom": vk.VK_SHADER_STAGE_GEOMETRY_BIT,
    "frag": vk.VK_SHADER_STAGE_FRAGMENT_BIT,
    "comp": vk.VK_SHADER_STAGE_COMPUTE_BIT,
}


class ShaderModule(Resource):
    def __init__(self, device, source: str):
        super().__init__(device, source)
        code = load_spv(source)
        info = vk.VkShaderModuleCreateInfo(codeSize=len(code), pCode=code)
        self.handle = call(f"vkCreateShaderModule({source})", vk.vkCreateShaderModule, device.handle, info, None)
        self.stage = STAGE_BITS[source.rsplit(".", 1)[1]]

    def stage_info(self):
        return vk.VkPipelineShaderStageCreateInfo(stage=self.stage, module=self.handle, pName="main")

    def _release(self, handle) -> None:
        vk.vkDestroyShaderModule(self.device.handle, handle, None)


class PipelineLayout(Resource):
    def __init__(self, device, set_layouts: list, push_bytes: int, name: str):
        super().__init__(device, name)
        ranges = [vk.VkPushConstantRange(stageFlags=vk.VK_SHADER_STAGE_ALL, offset=0, size=push_bytes)] if push_bytes else []
        info = vk.VkPipelineLayoutCreateInfo(
            setLayoutCount=len(set_layouts), pSetLayouts=[s.handle for s in set_layouts],
            pushConstantRangeCount=len(ranges), pPushConstantRanges=ranges or None,
        )
        self.handle = call(f"vkCreatePipelineLayout({name})", vk.vkCreatePipelineLayout, device.handle, info, None)
        self.push_bytes = push_bytes

    def push(self, cmd, values: np.ndarray) -> None:
        data = np.ascontiguousarray(values)
        vk.vkCmdPushConstants(cmd, self.handle, vk.VK_SHADER_STAGE_ALL, 0, data.nbytes, vk.ffi.from_buffer(data))

    def bind(self, cmd, bind_point: int, descriptor_set) -> None:
        """Bind `descriptor_set` at the set number its table declares."""
        index = descriptor_set.layout.set_index
        vk.vkCmdBindDescriptorSets(cmd, bind_point, self.handle, index, 1, [descriptor_set.set], 0, None)

    def _release(self, handle) -> None:
        vk.vkDestroyPipelineLayout(self.device.handle, handle, None)


class _Pipeline(Resource):
    bind_point = 0

    def bind(self, cmd) -> None:
        vk.vkCmdBindPipeline(cmd, self.bind_point, self.handle)

    def _release(self, handle) -> None:
        vk.vkDestroyPipeline(self.device.handle, handle, None)


class ComputePipeline(_Pipeline):
    bind_point = vk.VK_PIPELINE_BIND_POINT_COMPUTE

    def __init__(self, device, layout: PipelineLayout, source: str):
        super().__init__(device, source)
        with ShaderModule(device, source) as module:
            # Keep the stage struct alive: the binding frees its "main" string with it.
            stage = module.stage_info()
            info = vk.VkComputePipelineCreateInfo(stage=stage, layout=layout.handle)
            self.handle = call(f"vkCreateComputePipelines({source})", vk.vkCreateComputePipelines,
                               device.handle, None, 1, [info], None)[0]
        device.set_name(vk.VK_OBJECT_TYPE_PIPELINE, self.handle, source)


class RenderPass(Resource):
    """A render pass with no attachments (the bundle passes write only storage resources,
    so their framebuffer is just a size), or with one depth attachment (shadow maps),
    cleared to 1 and left readable by shaders."""

    def __init__(self, device, name: str, depth_format: int | None = None, color_format: int | None = None):
        """`color_format` adds a colour attachment (0) before the depth one, cleared to
        zero and left ready for a copy back to the host (offline renders)."""
        super().__init__(device, name)
        self.depth_format, self.color_format = depth_format, color_format
        if color_format is not None:
            # the nested structs must outlive vkCreateRenderPass: the binding frees them with their owner
            info, keep = self._color_depth_info(color_format, depth_format)
        elif depth_format is None:
            subpass = vk.VkSubpassDescription(pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS)
            info = vk.VkRenderPassCreateInfo(subpassCount=1, pSubpasses=[subpass])
        else:
            attachment = vk.VkAttachmentDescription(
                format=depth_format, samples=vk.VK_SAMPLE_COUNT_1_BIT,
                loadOp=vk.VK_ATTACHMENT_LOAD_OP_CLEAR, storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE,
                stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE, stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
                initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
                finalLayout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL)
            ref = vk.VkAttachmentReference(attachment=0, layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
            subpass = vk.VkSubpassDescription(pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
                                              pDepthStencilAttachment=ref)
            # Earlier fragment-shader reads of the map (last light sample) before this write;
            # this write before later shader reads.
            deps = [
                vk.VkSubpassDependency(srcSubpass=vk.VK_SUBPASS_EXTERNAL, dstSubpass=0,
                                       srcStageMask=vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                                       dstStageMask=vk.VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT
                                       | vk.VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT,
                                       srcAccessMask=vk.VK_ACCESS_SHADER_READ_BIT,
                                       dstAccessMask=vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT
                                       | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT),
                vk.VkSubpassDependency(srcSubpass=0, dstSubpass=vk.VK_SUBPASS_EXTERNAL,
                                       srcStageMask=vk.VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT,
                                       dstStageMask=vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                                       srcAccessMask=vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
                                       dstAccessMask=vk.VK_ACCESS_SHADER_READ_BIT),
            ]
            info = vk.VkRenderPassCreateInfo(attachmentCount=1, pAttachments=[attachment], subpassCount=1,
                                             pSubpasses=[subpass], dependencyCount=2, pDependencies=deps)
        self.handle = call(f"vkCreateRenderPass({name})", vk.vkCreateRenderPass, device.handle, info, None)

    @staticmethod
    def _color_depth_info(color_format: int, depth_format: int):
        color = vk.VkAttachmentDescription(
            format=color_format, samples=vk.VK_SAMPLE_COUNT_1_BIT, loadOp=vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
            storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE, stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
            stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE, initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
            finalLayout=vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
        depth = vk.VkAttachmentDescription(
            format=depth_format, samples=vk.VK_SAMPLE_COUNT_1_BIT, loadOp=vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
            storeOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE, stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
            stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE, initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
            finalLayout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
        color_ref = vk.VkAttachmentReference(attachment=0, layout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL)
        depth_ref = vk.VkAttachmentReference(attachment=1, layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
        subpass = vk.VkSubpassDescription(pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
                                          colorAttachmentCount=1, pColorAttachments=[color_ref],
                                          pDepthStencilAttachment=depth_ref)
        dep = vk.VkSubpassDependency(srcSubpass=0, dstSubpass=vk.VK_SUBPASS_EXTERNAL,
                                     srcStageMask=vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                                     dstStageMask=vk.VK_PIPELINE_STAGE_TRANSFER_BIT,
                                     srcAccessMask=vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
                                     dstAccessMask=vk.VK_ACCESS_TRANSFER_READ_BIT)
        info = vk.VkRenderPassCreateInfo(attachmentCount=2, pAttachments=[color, depth], subpassCount=1,
                                         pSubpasses=[subpass], dependencyCount=1, pDependencies=[dep])
        return info, (color, depth, color_ref, depth_ref, subpass, dep)

    def _release(self, handle) -> None:
        vk.vkDestroyRenderPass(self.device.handle, handle, None)


class Framebuffer(Resource):
    def __init__(self, render_pass: RenderPass, width: int, height: int, name: str, depth=None, color=None):
        """`color`, `depth`: the Images backing the render pass's attachments, if any."""
        super().__init__(render_pass.device, name)
        self.width, self.height = int(width), int(height)
        views = [img.view for img in (color, depth) if img is not None]
        info = vk.VkFramebufferCreateInfo(renderPass=render_pass.handle, attachmentCount=len(views),
                                          pAttachments=views or None,
                                          width=self.width, height=self.height, layers=1)
        self.handle = call(f"vkCreateFramebuffer({name})", vk.vkCreateFramebuffer, render_pass.device.handle, info, None)
        self.render_pass = render_pass

    def begin(self, cmd, width: int | None = None, height: int | None = None,
              viewport: tuple[float, float, float, float] | None = None) -> None:
        """Begin the render pass over the top-left width x height (default: all of it),
        scissored to that area. `viewport` (x, y, w, h) defaults to the same area; a
        bundle tile passes the whole image plane shifted by the tile's origin instead."""
        width = self.width if width is None else width
        height = self.height if height is None else height
        area = vk.VkRect2D(offset=vk.VkOffset2D(x=0, y=0), extent=vk.VkExtent2D(width=width, height=height))
        clear = []
        if self.render_pass.color_format is not None:
            clear.append(vk.VkClearValue(color=vk.VkClearColorValue(float32=[0.0, 0.0, 0.0, 0.0])))
        if self.render_pass.depth_format is not None:
            clear.append(vk.VkClearValue(depthStencil=vk.VkClearDepthStencilValue(depth=1.0, stencil=0)))
        info = vk.VkRenderPassBeginInfo(renderPass=self.render_pass.handle, framebuffer=self.handle, renderArea=area,
                                        clearValueCount=len(clear), pClearValues=clear or None)
        vk.vkCmdBeginRenderPass(cmd, info, vk.VK_SUBPASS_CONTENTS_INLINE)
        vx, vy, vw, vh = viewport if viewport is not None else (0.0, 0.0, float(width), float(height))
        vp = vk.VkViewport(x=float(vx), y=float(vy), width=float(vw), height=float(vh), minDepth=0.0, maxDepth=1.0)
        vk.vkCmdSetViewport(cmd, 0, 1, [vp])
        vk.vkCmdSetScissor(cmd, 0, 1, [area])

    @staticmethod
    def end(cmd) -> None:
        vk.vkCmdEndRenderPass(cmd)

    def _release(self, handle) -> None:
        vk.vkDestroyFramebuffer(self.device.handle, handle, None)


class GraphicsPipeline(_Pipeline):
    """A triangle-list (or patch-list, with tessellation) pipeline for attachment-less
    passes: no depth test, no culling, vertex input = one vec3 position stream plus
    optional extra streams. Viewport and scissor are dynamic so one pipeline serves
    every tile size."""

    bind_point = vk.VK_PIPELINE_BIND_POINT_GRAPHICS

    def __init__(self, device, layout: PipelineLayout, render_pass: RenderPass, sources: list[str],
                 vertex_streams: list[int], name: str, patch_vertices: int = 0, cull_back: bool = False):
        """With a depth render pass the pipeline depth-tests (less) and writes depth;
        `cull_back` drops back faces (single-sided surfaces in a camera render)."""
        super().__init__(device, name)
        modules = [ShaderModule(device, s) for s in sources]
        try:
            bindings = [vk.VkVertexInputBindingDescription(binding=i, stride=4 * n, inputRate=vk.VK_VERTEX_INPUT_RATE_VERTEX)
                        for i, n in enumerate(vertex_streams)]
            formats = {2: vk.VK_FORMAT_R32G32_SFLOAT, 3: vk.VK_FORMAT_R32G32B32_SFLOAT,
                       4: vk.VK_FORMAT_R32G32B32A32_SFLOAT}
            attributes = [vk.VkVertexInputAttributeDescription(location=i, binding=i, format=formats[n], offset=0)
                          for i, n in enumerate(vertex_streams)]
            vertex_input = vk.VkPipelineVertexInputStateCreateInfo(
                vertexBindingDescriptionCount=len(bindings), pVertexBindingDescriptions=bindings,
                vertexAttributeDescriptionCount=len(attributes), pVertexAttributeDescriptions=attributes)
            topology = vk.VK_PRIMITIVE_TOPOLOGY_PATCH_LIST if patch_vertices else vk.VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST
            assembly = vk.VkPipelineInputAssemblyStateCreateInfo(topology=topology)
            tess = vk.VkPipelineTessellationStateCreateInfo(patchControlPoints=patch_vertices) if patch_vertices else None
            viewport = vk.VkPipelineViewportStateCreateInfo(viewportCount=1, scissorCount=1)
            raster = vk.VkPipelineRasterizationStateCreateInfo(
                polygonMode=vk.VK_POLYGON_MODE_FILL,
                cullMode=vk.VK_CULL_MODE_BACK_BIT if cull_back else vk.VK_CULL_MODE_NONE,
                # With (u, v, d) right-handed and Vulkan's y-down framebuffer, counter-clockwise
                # in the framebuffer means dot(n, d) < 0: the ray meets the front side.
                frontFace=vk.VK_FRONT_FACE_COUNTER_CLOCKWISE, lineWidth=1.0)
            multisample = vk.VkPipelineMultisampleStateCreateInfo(rasterizationSamples=vk.VK_SAMPLE_COUNT_1_BIT)
            if render_pass.color_format is not None:
                write_all = (vk.VK_COLOR_COMPONENT_R_BIT | vk.VK_COLOR_COMPONENT_G_BIT | vk.VK_COLOR_COMPONENT_B_BIT
                             | vk.VK_COLOR_COMPONENT_A_BIT)
                blend_attachment = vk.VkPipelineColorBlendAttachmentState(blendEnable=vk.VK_FALSE,
                                                                          colorWriteMask=write_all)
                targets = len(getattr(render_pass, "color_formats", (render_pass.color_format,)))  # G-buffers: several
                blend = vk.VkPipelineColorBlendStateCreateInfo(attachmentCount=targets,
                                                               pAttachments=[blend_attachment] * targets)
            else:
                blend = vk.VkPipelineColorBlendStateCreateInfo(attachmentCount=0)
            depth = None
            if render_pass.depth_format is not None:
                depth = vk.VkPipelineDepthStencilStateCreateInfo(
                    depthTestEnable=vk.VK_TRUE, depthWriteEnable=vk.VK_TRUE, depthCompareOp=vk.VK_COMPARE_OP_LESS)
            dynamic = vk.VkPipelineDynamicStateCreateInfo(
                dynamicStateCount=2, pDynamicStates=[vk.VK_DYNAMIC_STATE_VIEWPORT, vk.VK_DYNAMIC_STATE_SCISSOR])
            stages = [m.stage_info() for m in modules]  # alive until the pipeline exists
            info = vk.VkGraphicsPipelineCreateInfo(
                stageCount=len(stages), pStages=stages,
                pVertexInputState=vertex_input, pInputAssemblyState=assembly, pTessellationState=tess,
                pViewportState=viewport, pRasterizationState=raster, pMultisampleState=multisample,
                pColorBlendState=blend, pDepthStencilState=depth, pDynamicState=dynamic, layout=layout.handle,
                renderPass=render_pass.handle, subpass=0)
            self.handle = call(f"vkCreateGraphicsPipelines({name})", vk.vkCreateGraphicsPipelines,
                               device.handle, None, 1, [info], None)[0]
        finally:
            for m in modules:
                m.destroy()
        device.set_name(vk.VK_OBJECT_TYPE_PIPELINE, self.handle, name)
