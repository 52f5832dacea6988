"""One chain step of the exchange loop in one submission.

A chain step uploads the texels' outgoing radiance, clears the half accumulators, traces
one batch of directions and reads the accumulators back. Done one by one, that is four
submissions and four fence waits, each upload and readback through a fresh staging
buffer. `ExchangeStep` is the radiance exchange as a tracer consumer that also records
the upload and the clear before the batch's first build (`record_before`) and the
readback after its last walk (`record_after`), through persistent host-visible buffers:
the host writes the source radiance, submits once, and reads the received light.

Because the step's own first commands reset what it accumulates, the tracer may run it
again after a node-buffer overflow (`rerunnable`) instead of counting fragments first.
The SH accumulators sum over several batches, so with them it may not.

A target with several chains (LightmapTarget(chains=...)) has that many sources and
accumulator pairs; the step uploads and reads back all of them, so one batch can serve
the chains of a stochastic-iteration round (rbvk.bake.solver.Transport.gather_chains).
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from .radiance_exchange import LightmapPass, LightmapTarget


class ExchangeStep:
    def __init__(self, target: LightmapTarget, exchange: LightmapPass):
        self.target, self.exchange, self.name = target, exchange, exchange.name
        self.rerunnable = target.sh is None
        self.source = Buffer(target.device, target.radiance.size, buf.TRANSFER_SRC, "exchange_step/source", host=True)
        self.received_host = Buffer(target.device, target.irradiance.size, buf.TRANSFER_DST,
                                    "exchange_step/received", host=True, readback=True)
        self._source = self.source.view(np.float32, 4 * target.chains * target.texels).reshape(
            target.chains, target.texels, 4)
        self._source[:] = 0.0

    def set_source(self, radiance: np.ndarray, chain: int = 0) -> None:
        """The texels' outgoing front-side radiance (height, width, 3) of `chain` for the
        next batch (a host write: the GPU must not be reading the source buffer, i.e. be
        idle)."""
        self._source[chain, :, :3] = np.asarray(radiance, np.float32).reshape(self.target.texels, 3)

    def received(self, chains: int = 1) -> np.ndarray:
        """(chains, 2, height, width, 4), each chain's as LightmapTarget.read(), from the
        last batch's readback: a view of it, valid until the next batch (callers make
        their own arrays from it, with no copy in between)."""
        t = self.target
        return self.received_host.view(np.float32, chains * 8 * t.texels).reshape(chains, 2, t.height, t.width, 4)

    # -- tracer consumer ------------------------------------------------------------
    def record_before(self, cmd) -> None:
        t = self.target
        # The previous submission's shaders read the radiance and wrote the accumulators.
        sync.memory_barrier(cmd, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.TRANSFER,
                            vk.VK_ACCESS_MEMORY_WRITE_BIT | vk.VK_ACCESS_MEMORY_READ_BIT, sync.TRANSFER_RW)
        vk.vkCmdCopyBuffer(cmd, self.source.handle, t.radiance.handle, 1,
                           [vk.VkBufferCopy(srcOffset=0, dstOffset=0, size=t.radiance.size)])
        vk.vkCmdFillBuffer(cmd, t.irradiance.handle, 0, t.irradiance.size, 0)
        sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)

    def record(self, cmd, tile, slot: int) -> None:
        self.exchange.record(cmd, tile, slot)

    def record_after(self, cmd) -> None:
        t = self.target
        sync.memory_barrier(cmd, sync.COMPUTE, sync.TRANSFER, sync.SHADER_RW, sync.TRANSFER_RW)
        vk.vkCmdCopyBuffer(cmd, t.irradiance.handle, self.received_host.handle, 1,
                           [vk.VkBufferCopy(srcOffset=0, dstOffset=0, size=t.irradiance.size)])
        sync.memory_barrier(cmd, sync.TRANSFER, sync.HOST, sync.TRANSFER_W, sync.HOST_R)

    def destroy(self) -> None:
        """Frees the step's own buffers (the exchange pass and target stay the caller's)."""
        self._source = None
        for r in (self.received_host, self.source):
            r.destroy()
