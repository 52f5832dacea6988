"""rbvk.bake.light_probes: the grid over the scene's bounds and the --probes value."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.light_probes import AUTO_CELLS, MAX_PROBES, parse_probes, probe_grid
from rbvk.vk.errors import RbvkError

BOX = np.array([[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 2.0, 1.0]]])  # bounds 4 x 2 x 1 m


def test_the_grid_covers_the_bounds_with_cell_centres():
    positions, origin, spacing, dims = probe_grid(BOX, 0.5)
    assert spacing == 0.5 and dims == (8, 4, 2) and len(positions) == 64
    np.testing.assert_allclose(origin, [0.25, 0.25, 0.25])
    np.testing.assert_allclose(positions.min(axis=0), [0.25, 0.25, 0.25])
    np.testing.assert_allclose(positions.max(axis=0), [3.75, 1.75, 0.75])
    # x-major order: index (i * ny + j) * nz + k
    np.testing.assert_allclose(positions[(3 * 4 + 2) * 2 + 1], origin + [1.5, 1.0, 0.5])


def test_auto_and_the_probe_cap():
    _, _, spacing, dims = probe_grid(BOX, "auto")
    assert spacing == pytest.approx(4.0 / AUTO_CELLS) and dims[0] == AUTO_CELLS
    positions, _, spacing, dims = probe_grid(BOX, 0.001)  # 8 million probes asked
    assert len(positions) <= MAX_PROBES and spacing > 0.001 and np.prod(dims) == len(positions)


@pytest.mark.parametrize("value, parsed", [("none", None), (None, None), ("auto", "auto"), ("0.25", 0.25)])
def test_parse_probes(value, parsed):
    assert parse_probes(value) == parsed


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "x"])
def test_parse_probes_refuses(value):
    with pytest.raises(RbvkError, match="--probes"):
        parse_probes(value)
