"""GPU timestamp queries: named intervals per pass, in milliseconds."""
from __future__ import annotations

import numpy as np
import vulkan as vk

from .errors import call
from .resource import Resource


class TimestampPool(Resource):
    """`capacity` timestamps; `mark(cmd, label)` writes one, `intervals()` gives
    {label: ms} for consecutive marks (the interval ends at the next mark)."""

    def __init__(self, device, capacity: int, name: str = "timestamps"):
        super().__init__(device, name)
        self.capacity = capacity
        info = vk.VkQueryPoolCreateInfo(queryType=vk.VK_QUERY_TYPE_TIMESTAMP, queryCount=capacity)
        self.handle = call(f"vkCreateQueryPool({name})", vk.vkCreateQueryPool, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_QUERY_POOL, self.handle, name)
        self.period_ns = float(device.limits["timestampPeriod"])
        self.labels: list[str] = []

    def reset(self, cmd) -> None:
        vk.vkCmdResetQueryPool(cmd, self.handle, 0, self.capacity)
        self.labels = []

    def mark(self, cmd, label: str) -> None:
        if len(self.labels) >= self.capacity:
            raise ValueError(f"{self.name}: more than {self.capacity} timestamps")
        vk.vkCmdWriteTimestamp(cmd, vk.VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, self.handle, len(self.labels))
        self.labels.append(label)

    def read_ns(self) -> np.ndarray:
        n = len(self.labels)
        if n == 0:
            return np.zeros(0)
        data = vk.ffi.new("uint64_t[]", n)
        call(f"vkGetQueryPoolResults({self.name})", vk.vkGetQueryPoolResults, self.device.handle, self.handle, 0, n,
             n * 8, data, 8, vk.VK_QUERY_RESULT_64_BIT | vk.VK_QUERY_RESULT_WAIT_BIT)
        return np.frombuffer(vk.ffi.buffer(data, n * 8), np.uint64).astype(np.float64) * self.period_ns

    def intervals(self) -> dict[str, float]:
        """Milliseconds from each mark to the next; the last mark only closes an interval."""
        t = self.read_ns()
        out: dict[str, float] = {}
        for i in range(len(t) - 1):
            out[self.labels[i]] = out.get(self.labels[i], 0.0) + (t[i + 1] - t[i]) * 1e-6
        return out

    def _release(self, handle) -> None:
        vk.vkDestroyQueryPool(self.device.handle, handle, None)


def mark_if(timer: TimestampPool | None, cmd, label: str) -> None:
    """`timer.mark(cmd, label)` where a pass was handed a timer (passes time themselves only on request)."""
    if timer is not None:
        timer.mark(cmd, label)
