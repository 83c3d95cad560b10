"""Sweeps: dotted field paths, grids, push axes, ``--set``, sweep campaigns and their report.

Campaigns here use the synthetic standing planner of :mod:`robust_centroidal.campaign.runner`
(no solver) on very short horizons: what is tested is the bookkeeping (grid, plans, seeds, store,
report), not the planner.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from robust_centroidal.errors import ConfigError
from robust_centroidal.sim.disturbance import draw_push, trial_streams
from robust_centroidal.sim.scenario import ScenarioConfig

# ------------------------------------------------------------------------------------------
# push axes
# ------------------------------------------------------------------------------------------


def test_lateral_push_has_no_x_and_the_planar_push_y_distribution():
    """``push_axes: [y]``: f_x = 0 in every trial, f_y the planar push's own draw (common random
    numbers) and distributed N(0, sigma^2) (KS test against the normal law, 4000 seeds)."""
    planar = ScenarioConfig(push_sigma=3.87)
    lateral = ScenarioConfig(push_sigma=3.87, push_axes=["y"])
    seeds = range(4000)
    fp = np.array([draw_push(trial_streams(s)[0], planar, 1.65).force for s in seeds])
    fl = np.array([draw_push(trial_streams(s)[0], lateral, 1.65).force for s in seeds])
    starts = [draw_push(trial_streams(s)[0], lateral, 1.65).start for s in range(20)]
    assert np.all(fl[:, 0] == 0.0) and np.all(fl[:, 2] == 0.0)
    assert np.array_equal(fl[:, 1], fp[:, 1])
    assert starts == [draw_push(trial_streams(s)[0], planar, 1.65).start for s in range(20)]
    assert stats.kstest(fl[:, 1] / 3.87, "norm").pvalue > 1e-3
    assert np.std(fl[:, 1]) == pytest.approx(3.87, rel=0.05)
    assert np.std(fp[:, 0]) == pytest.approx(3.87, rel=0.05)  # the planar push keeps its x


def test_push_axes_are_validated_and_normalized():
    assert ScenarioConfig().push_axes == ("x", "y")
    assert ScenarioConfig(push_axes=["y", "x"]).push_axes == ("x", "y")
    assert ScenarioConfig(push_axes="y").push_axes == ("y",)
    with pytest.raises(ConfigError, match=r"scenario.push_axes entries must be one of"):
        ScenarioConfig(push_axes=["z"])
    with pytest.raises(ConfigError, match="scenario.push_axes must be a non-empty list"):
        ScenarioConfig(push_axes=[])
    with pytest.raises(ConfigError, match="names an axis twice"):
        ScenarioConfig(push_axes=["y", "y"])
