"""rbvk.bake.plan: the flat keyword form maps onto the plan's parts, the schedule picks the
solver the way the CLI documents, and a bad schedule is refused before any GPU work."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.loop import bake
from rbvk.bake.plan import BakePlan, Schedule


def _plan(**keywords) -> BakePlan:
    tris = np.zeros((2, 3, 3))
    return BakePlan.of(tris, np.full((2, 3), 0.5), np.zeros((2, 3)), atlas=None, **keywords)


def test_flat_keywords_land_in_their_parts():
    held = np.ones((4, 4), bool)
    plan = _plan(directions=64, bounces=2, resolution=96, seed=7, dome_radiance=(1.0, 2.0, 3.0), distant=["sun"],
                 target_error=0.02, time_limit=9.0, sh_order=2, focus=((0, 0, 0), 1.0), held=held,
                 presence=np.ones(2), solver="iteration", chain_step="separate")
    assert plan.resolution == 96 and plan.sh_order == 2
    assert plan.schedule == Schedule(64, 2, 0.02, 9.0, 0.01, 7, "iteration", "separate")
    assert plan.lights.dome_radiance == (1.0, 2.0, 3.0) and plan.lights.distant == ("sun",) and plan.lights.explicit
    assert plan.sector.focus == ((0, 0, 0), 1.0) and plan.sector.held is held
    assert plan.surfaces.presence is not None and plan.surfaces.albedo.shape == (2, 3)


def test_the_view_gives_its_weights_unless_weights_are_given():
    class View:
        weight = np.full((2, 2), 0.25)

    assert _plan(view=View()).view_weight is View.weight
    given = np.ones((2, 2))
    assert _plan(view=View(), view_weight=given).view_weight is given
    assert _plan().view_weight is None and not _plan().lights.explicit


@pytest.mark.parametrize("bounces, solver, method", [(None, None, "iteration"), (3, None, "jacobi"),
                                                     (0, None, "iteration"), (3, "iteration", "iteration")])
def test_the_schedule_picks_jacobi_only_for_given_bounces(bounces, solver, method):
    assert Schedule(bounces=bounces, solver=solver).method == method


@pytest.mark.parametrize("keywords", [{"solver": "gauss-seidel"}, {"chain_step": "merged"}])
def test_a_bad_schedule_is_refused_before_any_gpu_work(keywords):
    with pytest.raises(ValueError, match="must be one of"):
        bake(None, None, _plan(**keywords))  # no device: the check comes first
