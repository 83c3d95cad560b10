"""Joint torque limits of the whole-body DDP (box-constrained FDDP, hard bounds with CSQP).

The violating case is ANYmal's bound cut to one step with the nominal SCP (1-2 s): unbounded,
its tracking solve asked 1.37 times the 80 Nm hip limit of the swing legs after lift-off. The
limits are read from the URDF's ``effortLimit`` here, independently of ``RobotModel``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

from robust_centroidal.cli import main  # noqa: E402
from robust_centroidal.config.field_paths import config_with_settings  # noqa: E402
from robust_centroidal.config.planner import load_config  # noqa: E402
from robust_centroidal.contact.gaits import make_contact_plan  # noqa: E402
from robust_centroidal.errors import ConfigError  # noqa: E402
from robust_centroidal.pipeline import plan_motion  # noqa: E402
from robust_centroidal.robot.model import load_robot  # noqa: E402
from robust_centroidal.wholebody import (  # noqa: E402
    ProblemReferences,
    WholeBodySettings,
    WholeBodyStatus,
    WholeBodyWeights,
    build_problem,
    com_progression,
    solve_warm_start,
    static_forces,
)

#: roundoff allowed on a bound (Nm): the box FDDP clamps the controls to it exactly
ROUNDOFF = 1e-9


def _urdf_limits(robot) -> np.ndarray:
    return np.array(robot.model.effortLimit, dtype=float)[-robot.n_joints :]


def _anymal_bound_one_step(**settings):
    config = load_config("anymal_bound")
    changes = [("gait.n_steps", 1)]
    changes += [(f"wholebody.settings.{k}", v) for k, v in settings.items()]
    return plan_motion(config_with_settings(config, changes), mode="nominal", whole_body=True)


@pytest.fixture(scope="module")
def anymal():
    return load_robot("anymal")


@pytest.fixture(scope="module")
def anymal_outcome():
    return _anymal_bound_one_step()


@pytest.mark.slow
def test_anymal_bound_torques_within_the_urdf_limits(anymal, anymal_outcome) -> None:
    limits = _urdf_limits(anymal)
    assert np.all(limits == 80.0)  # ANYmal's URDF: 80 Nm on every joint
    for name, stage in anymal_outcome.stages.items():
        assert stage.status is WholeBodyStatus.CONVERGED, name
        assert np.all(np.abs(stage.tau) <= limits + ROUNDOFF), name
    tau = anymal_outcome.plan.tau
    assert np.all(np.abs(tau) <= limits + ROUNDOFF)
    # the bound is reached (the case exercises it): unbounded this plan asks 1.37 x the limit
    assert np.abs(tau).max() > 0.999 * 80.0


def test_torque_limit_factor_tightens_the_bound(anymal) -> None:
    plan = make_contact_plan(
        dataclasses.replace(load_config("anymal_bound").gait, n_steps=1), anymal.feet0, anymal.feet
    )
    weights = WholeBodyWeights.for_gait("bound")
    free = solve_warm_start(anymal, plan, weights, WholeBodySettings(max_iterations=30))
    peak = np.abs(free.tau).max()  # about 0.54 x 80 Nm
    factor = 0.8 * peak / 80.0
    tight = solve_warm_start(
        anymal,
        plan,
        weights,
        WholeBodySettings(
            max_iterations=30, torque_limit_factor=factor, warm_start_torque_limits=True
        ),
    )
    assert np.all(np.isfinite(tight.tau))
    assert np.abs(tight.tau).max() <= 0.8 * peak + ROUNDOFF
    assert np.abs(tight.tau).max() > 0.8 * peak - 1e-6  # at the tightened bound


def test_warm_start_is_unbounded_by_default(anymal) -> None:
    """The default warm start (it only seeds the SCP and the tracking solve) keeps its torques
    free: a bound at 0.8 x its peak leaves the same motion."""
    plan = make_contact_plan(
        dataclasses.replace(load_config("anymal_bound").gait, n_steps=1), anymal.feet0, anymal.feet
    )
    weights = WholeBodyWeights.for_gait("bound")
    free = solve_warm_start(anymal, plan, weights, WholeBodySettings(max_iterations=30))
    factor = 0.8 * np.abs(free.tau).max() / 80.0
    same = solve_warm_start(
        anymal, plan, weights, WholeBodySettings(max_iterations=30, torque_limit_factor=factor)
    )
    np.testing.assert_array_equal(same.tau, free.tau)


def test_solo12_plan_is_the_unbounded_fddp_one(solo12, solo12_one_step_plan) -> None:
    """Solo12's 1000 Nm placeholders are never reached: the box FDDP's warm start is plain FDDP's
    on the same problem, up to roundoff (the box QP's factorization)."""
    assert np.all(_urdf_limits(solo12) == 1000.0)
    settings, weights = WholeBodySettings(), WholeBodyWeights()
    boxed = solve_warm_start(solo12, solo12_one_step_plan, weights, settings)
    refs = ProblemReferences(
        com=com_progression(solo12, solo12_one_step_plan, settings.com_profile),
        forces=static_forces(solo12, solo12_one_step_plan),
        force_weight=weights.force_regularization,
    )
    problem = build_problem(solo12, solo12_one_step_plan, weights, settings, refs)
    fddp = crocoddyl.SolverFDDP(problem)
    fddp.th_stop = settings.th_stop * problem.T
    xs = [np.array(problem.x0)] * (problem.T + 1)
    assert fddp.solve(xs, list(problem.quasiStatic(xs[:-1])), 100, False, settings.init_reg)
    assert boxed.iterations == fddp.iter
    np.testing.assert_allclose(boxed.tau, np.array(fddp.us), rtol=0, atol=1e-8)
    np.testing.assert_allclose(boxed.q, np.array(fddp.xs)[:, : solo12.model.nq], rtol=0, atol=1e-10)
    assert np.abs(boxed.tau).max() < 0.01 * 1000.0


def test_csqp_bounds_the_torques_hard(solo12, solo12_one_step_plan) -> None:
    """CSQP's control constraint: a bound of 0.9 x the unbounded warm start's peak torque
    (about 1.5 Nm, a factor 1.5e-3 of Solo12's 1000 Nm) holds to 1e-5 Nm."""
    free = solve_warm_start(solo12, solo12_one_step_plan, settings=WholeBodySettings(solver="csqp"))
    bound = 0.9 * np.abs(free.tau).max()
    settings = WholeBodySettings(
        solver="csqp", torque_limit_factor=bound / 1000.0, warm_start_torque_limits=True
    )
    bounded = solve_warm_start(solo12, solo12_one_step_plan, settings=settings)
    assert bounded.status is WholeBodyStatus.CONVERGED
    assert np.abs(bounded.tau).max() <= bound + 1e-5
    assert np.abs(bounded.tau).max() > bound - 1e-3  # at the bound


@pytest.mark.parametrize("value", [0, -0.5, 1.5, float("nan"), "lots"])
def test_bad_torque_limit_factor_is_rejected(value) -> None:
    with pytest.raises(ConfigError, match=r"^wholebody\.settings\.torque_limit_factor must be"):
        WholeBodySettings.from_dict({"torque_limit_factor": value})


def test_bad_torque_limit_factor_range_is_named() -> None:
    with pytest.raises(ConfigError) as info:
        WholeBodySettings.from_dict({"torque_limit_factor": 1.5})
    message = str(info.value)
    assert message == "wholebody.settings.torque_limit_factor must be in (0, 1], got 1.5"


def test_cli_rejects_a_bad_torque_limit_factor(tmp_path, capsys) -> None:
    code = main(
        [
            "plan",
            "--config",
            "anymal_bound",
            "--whole-body",
            "--set",
            "wholebody.settings.torque_limit_factor=2",
            "--out",
            str(tmp_path / "p.npz"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wholebody.settings.torque_limit_factor must be in (0, 1]" in err[0]
    assert not (tmp_path / "p.npz").exists()
