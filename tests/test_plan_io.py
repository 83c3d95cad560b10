"""The one plan type and its file format: round trips, files of older writers, refusals."""

from __future__ import annotations

import copy
import dataclasses
import json
import pickle

import numpy as np
import pytest

from robust_centroidal.errors import PlanFileError
from robust_centroidal.plans import MotionPlan
from robust_centroidal.plans.file_format import FORMAT_VERSION, load_plan, plan_to_arrays, save_plan
from robust_centroidal.sim.synthetic import standing_plan


@pytest.fixture(scope="module")
def stand(solo12):
    plan = standing_plan(solo12, n_intervals=12)
    gains = {"feedback_gains": np.arange(12 * 12 * 9.0).reshape(12, 12, 9)}
    return dataclasses.replace(plan, stochastic=gains)


def test_round_trip_keeps_every_array_and_the_meta(tmp_path, stand):
    plan = load_plan(save_plan(stand, tmp_path / "p.npz"), whole_body=True)
    for name in ("X", "forces", "contact_active", "contact_positions", "gravity", "q", "v", "tau"):
        np.testing.assert_array_equal(getattr(plan, name), getattr(stand, name))
    np.testing.assert_array_equal(
        plan.stochastic["feedback_gains"], stand.stochastic["feedback_gains"]
    )
    assert (plan.dt, plan.mass, plan.mu, plan.feet) == (stand.dt, stand.mass, stand.mu, stand.feet)
    assert plan.robot == "solo12" and plan.gait_type == "stand"
    assert plan.meta["format_version"] == FORMAT_VERSION
    assert plan.meta["config"] == stand.meta["config"]


def test_a_file_of_the_former_synthetic_writer_still_loads(tmp_path, stand):
    """The campaign's synthetic plans were written without gravity, mu and format_version."""
    arrays = plan_to_arrays(stand)
    del arrays["gravity"], arrays["mu"], arrays["feedback_gains"]
    arrays["meta"] = np.array(json.dumps(stand.meta))
    np.savez(tmp_path / "old.npz", **arrays)
    plan = load_plan(tmp_path / "old.npz", whole_body=True)
    np.testing.assert_array_equal(plan.q, stand.q)
    np.testing.assert_array_equal(plan.gravity, [0.0, 0.0, -9.81])
    assert np.isnan(plan.mu)


def test_a_newer_format_and_a_centroidal_plan_for_the_simulator_are_refused(tmp_path, stand):
    arrays = plan_to_arrays(stand)
    arrays["meta"] = np.array(json.dumps({**stand.meta, "format_version": FORMAT_VERSION + 1}))
    np.savez(tmp_path / "new.npz", **arrays)
    with pytest.raises(PlanFileError, match="format_version 2.*reads up to 1"):
        load_plan(tmp_path / "new.npz")
    centroidal = save_plan(stand.with_whole_body(), tmp_path / "c.npz")
    save_plan(dataclasses.replace(load_plan(centroidal), wholebody={}), centroidal)
    assert not load_plan(centroidal).has_whole_body
    with pytest.raises(PlanFileError, match=r"q, v, tau.*--whole-body"):
        load_plan(centroidal, whole_body=True)
    with pytest.raises(PlanFileError, match="no whole-body trajectory"):
        _ = load_plan(centroidal).tau


def test_inconsistent_arrays_are_named(tmp_path, stand):
    arrays = plan_to_arrays(stand)
    arrays["contact_positions"] = arrays["contact_positions"][:-1]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(PlanFileError, match="contact_positions"):
        load_plan(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="unknown whole-body arrays"):
        stand.with_whole_body(torque=stand.tau)


def test_a_plan_refuses_every_change(stand):
    """A plan is shared (session fixtures, campaign workers): its arrays, records and fields
    refuse writes, so a test that changed a shared plan fails where it writes."""
    arrays = ["gravity", "X", "forces", "contact_active", "contact_positions"]
    for name in arrays + ["q", "v", "tau"]:
        with pytest.raises(ValueError, match="read-only"):
            getattr(stand, name)[0] = 0
    with pytest.raises(ValueError, match="read-only"):
        stand.stochastic["feedback_gains"] += 1.0
    with pytest.raises(ValueError, match="read-only"):
        stand.com[:, 2] = 0.0  # a view of X
    with pytest.raises(dataclasses.FrozenInstanceError):
        stand.X = np.zeros_like(stand.X)
    for change in (
        lambda: stand.meta.__setitem__("mode", "nominal"),
        lambda: stand.meta["config"]["gait"].update(type="trot"),
        lambda: stand.stochastic.__setitem__("feedback_gains", None),
        lambda: stand.wholebody.pop("q"),
    ):
        with pytest.raises(TypeError, match="read-only"):
            change()
    assert stand.meta["mode"] == "synthetic" and stand.has_whole_body


def test_a_plan_owns_read_only_copies_and_derived_plans_stay_read_only(stand):
    """The arrays a plan is made from stay the caller's (writable, not aliased); plans derived
    by replace, with_whole_body, pickle and deepcopy are as read-only as the original."""
    X = np.array(stand.X)
    q = np.array(stand.q)
    plan = dataclasses.replace(stand, X=X, meta={**stand.meta, "seeds": [1, 2]})
    plan = plan.with_whole_body(q=q)
    X[0, 0] += 1.0
    q[0, 0] += 1.0
    assert plan.X[0, 0] == stand.X[0, 0] and plan.q[0, 0] == stand.q[0, 0]
    with pytest.raises(TypeError, match="read-only"):
        plan.meta["seeds"].append(3)
    assert plan.meta["seeds"] == [1, 2]
    assert json.loads(json.dumps(plan.meta)) == {**stand.meta, "seeds": [1, 2]}
    for other in (pickle.loads(pickle.dumps(plan)), copy.deepcopy(plan)):
        assert isinstance(other, MotionPlan)
        np.testing.assert_array_equal(other.X, plan.X)
        assert other.meta == plan.meta and other.feet == plan.feet
        for array in (other.X, other.q, other.stochastic["feedback_gains"]):
            assert not array.flags.writeable
        with pytest.raises(TypeError, match="read-only"):
            other.meta["seeds"].append(3)
