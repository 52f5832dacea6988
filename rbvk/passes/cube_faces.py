"""Drawing the scene once per cube face into faces laid side by side in one image (the
area-light shadow maps and the local lights' reflective shadow maps share this)."""
from __future__ import annotations

from functools import lru_cache

import vulkan as vk


@lru_cache(maxsize=64)
def _face_rects(face: int, size: int):
    """The viewport and scissor of face `face` (built once: a bake draws each face of its
    area lights' shadow maps hundreds of times, and building the structs costs more than
    the Vulkan calls)."""
    viewport = vk.VkViewport(x=float(face * size), y=0.0, width=float(size), height=float(size), minDepth=0.0,
                             maxDepth=1.0)
    scissor = vk.VkRect2D(offset=vk.VkOffset2D(x=face * size, y=0), extent=vk.VkExtent2D(width=size, height=size))
    return [viewport], [scissor]


def draw_cube_faces(cmd, layout, push, face_field: tuple[str, int], faces, size: int, triangle_count: int) -> None:
    """Inside a begun render pass with the pipeline and vertex buffer bound: for each face,
    viewport and scissor on its size x size square at x = face * size, the face number
    written to push[field][index] and pushed, and one draw of every triangle."""
    field, index = face_field
    for face in faces:
        viewports, scissors = _face_rects(face, size)
        vk.vkCmdSetViewport(cmd, 0, 1, viewports)
        vk.vkCmdSetScissor(cmd, 0, 1, scissors)
        push[field][index] = face
        layout.push(cmd, push)
        if triangle_count:
            vk.vkCmdDraw(cmd, 3 * triangle_count, 1, 0, 0)
