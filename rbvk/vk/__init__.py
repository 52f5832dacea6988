"""A thin Vulkan core: one module per kind of Vulkan object, each owned explicitly.

Every wrapper derives from `resource.Resource`: it has an idempotent `destroy()`,
supports `with`, and registers with its `Device`, which destroys leftovers in reverse
creation order before the device itself goes.
"""
