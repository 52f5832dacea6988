"""Tile planning over per-block counts: pure functions, no GPU."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.tiling import grid_tiles, plan_tiles, tile_node_counts
from rbvk.vk.errors import RbvkError


def test_whole_plane_when_it_fits():
    counts = np.full((4, 4), 10)
    plan = plan_tiles(counts, 64, 16, max_nodes=160, max_edge=4096)
    assert plan.count == 1 and plan.node_capacity == 160 and plan.total_nodes == 160


def test_splits_until_the_fullest_tile_fits():
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 100, (16, 16))
    plan = plan_tiles(counts, 256, 16, max_nodes=counts.sum() // 6, max_edge=4096)
    per_tile = tile_node_counts(counts, 16, plan.tile_edge)
    assert per_tile.max() <= counts.sum() // 6
    assert plan.node_capacity == per_tile.max(), "capacity is the exact count of the fullest tile"
    # and the grid one step coarser would not have fitted
    coarser = tile_node_counts(counts, 16, plan.tile_edge * 2)
    assert coarser.max() > counts.sum() // 6


def test_tiles_cover_the_plane_exactly_once():
    for res, edge in [(100, 32), (64, 64), (1, 16), (4096, 1024)]:
        cover = np.zeros((res, res), int)
        for t in grid_tiles(res, edge):
            cover[t.y0:t.y0 + t.height, t.x0:t.x0 + t.width] += 1
        assert np.all(cover == 1)


def test_framebuffer_limit_forces_tiles():
    plan = plan_tiles(np.ones((8, 8)), 128, 16, max_nodes=10**9, max_edge=64)
    assert plan.tile_edge == 64 and plan.count == 4


def test_a_block_too_full_for_one_binding_is_a_clear_error():
    counts = np.zeros((4, 4))
    counts[1, 2] = 1000
    with pytest.raises(RbvkError, match="block holds 1000 fragments"):
        plan_tiles(counts, 64, 16, max_nodes=999, max_edge=4096)
