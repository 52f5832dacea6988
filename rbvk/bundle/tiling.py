"""Tile planning: split a bundle's image plane so each tile's lists fit one binding.

Pure functions over the counting pass's per-block fragment counts, unit-tested without
a GPU. Tiles form a uniform grid (one framebuffer size serves all of them) whose edge
is a whole number of counting blocks.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vk.errors import RbvkError


@dataclass(frozen=True)
class Tile:
    x0: int
    y0: int
    width: int
    height: int


@dataclass(frozen=True)
class TilePlan:
    resolution: int
    tile_edge: int  # pixels; every tile is at most tile_edge x tile_edge
    tiles: tuple[Tile, ...]
    node_capacity: int  # nodes needed by the fullest tile: the node buffer's exact size
    total_nodes: int

    @property
    def count(self) -> int:
        return len(self.tiles)


def grid_tiles(resolution: int, edge: int) -> tuple[Tile, ...]:
    tiles = []
    for y0 in range(0, resolution, edge):
        for x0 in range(0, resolution, edge):
            tiles.append(Tile(x0, y0, min(edge, resolution - x0), min(edge, resolution - y0)))
    return tuple(tiles)


def tile_node_counts(block_counts: np.ndarray, block: int, edge: int) -> np.ndarray:
    """Fragments per tile of `edge` pixels, from (by, bx) per-block counts."""
    per = edge // block
    by, bx = block_counts.shape
    ty, tx = -(-by // per), -(-bx // per)
    padded = np.zeros((ty * per, tx * per), dtype=np.int64)
    padded[:by, :bx] = block_counts
    return padded.reshape(ty, per, tx, per).sum(axis=(1, 3))


def plan_tiles(block_counts: np.ndarray, resolution: int, block: int, max_nodes: int, max_edge: int) -> TilePlan:
    """The coarsest uniform grid whose fullest tile holds at most `max_nodes` nodes and
    whose edge is at most `max_edge` pixels (the framebuffer limit).

    Fewer tiles means fewer passes over the geometry, so the first edge that fits wins.
    """
    block_counts = np.asarray(block_counts, dtype=np.int64)
    total = int(block_counts.sum())
    edge = block * -(-resolution // block)  # whole plane, rounded to blocks
    while True:
        if edge <= max_edge:
            counts = tile_node_counts(block_counts, block, edge)
            fullest = int(counts.max()) if counts.size else 0
            if fullest <= max_nodes:
                return TilePlan(resolution, min(edge, resolution), grid_tiles(resolution, edge),
                                max(fullest, 1), total)
        if edge == block:
            raise RbvkError(
                f"one {block}x{block}-pixel block holds {int(block_counts.max())} fragments, more than the "
                f"{max_nodes} nodes one tile may hold (one storage buffer, or what device memory allows): lower the "
                "bundle resolution or the depth complexity of the scene"
            )
        edge = max(block, block * -(-(edge // block) // 2))
