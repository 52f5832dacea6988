"""Descriptor set layouts, pools and sets built from a `layouts.BindingTable`.

Binding numbers come only from the table (written once in rbvk/layouts.py), never from
literals at the call site.
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import BindingTable
from .errors import call
from .resource import Resource

DESCRIPTOR_TYPES = {
    "uniform_buffer": vk.VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER,
    "storage_buffer": vk.VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
    "storage_image": vk.VK_DESCRIPTOR_TYPE_STORAGE_IMAGE,
    "combined_image_sampler": vk.VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER,
}
ALL_STAGES = vk.VK_SHADER_STAGE_ALL


class DescriptorSetLayout(Resource):
    def __init__(self, device, table: BindingTable, name: str | None = None):
        super().__init__(device, name or f"{table.name.lower()}/set_layout")
        self.table = table
        self.set_index = table.set
        bindings = [
            vk.VkDescriptorSetLayoutBinding(
                binding=b.binding, descriptorType=DESCRIPTOR_TYPES[b.kind], descriptorCount=1, stageFlags=ALL_STAGES
            )
            for b in table.bindings
        ]
        info = vk.VkDescriptorSetLayoutCreateInfo(bindingCount=len(bindings), pBindings=bindings)
        self.handle = call(f"vkCreateDescriptorSetLayout({self.name})", vk.vkCreateDescriptorSetLayout,
                           device.handle, info, None)

    def _release(self, handle) -> None:
        vk.vkDestroyDescriptorSetLayout(self.device.handle, handle, None)


class DescriptorSet(Resource):
    """One set from its own small pool (sets here are few and long-lived)."""

    def __init__(self, layout: DescriptorSetLayout, name: str):
        device = layout.device
        super().__init__(device, name)
        self.layout = layout
        sizes = [vk.VkDescriptorPoolSize(type=DESCRIPTOR_TYPES[b.kind], descriptorCount=1) for b in layout.table.bindings]
        pool_info = vk.VkDescriptorPoolCreateInfo(maxSets=1, poolSizeCount=len(sizes), pPoolSizes=sizes)
        self.handle = call(f"vkCreateDescriptorPool({name})", vk.vkCreateDescriptorPool, device.handle, pool_info, None)
        alloc = vk.VkDescriptorSetAllocateInfo(descriptorPool=self.handle, descriptorSetCount=1,
                                               pSetLayouts=[layout.handle])
        self.set = vk.vkAllocateDescriptorSets(device.handle, alloc)[0]
        device.set_name(vk.VK_OBJECT_TYPE_DESCRIPTOR_SET, self.set, name)

    def write(self, name: str, resource, sampler=None, image_layout: int | None = None) -> None:
        """Point binding `name` (a table entry) at a Buffer or Image (sampled images are
        read in `image_layout`, by default SHADER_READ_ONLY_OPTIMAL)."""
        b = self.layout.table[name]
        kind = DESCRIPTOR_TYPES[b.kind]
        common = dict(dstSet=self.set, dstBinding=b.binding, dstArrayElement=0, descriptorCount=1, descriptorType=kind)
        if b.kind in ("uniform_buffer", "storage_buffer"):
            info = vk.VkDescriptorBufferInfo(buffer=resource.handle, offset=0, range=resource.size)
            write = vk.VkWriteDescriptorSet(pBufferInfo=[info], **common)
        else:
            layout = vk.VK_IMAGE_LAYOUT_GENERAL if b.kind == "storage_image" else vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL
            if image_layout is not None:
                layout = image_layout
            info = vk.VkDescriptorImageInfo(sampler=sampler.handle if sampler else None, imageView=resource.view,
                                            imageLayout=layout)
            write = vk.VkWriteDescriptorSet(pImageInfo=[info], **common)
        vk.vkUpdateDescriptorSets(self.device.handle, 1, [write], 0, None)

    def _release(self, handle) -> None:
        vk.vkDestroyDescriptorPool(self.device.handle, handle, None)
