"""Calibration of the friction chance constraints: Monte Carlo through the nonlinear dynamics.

The stochastic planner (paper §3, Assumption 1, (6b), (11b)) models, for a plan with mean states
``s`` [N+1, 9], mean forces ``v`` [N, 3 n_f] and contact positions ``p`` [N, n_f, 3]:

    x_0 = s_0                                           (Sigma_0 = 0)
    u_k = v_k + K_k (x_k - s_k)                         (policy of §3.2; swing rows of K are 0)
    theta_k,i ~ N(p_k,i, Sigma_theta_i)                 every foot, i.i.d. over feet and knots
    w_k ~ N(0, Sigma_w)                                 once per Euler step
    x_{k+1} = f(x_k, u_k, theta_k) + w_k                (5b), the nonlinear centroidal step
    mu_floor ~ N(mu, mu_sigma^2)                        one floor per sample (``mu_sigma > 0``)

and propagates only its linearization (11b). This module samples exactly that model, vectorized
over samples (``X`` [S, N+1, 9], ``U`` [S, N, 3 n_f]), and measures what the linearization
promises: the friction chance constraint (6d) as the planner states it, ``P(u_k,i violates any
face of foot i's pyramid) <= friction_risk`` for every foot i in contact at interval k (the risk of
the joint event, which the planner splits by Boole's inequality into face risks summing to at most
``risk``: ``risk / 5`` each, or the plan's ``risk_per_face``), against the sampled floor: the
plan's own mu (not backed off), or with ``mu_sigma > 0`` each sample's floor coefficient, drawn
once per sample after its rollout and constant over the horizon (the floor a robot walks on);
the rate per (knot, foot) against its allocated risk (the sum of its face risks) and per face
against the face's risk; and the linearized covariance against the sample covariance.

Plans without gains (nominal plans) are checked under the policy the stochastic planner would
use: its TV-LQR design on the plan's trajectory
(:func:`~robust_centroidal.stochastic.policy.policy_gains_for_plan`, with the weights and
terminal weight of the plan's ``uncertainty`` config section, its defaults if absent). Contact
frames are not stored in plan files; the shipped gaits plan on flat ground, so the frames are
the identity unless given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..centroidal import dynamics
from ..centroidal.dynamics import NX
from ..centroidal.problem import N_FRICTION_FACES, friction_rows
from ..config.uncertainty import UncertaintyParams
from ..errors import ConfigError, PlanFileError
from ..plans.motion import MotionPlan
from .chance import face_violations, friction_backoff_form
from .covariance import propagate_covariance
from .policy import policy_gains_for_plan

#: A face counts as violated when ``g . f_local`` exceeds this many newtons: above the QP
#: tolerance, so a deterministic force on its boundary (knot 0, where Sigma_0 = 0) is satisfied.
FORCE_TOL = 1e-6
#: Samples simulated at once (memory ~ 20 MB); the stream of random numbers depends on it.
CHUNK = 1000
#: Blocks of the state compared in the covariance check.
BLOCKS = {
    "com": dynamics.SLICE_C,
    "linear_momentum": dynamics.SLICE_L,
    "angular_momentum": dynamics.SLICE_K,
}
#: The floor of a sample when the plan models the floor's friction (``mu_sigma > 0``).
FLOOR_DEFINITION = (
    "one floor per sample: mu ~ N(plan mu, mu_sigma^2), drawn after the sample's rollout and "
    "constant over the horizon; a face is violated against that floor's pyramid"
)
#: A knot's covariance error counts as drift when it exceeds this many sampling noise floors.
DRIFT_FLOORS = 3.0
#: A stance (knot, foot) pair is at its budget when its linearized Boole bound is at least this
#: share of its allocated risk: the pairs whose rate should equal the risk, pooled by ``check``.
BUDGET_SHARE = 0.99
#: Confidence of the pooled rate's two-sided normal interval.
POOLED_CONFIDENCE = 0.95
#: How the pooled rate is defined (printed with the results).
POOLED_DEFINITION = (
    "the violation rate averaged over the stance (knot, foot) pairs at their budget (linearized "
    f"Boole bound >= {BUDGET_SHARE:.0%} of the allocated risk), {POOLED_CONFIDENCE:.0%} normal "
    "interval over the independent samples; unbiased, unlike the worst knot's rate, which is "
    "the largest of many noisy rates"
)
#: How the reported rate is defined (printed with the results).
RATE_DEFINITION = (
    "fraction of samples in which the force of a foot in contact violates ANY face of its "
    "friction pyramid at a knot (the joint event whose probability friction_risk bounds per "
    "foot and knot; the planner splits it by Boole into risk/5 per face)"
)


@dataclass(frozen=True, eq=False)
class ClosedLoopModel:
    """The plan's stochastic closed loop (module docstring), everything as arrays.

    ``s`` [N+1, 9], ``v`` [N, 3 n_f], ``K`` [N, 3 n_f, 9], ``positions`` [N, n_f, 3],
    ``orientations`` [N, n_f, 3, 3], ``active`` [N, n_f] bool, ``sigma_w`` [9, 9],
    ``sigma_theta`` [n_f, 3, 3], ``risk`` [n_f], ``face_risk`` [N, n_f, 5] (the allocation;
    ``risk / 5`` unless the plan records one), ``mu_sigma`` the std of the floor's mu.
    ``gains`` says where K comes from (``"plan"`` or ``"lqr"``).
    """

    s: np.ndarray
    v: np.ndarray
    K: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    active: np.ndarray
    mass: float
    dt: float
    gravity: np.ndarray
    mu: float
    sigma_w: np.ndarray
    sigma_theta: np.ndarray
    risk: np.ndarray
    feet: tuple[str, ...]
    gains: str
    face_risk: np.ndarray | None = None
    mu_sigma: float = 0.0

    @property
    def allocated(self) -> np.ndarray:
        """Allocated risk [N, n_f] of every (knot, foot): the sum of its face risks."""
        if self.face_risk is None:
            return np.broadcast_to(self.risk, self.active.shape)
        return self.face_risk.sum(axis=-1)

    @property
    def allocation(self) -> str:
        """``"uniform"`` (``risk / 5`` per face) or ``"plan"`` (another ``risk_per_face``)."""
        if self.face_risk is None:
            return "uniform"
        even = np.broadcast_to((self.risk / N_FRICTION_FACES)[:, None], self.face_risk.shape[1:])
        return (
            "uniform"
            if np.array_equal(self.face_risk, np.broadcast_to(even, self.face_risk.shape))
            else "plan"
        )

    @property
    def face_risks(self) -> np.ndarray:
        """Face risks [N, n_f, 5]: the plan's allocation, or ``risk / 5`` each."""
        if self.face_risk is None:
            shape = self.active.shape + (N_FRICTION_FACES,)
            return np.broadcast_to((self.risk / N_FRICTION_FACES)[:, None], shape)
        return self.face_risk

    @property
    def n_knots(self) -> int:
        return int(self.v.shape[0])

    @property
    def n_feet(self) -> int:
        return int(self.active.shape[1])


def plan_uncertainty(plan: MotionPlan) -> UncertaintyParams:
    """The noise model of a plan: its ``uncertainty`` config section (defaults if absent), with
    the arrays a stochastic plan stores (``sigma_w``, ``sigma_theta``, ``risk_per_foot``,
    ``mu_sigma``) taking precedence. Raises ConfigError for an invalid section."""
    config = plan.meta.get("config") or {}
    section = dict(config.get("uncertainty") or {}) if isinstance(config, dict) else {}
    st = plan.stochastic
    if "sigma_w" in st:
        section["sigma_w"] = np.asarray(st["sigma_w"], dtype=float)
    if "sigma_theta" in st:
        section["sigma_theta"] = np.asarray(st["sigma_theta"], dtype=float)
    if "risk_per_foot" in st:
        section["friction_risk"] = float(np.max(st["risk_per_foot"]))
    if "mu_sigma" in st:
        section["mu_sigma"] = float(st["mu_sigma"])
    return UncertaintyParams.from_dict(section)


def closed_loop_model(
    plan: MotionPlan,
    params: UncertaintyParams | None = None,
    orientations: np.ndarray | None = None,
) -> ClosedLoopModel:
    """The closed loop to sample for ``plan`` (gains from the plan, else TV-LQR, see module)."""
    params = params or plan_uncertainty(plan)
    N, n_f = plan.n_knots, len(plan.feet)
    v = np.asarray(plan.forces, dtype=float).reshape(N, 3 * n_f)
    active = np.asarray(plan.contact_active, dtype=bool)
    positions = np.asarray(plan.contact_positions, dtype=float)
    if active.shape != (N, n_f) or positions.shape != (N, n_f, 3):
        raise PlanFileError(
            f"plan arrays disagree: forces {plan.forces.shape}, contact_active {active.shape}, "
            f"contact_positions {positions.shape}"
        )
    if orientations is None:
        orientations = np.broadcast_to(np.eye(3), (N, n_f, 3, 3))
    K = plan.stochastic.get("feedback_gains")
    if K is not None:
        K = np.asarray(K, dtype=float)
        if K.shape != (N, 3 * n_f, NX):
            raise PlanFileError(f"feedback_gains must have shape {(N, 3 * n_f, NX)}, got {K.shape}")
        gains = "plan"
    else:
        K = policy_gains_for_plan(plan, params)
        gains = "lqr"
    sigma_theta = np.broadcast_to(params.sigma_theta, (n_f, 3, 3))
    if sigma_theta.shape != (n_f, 3, 3):
        raise ConfigError(f"uncertainty.sigma_theta must have {n_f} per-foot blocks")
    face_risk = plan.stochastic.get("risk_per_face")
    if face_risk is not None:
        face_risk = np.asarray(face_risk, dtype=float)
        if face_risk.shape != (N, n_f, N_FRICTION_FACES):
            raise PlanFileError(
                f"risk_per_face must have shape {(N, n_f, N_FRICTION_FACES)}, got {face_risk.shape}"
            )
    return ClosedLoopModel(
        s=np.asarray(plan.X, dtype=float),
        v=v,
        K=K,
        positions=positions,
        orientations=np.asarray(orientations, dtype=float),
        active=active,
        mass=float(plan.mass),
        dt=float(plan.dt),
        gravity=np.asarray(plan.gravity, dtype=float),
        mu=float(plan.mu),
        sigma_w=np.asarray(params.sigma_w, dtype=float),
        sigma_theta=np.array(sigma_theta, dtype=float),
        risk=np.full(n_f, params.friction_risk),
        feet=tuple(plan.feet),
        gains=gains,
        face_risk=face_risk,
        mu_sigma=float(params.mu_sigma),
    )


def _psd_factor(S: np.ndarray) -> np.ndarray:
    """``L`` [..., n, n] with ``L L' = S`` for PSD (possibly singular) matrices ``S``."""
    lam, V = np.linalg.eigh(S)
    return V * np.sqrt(np.maximum(lam, 0.0))[..., None, :]


def sample_closed_loop(
    model: ClosedLoopModel, n_samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Sampled states ``X`` [S, N+1, 9] and forces ``U`` [S, N, 3 n_f] of the closed loop.

    Per knot the draws are, in this order, the contact positions [S, n_f, 3] and the additive
    noise [S, 9]. Zero covariances give back the plan's trajectory exactly.
    """
    N, n_f, S = model.n_knots, model.n_feet, n_samples
    Lw = _psd_factor(model.sigma_w)
    Lt = _psd_factor(model.sigma_theta)  # [n_f, 3, 3]
    X = np.empty((S, N + 1, NX))
    U = np.empty((S, N, 3 * n_f))
    X[:, 0] = model.s[0]
    for k in range(N):
        x = X[:, k]
        U[:, k] = model.v[k] + (x - model.s[k]) @ model.K[k].T
        theta = model.positions[k] + np.einsum("iab,sib->sia", Lt, rng.standard_normal((S, n_f, 3)))
        w = rng.standard_normal((S, NX)) @ Lw.T
        X[:, k + 1] = dynamics.step(x, U[:, k], theta, model.mass, model.dt, model.gravity) + w
    return X, U


def linearized_covariance(model: ClosedLoopModel) -> np.ndarray:
    """Covariances [N+1, 9, 9] of (11b) along the plan's trajectory under its policy."""
    A, B, C = dynamics.jacobians(model.s[:-1], model.v, model.positions, model.mass, model.dt)
    from scipy.linalg import block_diag

    St = block_diag(*model.sigma_theta)
    return propagate_covariance(A, B, model.K, C, model.sigma_w, St)


def linearized_violation_bound(model: ClosedLoopModel, Sigma: np.ndarray) -> np.ndarray:
    """Boole bound [N, n_f] of the linearization: ``sum_j Phi(-margin_j / sd_j)`` over the faces,
    with ``sd_j`` the face's standard deviation (the back-off (12b) over its factor; with the
    floor's mu term when ``mu_sigma > 0``) and ``margin_j = -g_j R' v_i``; clipped to 1, zero for
    feet not in contact. A stochastic plan satisfying its tightened constraints has this <= its
    allocated risk at every knot."""
    from scipy.special import ndtr

    N, n_f = model.n_knots, model.n_feet
    v = model.v.reshape(N, n_f, 3)
    risk = float(model.risk[0]) if model.face_risk is None else model.face_risk
    form = friction_backoff_form(
        model.K, Sigma, model.orientations, model.active, model.mu, risk,
        forces=v, mu_sigma=model.mu_sigma,
    )  # fmt: skip
    sd = form.eta / form.factor
    rows = friction_rows(model.mu, model.orientations)  # [N, n_f, 5, 3]
    margin = -np.einsum("kijb,kib->kij", rows, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(sd > 0, ndtr(-margin / np.where(sd > 0, sd, 1.0)), margin < -FORCE_TOL)
    return np.minimum(p.sum(axis=-1), 1.0) * model.active


def clopper_pearson(k: np.ndarray, n: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Clopper-Pearson bounds (lower, upper) at level ``1 - alpha`` each, of a binomial
    proportion with ``k`` successes in ``n`` trials."""
    from scipy.special import betaincinv

    k = np.asarray(k, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(k > 0, betaincinv(k, n - k + 1, alpha), 0.0)
        hi = np.where(k < n, betaincinv(k + 1, n - k, 1.0 - alpha), 1.0)
    return lo, hi


@dataclass(eq=False)
class Calibration:
    """Result of :func:`calibrate`. Arrays: ``rate``, ``lower``, ``upper``, ``linear_bound``
    [N, n_f] (zero / NaN off contact), ``cov_linear``, ``cov_sample`` [N+1, 9, 9],
    ``cov_error``, ``cov_floor``, ``mean_shift`` [N+1, 3] per block of :data:`BLOCKS`.

    ``lower``/``upper`` are one-sided Clopper-Pearson bounds at family-wise confidence
    ``confidence`` over all stance (knot, foot) pairs (Bonferroni); the chance constraint counts
    as exceeded when some ``lower > risk``, and its allocation as exceeded when some ``lower`` is
    above the (knot, foot)'s allocated risk (``model.allocated``, <= risk). ``face_rate`` and
    ``face_lower`` [N, n_f, 5] are the same per face (Bonferroni over the stance faces), against
    the face risks ``model.face_risks``. ``cov_error`` is the relative Frobenius error
    ``||S_B - Sigma_B||_F / ||Sigma_B||_F`` of the sample block against the linearized one;
    ``cov_floor`` its expected value from sampling alone, ``sqrt((||Sigma_B||_F^2 +
    tr(Sigma_B)^2) / (S - 1)) / ||Sigma_B||_F`` (Gaussian samples). ``mean_shift`` is
    ``||mean_B - s_B|| / sqrt(tr Sigma_B)``, the nonlinear drift of the sample mean.
    ``budget_mask`` [N, n_f]: the stance pairs at their budget; ``budget_rate`` the mean of their
    rates, ``budget_se`` its standard error over the samples (a sample violates a share of them).
    """

    model: ClosedLoopModel
    n_samples: int
    seed: int
    confidence: float
    rate: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    linear_bound: np.ndarray
    cov_linear: np.ndarray
    cov_sample: np.ndarray
    cov_error: np.ndarray
    cov_floor: np.ndarray
    mean_shift: np.ndarray
    face_rate: np.ndarray
    face_lower: np.ndarray
    budget_mask: np.ndarray | None = None
    budget_rate: float = math.nan
    budget_se: float = math.nan

    @property
    def budget_pairs(self) -> int:
        """Stance (knot, foot) pairs at their budget (:data:`BUDGET_SHARE`)."""
        return 0 if self.budget_mask is None else int(self.budget_mask.sum())

    def budget_summary(self) -> dict[str, Any]:
        """The pooled rate of the pairs at their budget against their mean linearized bound
        and allocated risk (:data:`POOLED_DEFINITION`); rate None where no pair is."""
        n = self.budget_pairs
        if n == 0:
            return {"pairs": 0, "rate": None, "definition": POOLED_DEFINITION}
        from scipy.special import ndtri

        mask = self.budget_mask
        half = float(ndtri(0.5 + POOLED_CONFIDENCE / 2)) * self.budget_se
        return {
            "pairs": n,
            "rate": self.budget_rate,
            "interval": [self.budget_rate - half, self.budget_rate + half],
            "linear_bound": float(self.linear_bound[mask].mean()),
            "allocated": float(np.broadcast_to(self.model.allocated, mask.shape)[mask].mean()),
            "definition": POOLED_DEFINITION,
        }

    @property
    def exceeded(self) -> np.ndarray:
        """[n_f] bool: some knot's rate exceeds the foot's risk beyond Monte Carlo error."""
        return np.any((self.lower > self.model.risk) & self.model.active, axis=0)

    @property
    def exceeded_allocation(self) -> np.ndarray:
        """[n_f] bool: some knot's rate exceeds its allocated risk beyond Monte Carlo error."""
        return np.any((self.lower > self.model.allocated) & self.model.active, axis=0)

    @property
    def faces_exceeding(self) -> np.ndarray:
        """[n_f] int: stance faces whose rate exceeds the face's risk beyond Monte Carlo error."""
        over = (self.face_lower > self.model.face_risks) & self.model.active[..., None]
        return over.sum(axis=(0, 2))

    def summary(self) -> str:
        """One line: samples, seed, the worst foot's rate and bounds against its risk."""
        feet = [f for f in self.foot_summaries() if f["stance_knots"]]
        head = f"{self.n_samples} samples, seed {self.seed}, {self.model.gains} gains"
        if not feet:
            return f"{head}: no stance knot"
        w = max(feet, key=lambda f: f["worst_rate"])
        verdict = "EXCEEDS the risk" if self.exceeded.any() else "within the risk"
        return (
            f"{head}: worst rate {w['worst_rate']:.3f} [{w['worst_lower']:.3f}, "
            f"{w['worst_upper']:.3f}] ({w['name']}, knot {w['worst_knot']}) against risk "
            f"{w['risk']:g}: {verdict}"
        )

    def __repr__(self) -> str:
        return f"Calibration({self.summary()})"

    def foot_summaries(self) -> list[dict[str, Any]]:
        m, out = self.model, []
        for i, name in enumerate(m.feet):
            stance = np.flatnonzero(m.active[:, i])
            if stance.size == 0:
                out.append({"name": name, "risk": float(m.risk[i]), "stance_knots": 0})
                continue
            k = int(stance[np.argmax(self.rate[stance, i])])
            out.append(
                {
                    "name": name,
                    "risk": float(m.risk[i]),
                    "stance_knots": int(stance.size),
                    "worst_rate": float(self.rate[k, i]),
                    "worst_knot": k,
                    "worst_time": k * m.dt,
                    "worst_lower": float(self.lower[k, i]),
                    "worst_upper": float(self.upper[k, i]),
                    "mean_rate": float(self.rate[stance, i].mean()),
                    "linear_bound_worst": float(self.linear_bound[stance, i].max()),
                    "knots_above_risk": int(np.sum(self.rate[stance, i] > m.risk[i])),
                    "knots_exceeding": int(np.sum(self.lower[stance, i] > m.risk[i])),
                    "exceeded": bool(self.exceeded[i]),
                    "allocated_at_worst": float(m.allocated[k, i]),
                    "worst_rate_to_allocated": float(
                        np.max(self.rate[stance, i] / m.allocated[stance, i])
                    ),
                    "knots_exceeding_allocated": int(
                        np.sum(self.lower[stance, i] > m.allocated[stance, i])
                    ),
                    "faces_exceeding": int(self.faces_exceeding[i]),
                }
            )
        return out

    def block_summaries(self) -> dict[str, dict[str, Any]]:
        out = {}
        for b, name in enumerate(BLOCKS):
            err, floor = self.cov_error[:, b], self.cov_floor[:, b]
            ok = np.isfinite(err)
            if not ok.any():
                out[name] = {"max_error": None}
                continue
            kmax = int(np.nanargmax(err))
            drift = np.flatnonzero(ok & (err > DRIFT_FLOORS * floor))
            out[name] = {
                "max_error": float(err[kmax]),
                "max_error_knot": kmax,
                "max_error_floor": float(floor[kmax]),
                "final_error": float(err[-1]),
                "final_floor": float(floor[-1]),
                "drift_onset_knot": int(drift[0]) if drift.size else None,
                "drift_knots": int(drift.size),
                "max_mean_shift": float(np.nanmax(self.mean_shift[:, b])),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (NaN -> None), per-knot series included."""
        m = self.model
        per_knot = {
            "rate": {f: _clean(self.rate[:, i]) for i, f in enumerate(m.feet)},
            "linear_bound": {f: _clean(self.linear_bound[:, i]) for i, f in enumerate(m.feet)},
            "allocated": {
                f: _clean(m.allocated[:, i] * m.active[:, i]) for i, f in enumerate(m.feet)
            },
            "cov_error": {b: _clean(self.cov_error[:, j]) for j, b in enumerate(BLOCKS)},
            "cov_floor": {b: _clean(self.cov_floor[:, j]) for j, b in enumerate(BLOCKS)},
        }
        return _json_safe(
            {
                "samples": self.n_samples,
                "seed": self.seed,
                "gains": m.gains,
                "risk": float(np.max(m.risk)),
                "mu": m.mu,
                "mu_sigma": m.mu_sigma,
                "floor": FLOOR_DEFINITION if m.mu_sigma > 0 else "the plan's mu",
                "allocation": m.allocation,
                "rate_definition": RATE_DEFINITION,
                "confidence": self.confidence,
                "bound": "one-sided Clopper-Pearson, Bonferroni over the stance (knot, foot) pairs",
                "exceeded": bool(self.exceeded.any()),
                "exceeded_allocation": bool(self.exceeded_allocation.any()),
                "feet": self.foot_summaries(),
                "at_budget": self.budget_summary(),
                "covariance": {
                    "error": "relative Frobenius error of the sample block vs the linearized (11b)",
                    "blocks": self.block_summaries(),
                },
                "dt": m.dt,
                "per_knot": per_knot,
            }
        )


def _clean(a: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(x) else float(x) for x in np.asarray(a, dtype=float)]


def _json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _block_stats(
    Sigma: np.ndarray, Shat: np.ndarray, mean_dev: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_k = Sigma.shape[0]
    err, floor, shift = (np.full((n_k, len(BLOCKS)), np.nan) for _ in range(3))
    for b, sl in enumerate(BLOCKS.values()):
        L, E = Sigma[:, sl, sl], Shat[:, sl, sl]
        norm = np.linalg.norm(L, axis=(1, 2))
        tr = np.trace(L, axis1=1, axis2=2)
        ok = norm > 1e-300
        safe = np.where(ok, norm, 1.0)
        err[ok, b] = (np.linalg.norm(E - L, axis=(1, 2)) / safe)[ok]
        floor[ok, b] = (np.sqrt((norm**2 + tr**2) / (n - 1)) / safe)[ok]
        shift[ok, b] = (np.linalg.norm(mean_dev[:, sl], axis=1) / np.sqrt(np.where(ok, tr, 1)))[ok]
    return err, floor, shift


def _sample_moments(
    model: ClosedLoopModel,
    n_samples: int,
    rng: np.random.Generator,
    progress: Callable[[int], None] | None,
    pooled: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Violation counts per (knot, foot) [N, n_f] and per face [N, n_f, 5], the first two
    moments [N+1, 9], [N+1, 9, 9] of the state deviations, and the first two moments [2] of the
    share of the ``pooled`` pairs [N, n_f] a sample violates, over ``n_samples`` samples in
    chunks of :data:`CHUNK`. A sample's floor (``mu_sigma > 0``) is drawn after its chunk's
    rollouts, so that the rollouts are those of the same seed without mu uncertainty."""
    N, n_f = model.n_knots, model.n_feet
    counts = np.zeros((N, n_f))
    face_counts = np.zeros((N, n_f, N_FRICTION_FACES))
    s1 = np.zeros((N + 1, NX))
    s2 = np.zeros((N + 1, NX, NX))
    on = model.active[..., None]
    share = np.zeros(2)
    n_pooled = 0 if pooled is None else int(pooled.sum())
    done = 0
    while done < n_samples:
        n = min(CHUNK, n_samples - done)
        X, U = sample_closed_loop(model, n, rng)
        floor = None
        if model.mu_sigma > 0.0:
            floor = model.mu + model.mu_sigma * rng.standard_normal(n)
        forces = U.reshape(n, N, n_f, 3)
        bad = face_violations(forces, model.orientations, model.mu, FORCE_TOL, floor) & on
        joint = bad.any(axis=-1)  # [n, N, n_f]
        counts += joint.sum(axis=0)
        face_counts += bad.sum(axis=0)
        if n_pooled:
            frac = joint[:, pooled].sum(axis=1) / n_pooled
            share += frac.sum(), (frac**2).sum()
        D = X - model.s
        s1 += D.sum(axis=0)
        s2 += np.einsum("ski,skj->kij", D, D)
        done += n
        if progress is not None:
            progress(done)
    return counts, face_counts, s1, s2, share


def calibrate(
    model: ClosedLoopModel,
    n_samples: int = 4000,
    seed: int = 0,
    confidence: float = 0.95,
    progress: Callable[[int], None] | None = None,
) -> Calibration:
    """Monte Carlo calibration of the friction chance constraints of ``model``.

    Samples run in chunks of :data:`CHUNK`; ``progress(samples_done)`` is called after each.
    A face counts as violated when ``g R' f`` exceeds :data:`FORCE_TOL` (against each sample's
    floor, see :func:`~robust_centroidal.stochastic.chance.face_violations`); the sample
    covariance is accumulated about the plan's trajectory.
    """
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 2:
        raise ConfigError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    rng = np.random.default_rng(seed)
    Sigma = linearized_covariance(model)
    bound = linearized_violation_bound(model, Sigma)
    act = model.active
    at_budget = act & (bound >= BUDGET_SHARE * model.allocated)
    counts, face_counts, s1, s2, share = _sample_moments(model, n_samples, rng, progress, at_budget)
    S = n_samples
    mean_dev = s1 / S
    Shat = (s2 - S * mean_dev[:, :, None] * mean_dev[:, None, :]) / (S - 1)
    budget_rate = budget_se = math.nan
    if at_budget.any():
        budget_rate = float(share[0] / S)
        variance = max(share[1] - S * budget_rate**2, 0.0) / (S - 1)  # of a sample's share
        budget_se = math.sqrt(variance / S)
    n_tests = max(int(model.active.sum()), 1)
    lo, hi = clopper_pearson(counts, S, (1.0 - confidence) / n_tests)
    face_lo, _ = clopper_pearson(face_counts, S, (1.0 - confidence) / (N_FRICTION_FACES * n_tests))
    err, floor, shift = _block_stats(Sigma, Shat, mean_dev, S)
    return Calibration(
        model=model,
        n_samples=S,
        seed=seed,
        confidence=confidence,
        rate=counts / S,
        lower=np.where(act, lo, 0.0),
        upper=np.where(act, hi, 0.0),
        linear_bound=bound,
        cov_linear=Sigma,
        cov_sample=Shat,
        cov_error=err,
        cov_floor=floor,
        mean_shift=shift,
        face_rate=face_counts / S,
        face_lower=np.where(act[..., None], face_lo, 0.0),
        budget_mask=at_budget,
        budget_rate=budget_rate,
        budget_se=budget_se,
    )


def format_calibration(cal: Calibration) -> str:
    """Plain-text report of a calibration: the rate per foot, the covariance drift, a verdict."""
    m = cal.model
    gains = "the plan's gains" if m.gains == "plan" else "TV-LQR gains (the plan has none)"
    n_tests = int(m.active.sum())
    floor = (
        f"the sampled floor (mu ~ N({m.mu:g}, {m.mu_sigma:g}^2), one per sample)"
        if m.mu_sigma > 0
        else f"mu {m.mu:g} not backed off"
    )
    allocation = "uniform, risk/5 per face" if m.allocation == "uniform" else "the plan's own"
    lines = [
        f"{cal.n_samples} samples (seed {cal.seed}) of the plan's noise model (sigma_w per Euler "
        "step, sigma_theta per contact and knot) through the nonlinear dynamics (5b) under "
        f"u = v + K (x - s), {gains}",
        "rate: P(a foot in contact violates ANY face of its friction pyramid at a knot), "
        f"against {floor}; risk {float(np.max(m.risk)):g} per foot and knot, allocated over the "
        f"faces: {allocation} (alloc: the worst knot's sum of face risks)",
        f"bounds: one-sided Clopper-Pearson, {cal.confidence:.0%} family-wise over {n_tests} "
        "stance (knot, foot) pairs (Bonferroni); linear: Boole bound of the linearization",
        f"{'foot':<10} {'worst':>7} {'[lower,':>8} {'upper]':>7} {'knot':>5} {'t [s]':>6} "
        f"{'mean':>7} {'>risk':>8} {'linear':>7} {'alloc':>7} {'>alloc':>6} {'faces>':>6}",
    ]
    for f in cal.foot_summaries():
        if not f["stance_knots"]:
            lines.append(f"{f['name']:<10} never in contact")
            continue
        lines.append(
            f"{f['name']:<10} {f['worst_rate']:7.4f} {f['worst_lower']:8.4f} "
            f"{f['worst_upper']:7.4f} {f['worst_knot']:5d} {f['worst_time']:6.2f} "
            f"{f['mean_rate']:7.4f} {f['knots_above_risk']:>4d}/{f['stance_knots']:<3d} "
            f"{f['linear_bound_worst']:7.4f} {f['allocated_at_worst']:7.4f} "
            f"{f['knots_exceeding_allocated']:6d} {f['faces_exceeding']:6d}"
        )
    b = cal.budget_summary()
    if b["pairs"]:
        lo, hi = b["interval"]
        lines.append(
            f"pooled over the {b['pairs']} stance pairs at their budget (linear bound >= "
            f"{BUDGET_SHARE:.0%} of the allocated risk): rate {b['rate']:.4f} [{lo:.4f}, "
            f"{hi:.4f}] ({POOLED_CONFIDENCE:.0%}, over the samples) against linear "
            f"{b['linear_bound']:.4f}, allocated {b['allocated']:.4f}; the worst knot's rate is "
            "the largest of many"
        )
    else:
        lines.append(
            f"no stance pair at its budget (linear bound >= {BUDGET_SHARE:.0%} of its risk)"
        )
    lines += [
        "covariance, linearized (11b) vs sample: relative Frobenius error per block "
        f"(floor: its expected value from {cal.n_samples} samples alone)",
        f"{'block':<17} {'max err':>8} {'knot':>5} {'floor':>6} {'final':>7} {'floor':>6} "
        f"{'mean shift':>10}  drift (> {DRIFT_FLOORS:g} floors)",
    ]
    for name, b in cal.block_summaries().items():
        if b["max_error"] is None:
            lines.append(f"{name:<17} no covariance")
            continue
        onset = b["drift_onset_knot"]
        drift = "none" if onset is None else f"{b['drift_knots']} knots from knot {onset}"
        lines.append(
            f"{name:<17} {b['max_error']:8.4f} {b['max_error_knot']:5d} "
            f"{b['max_error_floor']:6.4f} {b['final_error']:7.4f} {b['final_floor']:6.4f} "
            f"{b['max_mean_shift']:10.4f}  {drift}"
        )
    bad = [f for f, e in zip(m.feet, cal.exceeded, strict=True) if e]
    if bad:
        lines.append(
            f"EXCEEDED: the rate exceeds the risk beyond Monte Carlo error for {', '.join(bad)}"
        )
    else:
        lines.append("OK: no rate exceeds the risk beyond Monte Carlo error")
    over = [f for f, e in zip(m.feet, cal.exceeded_allocation, strict=True) if e]
    if over:
        lines.append(f"note: a rate exceeds its allocated risk for {', '.join(over)}")
    return "\n".join(lines)


def plot_calibration(cal: Calibration, path: Any) -> Any:
    """Violation rate per knot of every foot against its risk (with the Monte Carlo bounds and
    the linearized Boole bound), and the covariance error per block against its noise floor."""
    from ..plans.plot import pyplot, save_figure

    plt = pyplot()
    m = cal.model
    tk = np.arange(m.n_knots) * m.dt
    tx = np.arange(m.n_knots + 1) * m.dt
    rows = m.n_feet + 1
    fig, axes = plt.subplots(rows, 1, figsize=(9, 1.9 * rows + 0.6), sharex=True)
    for i, ax in enumerate(axes[:-1]):
        on = m.active[:, i]
        rate = np.where(on, cal.rate[:, i], np.nan)
        ax.fill_between(
            tk,
            np.where(on, cal.lower[:, i], np.nan),
            np.where(on, cal.upper[:, i], np.nan),
            color="C0",
            alpha=0.25,
            lw=0,
            label=f"{cal.confidence:.0%} bounds (family-wise)",
        )
        ax.plot(tk, rate, color="C0", lw=1.2, label="sampled rate")
        bound = np.where(on, cal.linear_bound[:, i], np.nan)
        ax.plot(tk, bound, color="C2", lw=0.9, ls=":", label="linearized Boole bound")
        ax.axhline(m.risk[i], color="C3", ls="--", lw=0.9, label=f"risk {m.risk[i]:g}")
        ax.set_ylabel(f"{m.feet[i]}\nP(violation)")
        ax.set_ylim(bottom=0.0)
        if i == 0:
            ax.legend(loc="upper left", ncol=4, fontsize=7)
    ax = axes[-1]
    for b, name in enumerate(BLOCKS):
        (line,) = ax.semilogy(tx, cal.cov_error[:, b], lw=1.1, label=f"{name}")
        ax.semilogy(tx, cal.cov_floor[:, b], lw=0.8, ls="--", color=line.get_color())
    ax.set_ylabel("rel. covariance\nerror (--: noise)")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper left", ncol=3, fontsize=7)
    fig.suptitle(
        f"{cal.n_samples} samples through (5b), gains: {m.gains}; rate = any face of the "
        f"pyramid violated (mu {m.mu:g})",
        fontsize=9,
    )
    fig.tight_layout()
    return save_figure(fig, path)


__all__ = [
    "BLOCKS",
    "CHUNK",
    "FORCE_TOL",
    "RATE_DEFINITION",
    "Calibration",
    "ClosedLoopModel",
    "calibrate",
    "clopper_pearson",
    "closed_loop_model",
    "format_calibration",
    "linearized_covariance",
    "linearized_violation_bound",
    "plan_uncertainty",
    "plot_calibration",
    "sample_closed_loop",
]
