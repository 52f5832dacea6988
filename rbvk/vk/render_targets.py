"""A render pass with several colour attachments and a depth attachment (a G-buffer),
and its framebuffer.

Every attachment is cleared (colours to zero, depth to 1) and left in a layout that
shaders sample (SHADER_READ_ONLY for colours, DEPTH_STENCIL_READ_ONLY for depth); the
external dependencies order earlier compute and transfer reads before the pass's
writes, and its writes before later compute, fragment and transfer reads.
"""
from __future__ import annotations

import vulkan as vk

from .errors import call
from .pipeline import Framebuffer, RenderPass
from .resource import Resource

_READ_STAGES = (vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | vk.VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT
                | vk.VK_PIPELINE_STAGE_TRANSFER_BIT)
_READ_ACCESS = vk.VK_ACCESS_SHADER_READ_BIT | vk.VK_ACCESS_TRANSFER_READ_BIT
_WRITE_STAGES = (vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | vk.VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT
                 | vk.VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT)
_WRITE_ACCESS = (vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT
                 | vk.VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT)


class MultiTargetRenderPass(RenderPass):
    """`color_formats` (attachments 0..n-1, fragment outputs at the same locations) and
    a depth attachment (attachment n)."""

    def __init__(self, device, name: str, color_formats: tuple[int, ...], depth_format: int):
        Resource.__init__(self, device, name)
        self.color_formats = tuple(color_formats)
        self.color_format, self.depth_format = self.color_formats[0], depth_format

        def attachment(fmt, final):
            return vk.VkAttachmentDescription(
                format=fmt, samples=vk.VK_SAMPLE_COUNT_1_BIT, loadOp=vk.VK_ATTACHMENT_LOAD_OP_CLEAR,
                storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE, stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE, initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
                finalLayout=final)

        n = len(self.color_formats)
        attachments = [attachment(f, vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL) for f in self.color_formats]
        attachments.append(attachment(depth_format, vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL))
        color_refs = [vk.VkAttachmentReference(attachment=i, layout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL)
                      for i in range(n)]
        depth_ref = vk.VkAttachmentReference(attachment=n, layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
        subpass = vk.VkSubpassDescription(pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS,
                                          colorAttachmentCount=n, pColorAttachments=color_refs,
                                          pDepthStencilAttachment=depth_ref)
        deps = [
            vk.VkSubpassDependency(srcSubpass=vk.VK_SUBPASS_EXTERNAL, dstSubpass=0, srcStageMask=_READ_STAGES,
                                   dstStageMask=_WRITE_STAGES, srcAccessMask=_READ_ACCESS,
                                   dstAccessMask=_WRITE_ACCESS),
            vk.VkSubpassDependency(srcSubpass=0, dstSubpass=vk.VK_SUBPASS_EXTERNAL, srcStageMask=_WRITE_STAGES,
                                   dstStageMask=_READ_STAGES, srcAccessMask=_WRITE_ACCESS,
                                   dstAccessMask=_READ_ACCESS),
        ]
        info = vk.VkRenderPassCreateInfo(attachmentCount=len(attachments), pAttachments=attachments,
                                         subpassCount=1, pSubpasses=[subpass], dependencyCount=len(deps),
                                         pDependencies=deps)
        self.handle = call(f"vkCreateRenderPass({name})", vk.vkCreateRenderPass, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_RENDER_PASS, self.handle, name)


class MultiTargetFramebuffer(Framebuffer):
    """The framebuffer of a MultiTargetRenderPass over `colors` (Images, in attachment
    order) and `depth`; `begin()` clears every attachment."""

    def __init__(self, render_pass: MultiTargetRenderPass, colors: list, depth, name: str):
        Resource.__init__(self, render_pass.device, name)
        self.width, self.height = depth.width, depth.height
        views = [img.view for img in colors] + [depth.view]
        info = vk.VkFramebufferCreateInfo(renderPass=render_pass.handle, attachmentCount=len(views),
                                          pAttachments=views, width=self.width, height=self.height, layers=1)
        self.handle = call(f"vkCreateFramebuffer({name})", vk.vkCreateFramebuffer, render_pass.device.handle, info,
                           None)
        self.render_pass = render_pass

    def begin(self, cmd, width: int | None = None, height: int | None = None, viewport=None) -> None:
        area = vk.VkRect2D(offset=vk.VkOffset2D(x=0, y=0), extent=vk.VkExtent2D(width=self.width, height=self.height))
        clear = [vk.VkClearValue(color=vk.VkClearColorValue(float32=[0.0, 0.0, 0.0, 0.0]))
                 for _ in self.render_pass.color_formats]
        clear.append(vk.VkClearValue(depthStencil=vk.VkClearDepthStencilValue(depth=1.0, stencil=0)))
        info = vk.VkRenderPassBeginInfo(renderPass=self.render_pass.handle, framebuffer=self.handle, renderArea=area,
                                        clearValueCount=len(clear), pClearValues=clear)
        vk.vkCmdBeginRenderPass(cmd, info, vk.VK_SUBPASS_CONTENTS_INLINE)
        vp = vk.VkViewport(x=0.0, y=0.0, width=float(self.width), height=float(self.height), minDepth=0.0,
                           maxDepth=1.0)
        vk.vkCmdSetViewport(cmd, 0, 1, [vp])
        vk.vkCmdSetScissor(cmd, 0, 1, [area])
