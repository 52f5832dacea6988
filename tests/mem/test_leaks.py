"""Creation and release return every live-object count to its baseline."""
from __future__ import annotations

import numpy as np
import pytest
import vulkan as vk

from rbvk import layouts as L
from rbvk.vk import buffer as buf
from rbvk.vk.resource import LIVE, Resource

pytestmark = pytest.mark.gpu


def make_buffer(device, commands):
    return [buf.Buffer(device, 256, buf.STORAGE, "leak/buffer")]


def make_image(device, commands):
    from rbvk.vk.image import STORAGE, Image

    return [Image(device, 8, 8, vk.VK_FORMAT_R32_UINT, STORAGE, "leak/image")]


def make_sampler(device, commands):
    from rbvk.vk.image import Sampler

    return [Sampler(device, "leak/sampler")]


def make_fence(device, commands):
    from rbvk.vk.sync import Fence

    return [Fence(device, "leak/fence")]


def make_command_pool(device, commands):
    from rbvk.vk.commands import CommandPool

    pool = CommandPool(device, "leak/pool")
    pool.allocate("leak/cmd")
    return [pool]


def make_query_pool(device, commands):
    from rbvk.vk.query import TimestampPool

    return [TimestampPool(device, 4, "leak/timestamps")]


def make_descriptors(device, commands):
    from rbvk.vk.descriptors import DescriptorSet, DescriptorSetLayout

    layout = DescriptorSetLayout(device, L.BUNDLE_BINDINGS)
    return [DescriptorSet(layout, "leak/set"), layout]


def make_pipelines(device, commands):
    from rbvk.vk.descriptors import DescriptorSetLayout
    from rbvk.vk.pipeline import ComputePipeline, Framebuffer, GraphicsPipeline, PipelineLayout, RenderPass

    set_layout = DescriptorSetLayout(device, L.BUNDLE_BINDINGS)
    layout = PipelineLayout(device, [set_layout], L.TILE_PUSH.size, "leak/layout")
    render_pass = RenderPass(device, "leak/render_pass")
    fb = Framebuffer(render_pass, 8, 8, "leak/fb")
    graphics = GraphicsPipeline(device, layout, render_pass, ["passes/bundle.vert", "passes/bundle_empty.frag"],
                                [3], "leak/graphics")
    compute = ComputePipeline(device, layout, "passes/list_walk.comp")
    return [compute, graphics, fb, render_pass, layout, set_layout]


def make_shader_module(device, commands):
    from rbvk.vk.pipeline import ShaderModule

    return [ShaderModule(device, "passes/list_walk.comp")]


def make_tracer(device, commands):
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer

    tris = np.array([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]], float)
    geometry = BundleGeometry(device, commands, tris)
    tracer = RayBundleTracer(device, geometry, 16)
    tracer.trace_all(np.array([0.0, 0.0, 1.0]))
    return [tracer, geometry]


def make_render_targets(device, commands):
    from rbvk.vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, Image
    from rbvk.vk.render_targets import MultiTargetFramebuffer, MultiTargetRenderPass

    color = vk.VK_FORMAT_R32G32B32A32_SFLOAT
    render_pass = MultiTargetRenderPass(device, "leak/targets", (color, color), vk.VK_FORMAT_D32_SFLOAT)
    images = [Image(device, 8, 8, color, COLOR_ATTACHMENT, f"leak/target{i}") for i in range(2)]
    depth = Image(device, 8, 8, vk.VK_FORMAT_D32_SFLOAT, DEPTH_ATTACHMENT, "leak/depth")
    fb = MultiTargetFramebuffer(render_pass, images, depth, "leak/targets_fb")
    return [fb, depth, *images, render_pass]


#: Classes that need a window: tests/render/test_window.py leak-tests them under Xvfb.
WINDOW_ONLY = {"Surface", "Swapchain"}
FACTORIES = [make_buffer, make_image, make_sampler, make_fence, make_command_pool, make_query_pool,
             make_descriptors, make_pipelines, make_shader_module, make_tracer, make_render_targets]


def snapshot():
    from rbvk.vk.memory import Allocation

    return {k: v for k, v in LIVE.items() if v}, Allocation.live_bytes


@pytest.mark.parametrize("factory", FACTORIES, ids=lambda f: f.__name__)
def test_create_and_release_returns_to_baseline(device, commands, factory):
    baseline = snapshot()
    for _ in range(3):
        made = factory(device, commands)
        assert snapshot() != baseline
        for obj in made:
            obj.destroy()
            obj.destroy()  # idempotent
        assert snapshot() == baseline


def test_device_teardown_destroys_leftovers_in_reverse_order():
    from rbvk.vk.device import Device

    order = []
    with Device(validation=True) as dev:
        made = make_pipelines(dev, None)
        for obj in made:
            original = obj._release
            obj._release = (lambda o, f: lambda h: (order.append(o.name), f(h)))(obj, original)
        before = dict(LIVE)
    # created: set_layout, layout, render_pass, fb, graphics, compute -> destroyed reversed
    assert order == [o.name for o in made]
    for obj in made:
        assert not obj.alive
    assert all(LIVE[k] <= before.get(k, 0) for k in LIVE)


def all_subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from all_subclasses(sub)


def test_every_wrapper_class_has_a_leak_test(device, commands):
    """A meta-test: each concrete Resource subclass is created by some factory above."""
    import rbvk.vk.commands, rbvk.vk.descriptors, rbvk.vk.image, rbvk.vk.memory  # noqa: F401
    import rbvk.vk.pipeline, rbvk.vk.query, rbvk.vk.sync  # noqa: F401

    seen = set()
    for factory in FACTORIES:
        before = dict(LIVE)
        made = factory(device, commands)
        seen |= {k for k in LIVE if LIVE[k] > before.get(k, 0)}
        for obj in made:
            obj.destroy()
    concrete = {c.__name__ for c in all_subclasses(Resource) if not c.__name__.startswith("_")} - WINDOW_ONLY
    assert concrete <= seen, f"no leak test creates {concrete - seen}"
