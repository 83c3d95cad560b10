"""Noise model and chance-constraint settings of the stochastic problem (config ``uncertainty``).

Units of the noise: ``sigma_w`` is the covariance of the additive noise ``w_k`` added to
``x_{k+1}`` once PER EULER STEP (so it is in m^2, (kg m/s)^2, (kg m^2/s)^2 per knot, and changing
``dt`` changes the noise per second). ``sigma_theta`` is the covariance of each contact position
in m^2, drawn independently at every knot.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..centroidal.dynamics import NX
from ..errors import ConfigError
from ..validation import Choice, Integer, Number, Section, setting

#: Paper §4 additive-noise standard deviations (trot), per state component (c, l, kappa).
PAPER_SIGMA_W_TROT_STD = (0.85, 0.4, 0.01, 0.75, 0.4, 0.01, 0.85, 0.4, 0.01)
#: Paper §4 additive-noise standard deviations (bound).
PAPER_SIGMA_W_BOUND_STD = (0.75, 0.4, 0.01, 0.85, 0.4, 0.01, 0.75, 0.4, 0.01)
#: Paper §4 contact-position standard deviation per axis, in m.
PAPER_SIGMA_THETA_STD = (0.4, 0.4, 0.4)

#: Default LQR state weights (c, l, kappa) and force weight of the pre-stabilizing feedback.
DEFAULT_LQR_Q = (1e3, 1e3, 1e3, 1e1, 1e1, 1e1, 1e1, 1e1, 1e1)
DEFAULT_LQR_R = (1e-2,)

BACKOFF_GRADIENTS = ("exact", "frozen")
#: how the exact back-off gradient enters the QPs: added to the cost by an adjoint product
#: (the frozen QP's size and sparsity) or carried by lifted covariance variables (reference)
EXACT_METHODS = ("adjoint", "lifted")
#: terminal weight of the feedback LQR: ``Q`` itself, or the stationary Riccati solution of the
#: final knot's dynamics (the feedback that holds the final stance indefinitely)
LQR_TERMINALS = ("stage", "stationary")
#: how the risk of a (knot, foot) friction chance constraint is split over its faces: equally
#: (Boole, the paper's 9-10) or chosen inside the SCP (the paper's Remark 1)
RISK_ALLOCATIONS = ("uniform", "optimized")

#: The value of ``mu_sigma`` for the paper's planning/floor mismatch, by a rule fixed before any
#: trial: the paper plans with mu 0.5 and runs on a floor of 0.4, so the floor is taken two
#: standard deviations below the plan's mu, ``(0.5 - 0.4) / 2`` (the per-face quantile of the
#: paper's risk, ``Phi^-1(1 - 0.1 / 5) = 2.05``, is close to 2).
MU_SIGMA_PAPER_FLOOR = 0.05


def _check_psd(name: str, S: np.ndarray) -> None:
    """Raise unless every matrix of ``S`` [..., n, n] is finite, symmetric and PSD."""
    if not np.all(np.isfinite(S)):
        raise ConfigError(f"{name} must be finite")
    scale = max(float(np.max(np.abs(S))), np.finfo(float).tiny)
    asym = float(np.max(np.abs(S - np.swapaxes(S, -1, -2))))
    if asym > 1e-12 * scale:
        raise ConfigError(f"{name} must be symmetric, got an asymmetry of {asym:.3g}")
    lam = float(np.min(np.linalg.eigvalsh(S)))
    if lam < -1e-12 * scale:
        raise ConfigError(f"{name} must be positive semi-definite, got an eigenvalue {lam:.3g}")


@dataclass(frozen=True)
class Covariance:
    """Rule: a covariance from ``n`` std devs, an [n, n] matrix or (``stack``) [m, n, n]; the
    result is a read-only array."""

    n: int
    stack: bool = False

    def __call__(self, name: str, value: Any) -> np.ndarray:
        n = self.n
        try:
            S = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{name} must be numeric, got {value!r}") from exc
        if S.shape == (n,):
            if not np.all(np.isfinite(S)) or np.any(S < 0):
                raise ConfigError(
                    f"{name} standard deviations must be finite and >= 0, got {S.tolist()}"
                )
            S = np.diag(S**2)
        elif not (S.shape == (n, n) or (self.stack and S.ndim == 3 and S.shape[1:] == (n, n))):
            shapes = f"{n} std devs or a {n}x{n} matrix" + (
                f" or [n_f, {n}, {n}]" if self.stack else ""
            )
            raise ConfigError(f"{name} must be {shapes}, got shape {S.shape}")
        _check_psd(name, S)
        S.setflags(write=False)
        return S


@dataclass(frozen=True)
class Weights:
    """Rule: a diagonal weight of one of ``sizes`` entries, each finite and >= 0 (``> 0`` if
    ``positive``); the result is a read-only array."""

    sizes: tuple[int, ...]
    positive: bool = False

    def __call__(self, name: str, value: Any) -> np.ndarray:
        w = np.atleast_1d(np.array(value, dtype=float))
        if w.ndim != 1 or w.shape[0] not in self.sizes:
            sizes = " or ".join(map(str, self.sizes))
            raise ConfigError(f"{name} must have {sizes} entries, got {value!r}")
        bad = (w <= 0) if self.positive else (w < 0)
        if not np.all(np.isfinite(w)) or np.any(bad):
            rng = "> 0" if self.positive else ">= 0"
            raise ConfigError(f"{name} entries must be finite and {rng}, got {w.tolist()}")
        w.setflags(write=False)
        return w


_RISK = Number(0.0, 0.5, lo_open=True, hi_open=True)


@dataclass(frozen=True, eq=False)
class UncertaintyParams(Section):
    """Noise model and chance-constraint settings (config section ``uncertainty``).

    Attributes:
        sigma_w: [9, 9] covariance of the additive noise ``w_k`` on ``x_{k+1}`` PER EULER STEP
            (state order c, l, kappa). Given as 9 standard deviations it means ``diag(std**2)``.
            The default is the paper's trot value (§4) taken literally per step; it is far larger
            than a per-step covariance of a 2.5 kg robot plausibly is (see :meth:`scaled`;
            the shipped configs give per-step values).
        sigma_theta: [3, 3] contact-position covariance in m^2, the same for every foot, or
            [n_f, 3, 3] per foot (3 std devs also accepted); i.i.d. over knots.
        friction_risk: allowed probability (in (0, 0.5)) that the friction pyramid of one foot
            at one knot is violated (joint over its 5 faces, split by Boole's inequality (9-10)).
            Paper: 0.1.
        reachability_risk: the same for the CoM-to-foot box of one foot at one knot (6 faces).
        mu_sigma: standard deviation of the floor's friction coefficient about the plan's
            ``constraints.mu`` (one floor, constant over the motion; independent of the other
            noise). 0 (default): the paper's model, mu known. The value for the paper's floor
            of 0.4 under a plan of 0.5 is :data:`MU_SIGMA_PAPER_FLOOR` = 0.05 (rule: the floor
            two standard deviations below the plan's mu); the shipped configs are the paper's
            and keep 0, so their plans are unchanged. It widens the variance of the four
            lateral faces of every pyramid (:mod:`~robust_centroidal.stochastic.chance`).
        risk_allocation: how ``friction_risk`` is split over the 5 faces of a (knot, foot)
            pyramid. ``"uniform"`` (default): ``risk / 5`` each (Boole, 9-10). ``"optimized"``:
            the faces' risks are decision variables of the SCP, summing to at most
            ``friction_risk`` (the same guarantee, less back-off where a face is far from
            active; :mod:`~robust_centroidal.stochastic.allocation`). The reachability boxes
            and the receding-horizon MPC keep the uniform split.
        lqr_q: 9 non-negative diagonal weights of the state in the feedback LQR.
        lqr_r: positive diagonal weight of the force components: 1 value for all, or 3 for
            (x, y, z) repeated over the feet.
        backoff_gradient: ``"exact"`` linearizes every back-off exactly in the trajectory
            (16e-16f, 17-18); ``"frozen"`` keeps the back-offs constant within an SCP
            iteration. Both first take a few frozen iterations while the gains settle; then
            ``"exact"`` finishes with exact gradients, so its result is a KKT point of
            Problem 3, and ``"frozen"`` at the fixed point of frozen back-offs.
        exact_method: how ``exact`` gradients enter the QPs. ``"adjoint"`` (default): the QP of
            frozen back-offs plus the back-offs' gradient in its cost, weighted by the previous
            QP's multipliers and computed by one adjoint sweep (18 transposed); converged when
            the multipliers repeat, which makes its KKT conditions those of ``"lifted"``: the
            covariance perturbation as 45 QP variables per knot with its own linear recursion
            (a QP about ten times as costly to solve; the reference).
        lqr_terminal: terminal weight of the LQR. ``"stage"``: ``Q``, so the gains fade out
            towards the end of the horizon (less future to protect) and with them the force
            back-offs; ``"stationary"``: the stationary Riccati solution of the final stance
            held at rest (:func:`~.covariance.final_stance_weight`), the policy that keeps
            holding the final stance after the plan ends, so the gains stay at full strength to
            the end (default; the back-offs then also guard the final deceleration, where the
            plans load their friction cones most).
        gain_updates: the LQR gains are recomputed at the linearization of each of the first
            ``gain_updates`` accepted SCP iterates and then held: the policy ``u = v + K (x - s)``
            the plan reports is the one its covariance and back-offs were computed with, and
            the SCP then converges on a fixed problem instead of chasing moving gains.
    """

    section = "uncertainty"

    sigma_w: np.ndarray = setting(PAPER_SIGMA_W_TROT_STD, Covariance(NX))
    sigma_theta: np.ndarray = setting(PAPER_SIGMA_THETA_STD, Covariance(3, stack=True))
    friction_risk: float = setting(0.1, _RISK)
    reachability_risk: float = setting(0.1, _RISK)
    mu_sigma: float = setting(0.0, Number(0.0, 1.0))
    risk_allocation: str = setting("uniform", Choice(RISK_ALLOCATIONS))
    lqr_q: np.ndarray = setting(DEFAULT_LQR_Q, Weights((NX,)))
    lqr_r: np.ndarray = setting(DEFAULT_LQR_R, Weights((1, 3), positive=True))
    backoff_gradient: str = setting("exact", Choice(BACKOFF_GRADIENTS))
    exact_method: str = setting("adjoint", Choice(EXACT_METHODS))
    lqr_terminal: str = setting("stationary", Choice(LQR_TERMINALS))
    gain_updates: int = setting(3, Integer(0, 1000))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python mapping that :meth:`from_dict` reads back to equal parameters."""
        return {
            "sigma_w": self.sigma_w.tolist(),
            "sigma_theta": self.sigma_theta.tolist(),
            "friction_risk": self.friction_risk,
            "reachability_risk": self.reachability_risk,
            "mu_sigma": self.mu_sigma,
            "risk_allocation": self.risk_allocation,
            "lqr_q": self.lqr_q.tolist(),
            "lqr_r": self.lqr_r.tolist(),
            "backoff_gradient": self.backoff_gradient,
            "exact_method": self.exact_method,
            "lqr_terminal": self.lqr_terminal,
            "gain_updates": self.gain_updates,
        }

    def scaled(self, factor_w: float, factor_theta: float) -> UncertaintyParams:
        """Copy with ``sigma_w`` times ``factor_w`` and ``sigma_theta`` times ``factor_theta``.

        The factors multiply COVARIANCES (std devs scale by their square roots). E.g. reading
        the paper's ``sigma_w`` as a per-second intensity, ``scaled(dt, ...)`` gives per-step units.
        """
        for name, f in (("factor_w", factor_w), ("factor_theta", factor_theta)):
            if not (np.isfinite(f) and f >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {f}")
        return replace(
            self, sigma_w=self.sigma_w * factor_w, sigma_theta=self.sigma_theta * factor_theta
        )

    def sigma_theta_stacked(self, n_f: int) -> np.ndarray:
        """Block-diagonal contact-position covariance [3 n_f, 3 n_f] (feet ordered as in u)."""
        blocks = self.sigma_theta
        if blocks.ndim == 2:
            blocks = np.broadcast_to(blocks, (n_f, 3, 3))
        elif blocks.shape[0] != n_f:
            raise ConfigError(
                f"uncertainty.sigma_theta has {blocks.shape[0]} per-foot blocks, the robot has "
                f"{n_f} feet"
            )
        from scipy.linalg import block_diag  # scipy.linalg is slow to import: not at startup

        return block_diag(*blocks)

    def lqr_weights(self, n_f: int) -> tuple[np.ndarray, np.ndarray]:
        """State and force weights ``Q`` [9, 9], ``R`` [3 n_f, 3 n_f] of :func:`lqr_gains`."""
        r = np.broadcast_to(self.lqr_r, (3,))
        return np.diag(self.lqr_q), np.diag(np.tile(r, n_f))
