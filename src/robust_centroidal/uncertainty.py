"""Noise model, pre-stabilizing feedback and linearized covariance propagation (paper §3.2).

The stochastic centroidal dynamics (6b) are linearized about the current mean trajectory
``(X, U)`` (states [N+1, 9], forces [N, 3 n_f]) with the Jacobians ``A, B, C`` of
:func:`robust_centroidal.dynamics.jacobians`. Under the feedback policy
``u_k = v_k + K_k (x_k - s_k)`` the state covariance evolves as (11b)

    Sigma_0 = 0,   Sigma_{k+1} = Acl_k Sigma_k Acl_k^T + C_k Sigma_theta C_k^T + Sigma_w,

with ``Acl_k = A_k + B_k K_k``. The back-offs of the chance constraints (12) depend on ``Sigma_k``,
which depends on the trajectory through ``A, B, C``; :func:`covariance_tangent` gives the exact
linear recursion of that dependence (18), with the gains held fixed:

    dsigma_{k+1} = T_k dsigma_k + D_k [dc_k; df_k],   dsigma_0 = 0,

in the symmetric-vector coordinates of :func:`symvec` (45 numbers per 9x9 covariance).

Units of the noise: ``sigma_w`` is the covariance of the additive noise ``w_k`` added to
``x_{k+1}`` once PER EULER STEP (so it is in m^2, (kg m/s)^2, (kg m^2/s)^2 per knot, and changing
``dt`` changes the noise per second). ``sigma_theta`` is the covariance of each contact position
in m^2, drawn independently at every knot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .dynamics import NX, SLICE_C, SLICE_K
from .errors import ConfigError

NSYM = NX * (NX + 1) // 2  #: length of the symmetric vector of a 9x9 matrix (45)

_IU = np.triu_indices(NX)  # row-major upper triangle: (0,0), (0,1), ..., (0,8), (1,1), ...
_SYM_INDEX = np.empty((NX, NX), dtype=np.intp)
_SYM_INDEX[_IU] = np.arange(NSYM)
_SYM_INDEX[_IU[1], _IU[0]] = np.arange(NSYM)
_OFFDIAG = _IU[0] != _IU[1]
# Flat indices (into a row-major 9x9) of entry (i, j) = _IU and its transpose (j, i).
_FLAT_UP = _IU[0] * NX + _IU[1]
_FLAT_LOW = _IU[1] * NX + _IU[0]
# Gathers of the congruence operator: T[r, c] = A[i_r, a_c] A[j_r, b_c] + A[i_r, b_c] A[j_r, a_c]
# (second term only off the diagonal, pointed at a padded zero entry otherwise).
_CONG_IA = _IU[0][:, None] * NX + _IU[0][None, :]
_CONG_JB = _IU[1][:, None] * NX + _IU[1][None, :]
_CONG_IB = np.where(_OFFDIAG[None, :], _IU[0][:, None] * NX + _IU[1][None, :], NX * NX)
_CONG_JA = _IU[1][:, None] * NX + _IU[0][None, :]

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
#: terminal weight of the feedback LQR: ``Q`` itself, or the stationary Riccati solution of the
#: final knot's dynamics (the feedback that holds the final stance indefinitely)
LQR_TERMINALS = ("stage", "stationary")


# --------------------------------------------------------------------------------------------
# symmetric-vector helpers
# --------------------------------------------------------------------------------------------


def symvec(S: np.ndarray) -> np.ndarray:
    """Upper triangles [..., 45] of symmetric matrices [..., 9, 9], row-major.

    Entry order: (0,0), (0,1), ..., (0,8), (1,1), (1,2), ..., (8,8) (``np.triu_indices(9)``).
    """
    S = np.asarray(S)
    return S[..., _IU[0], _IU[1]]


def unsymvec(v: np.ndarray) -> np.ndarray:
    """Symmetric matrices [..., 9, 9] from their symmetric vectors [..., 45] (inverse of symvec)."""
    v = np.asarray(v)
    return v[..., _SYM_INDEX]


def symvec_grad(G: np.ndarray) -> np.ndarray:
    """Gradient [..., 45] wrt ``symvec(Sigma)`` of a function whose gradient wrt Sigma is G.

    ``G`` [..., 9, 9] holds ``d phi / d Sigma_ab`` with all 81 entries treated as independent.
    An off-diagonal symvec entry stands for both ``Sigma_ab`` and ``Sigma_ba``, so its gradient
    is ``G_ab + G_ba``; a diagonal one is ``G_aa``. Then ``d phi = grad . symvec(dSigma)`` for
    every symmetric perturbation ``dSigma``.
    """
    G = np.asarray(G)
    out = G[..., _IU[0], _IU[1]].copy()
    out[..., _OFFDIAG] += G[..., _IU[1][_OFFDIAG], _IU[0][_OFFDIAG]]
    return out


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------


def _fail(name: str, msg: str) -> ConfigError:
    return ConfigError(f"uncertainty.{name} {msg}")


def _check_psd(name: str, S: np.ndarray) -> None:
    """Raise unless every matrix of ``S`` [..., n, n] is finite, symmetric and PSD."""
    if not np.all(np.isfinite(S)):
        raise _fail(name, "must be finite")
    scale = max(float(np.max(np.abs(S))), np.finfo(float).tiny)
    asym = float(np.max(np.abs(S - np.swapaxes(S, -1, -2))))
    if asym > 1e-12 * scale:
        raise _fail(name, f"must be symmetric, got an asymmetry of {asym:.3g}")
    lam = float(np.min(np.linalg.eigvalsh(S)))
    if lam < -1e-12 * scale:
        raise _fail(name, f"must be positive semi-definite, got an eigenvalue {lam:.3g}")


def _covariance(name: str, value: Any, n: int, allow_stack: bool) -> np.ndarray:
    """A covariance from a list of ``n`` std devs, an [n, n] matrix or (optionally) [m, n, n]."""
    try:
        S = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _fail(name, f"must be numeric, got {value!r}") from exc
    if S.shape == (n,):
        if not np.all(np.isfinite(S)) or np.any(S < 0):
            raise _fail(name, f"standard deviations must be finite and >= 0, got {S.tolist()}")
        S = np.diag(S**2)
    elif not (S.shape == (n, n) or (allow_stack and S.ndim == 3 and S.shape[1:] == (n, n))):
        shapes = f"{n} std devs or a {n}x{n} matrix" + (
            f" or [n_f, {n}, {n}]" if allow_stack else ""
        )
        raise _fail(name, f"must be {shapes}, got shape {S.shape}")
    _check_psd(name, S)
    S.setflags(write=False)
    return S


def _risk(name: str, value: Any) -> float:
    try:
        r = float(value)
    except (TypeError, ValueError) as exc:
        raise _fail(name, f"must be a number in (0, 0.5), got {value!r}") from exc
    if not 0.0 < r < 0.5:
        raise _fail(name, f"must be in (0, 0.5), got {value}")
    return r


def _weights(name: str, value: Any, sizes: tuple[int, ...], positive: bool) -> np.ndarray:
    w = np.atleast_1d(np.array(value, dtype=float))
    if w.ndim != 1 or w.shape[0] not in sizes:
        raise _fail(name, f"must have {' or '.join(map(str, sizes))} entries, got {value!r}")
    bad = (w <= 0) if positive else (w < 0)
    if not np.all(np.isfinite(w)) or np.any(bad):
        rng = "> 0" if positive else ">= 0"
        raise _fail(name, f"entries must be finite and {rng}, got {w.tolist()}")
    w.setflags(write=False)
    return w


@dataclass(frozen=True, eq=False)
class UncertaintyParams:
    """Noise model and chance-constraint settings (config section ``uncertainty``).

    Attributes:
        sigma_w: [9, 9] covariance of the additive noise ``w_k`` on ``x_{k+1}`` PER EULER STEP
            (state order c, l, kappa). Given as 9 standard deviations it means ``diag(std**2)``.
            The default is the paper's trot value (§4) taken literally per step; it is far larger
            than a per-step covariance of a 2.5 kg robot plausibly is, see
            :meth:`scaled` and :data:`PRACTICAL_DEFAULTS`.
        sigma_theta: [3, 3] contact-position covariance in m^2, the same for every foot, or
            [n_f, 3, 3] per foot (3 std devs also accepted); i.i.d. over knots.
        friction_risk: allowed probability (in (0, 0.5)) that the friction pyramid of one foot
            at one knot is violated (joint over its 5 faces, split by Boole's inequality (9-10)).
            Paper: 0.1.
        reachability_risk: the same for the CoM-to-foot box of one foot at one knot (6 faces).
        lqr_q: 9 non-negative diagonal weights of the state in the feedback LQR.
        lqr_r: positive diagonal weight of the force components: 1 value for all, or 3 for
            (x, y, z) repeated over the feet.
        backoff_gradient: ``"exact"`` linearizes every back-off exactly in the trajectory
            (16e-16f, 17-18) by carrying the covariance perturbation as QP variables with its
            own sparse linear recursion; ``"frozen"`` keeps the back-offs constant within an SCP
            iteration. ``"exact"`` first converges with frozen back-offs (cheap iterations),
            then finishes with exact ones, so its result is a KKT point of Problem 3.
        lqr_terminal: terminal weight of the LQR. ``"stage"``: ``Q``, so the gains fade out
            towards the end of the horizon (less future to protect) and with them the force
            back-offs; ``"stationary"``: the stationary Riccati solution of the final knot's
            dynamics (:func:`stationary_terminal_weight`), the policy that keeps holding the
            final stance after the plan ends, so the gains stay at full strength to the end
            (default; the back-offs then also guard the final deceleration, where the plans
            load their friction cones most).
        gain_updates: the LQR gains are recomputed at the linearization of each of the first
            ``gain_updates`` accepted SCP iterates and then held: the policy ``u = v + K (x - s)``
            the plan reports is the one its covariance and back-offs were computed with, and
            the SCP then converges on a fixed problem instead of chasing moving gains.
    """

    sigma_w: np.ndarray = PAPER_SIGMA_W_TROT_STD  # type: ignore[assignment]
    sigma_theta: np.ndarray = PAPER_SIGMA_THETA_STD  # type: ignore[assignment]
    friction_risk: float = 0.1
    reachability_risk: float = 0.1
    lqr_q: np.ndarray = DEFAULT_LQR_Q  # type: ignore[assignment]
    lqr_r: np.ndarray = DEFAULT_LQR_R  # type: ignore[assignment]
    backoff_gradient: str = "exact"
    lqr_terminal: str = "stationary"
    gain_updates: int = 3

    def __post_init__(self) -> None:
        setattr_ = object.__setattr__
        setattr_(self, "sigma_w", _covariance("sigma_w", self.sigma_w, NX, allow_stack=False))
        setattr_(self, "sigma_theta", _covariance("sigma_theta", self.sigma_theta, 3, True))
        setattr_(self, "friction_risk", _risk("friction_risk", self.friction_risk))
        setattr_(self, "reachability_risk", _risk("reachability_risk", self.reachability_risk))
        setattr_(self, "lqr_q", _weights("lqr_q", self.lqr_q, (NX,), positive=False))
        setattr_(self, "lqr_r", _weights("lqr_r", self.lqr_r, (1, 3), positive=True))
        g = self.gain_updates
        if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g <= 1000:
            raise _fail("gain_updates", f"must be an integer in [0, 1000], got {g!r}")
        if self.lqr_terminal not in LQR_TERMINALS:
            raise _fail(
                "lqr_terminal",
                f"must be one of {list(LQR_TERMINALS)}, got {self.lqr_terminal!r}",
            )
        if self.backoff_gradient not in BACKOFF_GRADIENTS:
            raise _fail(
                "backoff_gradient",
                f"must be one of {list(BACKOFF_GRADIENTS)}, got {self.backoff_gradient!r}",
            )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> UncertaintyParams:
        """Validated parameters from a config mapping; unknown keys are rejected."""
        d = dict(d or {})
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} in uncertainty; valid keys: {valid}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python mapping that :meth:`from_dict` reads back to equal parameters."""
        return {
            "sigma_w": self.sigma_w.tolist(),
            "sigma_theta": self.sigma_theta.tolist(),
            "friction_risk": self.friction_risk,
            "reachability_risk": self.reachability_risk,
            "lqr_q": self.lqr_q.tolist(),
            "lqr_r": self.lqr_r.tolist(),
            "backoff_gradient": self.backoff_gradient,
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
        return block_diag_stack(blocks)

    def lqr_weights(self, n_f: int) -> tuple[np.ndarray, np.ndarray]:
        """State and force weights ``Q`` [9, 9], ``R`` [3 n_f, 3 n_f] of :func:`lqr_gains`."""
        r = np.broadcast_to(self.lqr_r, (3,))
        return np.diag(self.lqr_q), np.diag(np.tile(r, n_f))


def block_diag_stack(blocks: np.ndarray) -> np.ndarray:
    """Block-diagonal matrix [n b, n b] of ``n`` blocks [n, b, b]."""
    n, b, _ = blocks.shape
    out = np.zeros((n, b, n, b))
    idx = np.arange(n)
    out[idx, :, idx, :] = blocks
    return out.reshape(n * b, n * b)


#: The paper's §4 values taken literally as per-step covariances (trot).
PAPER_DEFAULTS = UncertaintyParams()
#: The paper's values rescaled for per-step units at dt = 10 ms: both covariances times dt
#: (std devs times 0.1: CoM 8.5 cm, contact 4 cm per step). A starting point, not a tuned value:
#: on a Solo trot (N = 165) with the default LQR weights it gives friction back-offs of ~31 N
#: mean (more than the robot's weight) and a ~1 m CoM back-off; sigma_w times dt^2 gives ~3 N
#: and ~10 cm. The shipped configs decide.
PRACTICAL_DEFAULTS = PAPER_DEFAULTS.scaled(factor_w=0.01, factor_theta=0.01)


# --------------------------------------------------------------------------------------------
# feedback gains and covariance propagation (11b)
# --------------------------------------------------------------------------------------------


def _as_square(M: np.ndarray | float, n: int, name: str) -> np.ndarray:
    """An [n, n] weight matrix from a scalar, a diagonal [n] or a matrix [n, n]."""
    M = np.asarray(M, dtype=float)
    if M.ndim == 0:
        return np.eye(n) * M
    if M.shape == (n,):
        return np.diag(M)
    if M.shape == (n, n):
        return M
    raise ValueError(f"{name} must be a scalar, [{n}] or [{n}, {n}], got shape {M.shape}")


def force_mask(active: np.ndarray) -> np.ndarray:
    """Per-force-component contact mask [N, 3 n_f] (float 0/1) from ``active`` [N, n_f]."""
    return np.repeat(np.asarray(active, dtype=float), 3, axis=1)


def lqr_gains(
    A: np.ndarray,
    B: np.ndarray,
    active: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray | float,
    Qf: np.ndarray | None = None,
) -> np.ndarray:
    """Time-varying LQR gains [N, 3 n_f, 9] on the linearized dynamics (backward Riccati).

    Minimizes ``sum_k dx_k' Q dx_k + du_k' R du_k + dx_N' Qf dx_N`` subject to
    ``dx_{k+1} = A_k dx_k + B_k du_k`` with ``du_k = K_k dx_k`` and only the forces of feet in
    contact at interval k (``active`` [N, n_f]) available: their columns of ``B_k`` (and rows and
    columns of ``R``) are dropped, so the rows of ``K_k`` of swing feet are exactly zero.
    ``K_k = -(R + B'P B)^-1 B' P A`` (sign convention of ``u = v + K (x - s)``).

    Args:
        A: [N, 9, 9], B: [N, 9, 3 n_f] Jacobians of the dynamics.
        active: [N, n_f] bool contact mask.
        Q: [9] or [9, 9] state weight; R: scalar, [3 n_f] or [3 n_f, 3 n_f] positive force weight.
        Qf: terminal weight (default ``Q``).
    """
    from scipy.linalg.lapack import dposv as _posv  # lazy: keeps the package import light

    N, nx, nu = B.shape
    Qm = _as_square(Q, nx, "Q")
    Rm = _as_square(R, nu, "R")
    mask = force_mask(active)
    # Dropped inputs get decoupled identity rows in R and zero columns in B: their gains are 0.
    AB = np.empty((N, nx, nx + nu))  # [A_k, B_k masked]
    AB[:, :, :nx] = A
    np.multiply(B, mask[:, None, :], out=AB[:, :, nx:])
    QR = np.zeros((N, nx + nu, nx + nu))  # blockdiag(Q, R_k), added to AB' P AB
    QR[:, :nx, :nx] = Qm
    np.multiply(Rm, mask[:, :, None] * mask[:, None, :], out=QR[:, nx:, nx:])
    diag = np.arange(nx, nx + nu)
    QR[:, diag, diag] += 1.0 - mask
    P = _as_square(Qm if Qf is None else Qf, nx, "Qf")
    K = np.empty((N, nu, nx))
    for k in range(N - 1, -1, -1):
        W = AB[k].T @ (P @ AB[k])  # [[A'PA + Q, A'PB], [B'PA, B'PB + R]]
        W += QR[k]
        H = W[nx:, :nx]
        _, Kk, info = _posv(W[nx:, nx:], H)  # Cholesky solve, reads the upper triangle
        if info != 0:
            raise np.linalg.LinAlgError(f"LQR Riccati step {k}: R + B'PB is not positive definite")
        K[k] = Kk
        P = W[:nx, :nx] - H.T @ Kk
        if k % 4 == 0:  # rounding asymmetry grows like A' (.) A: remove it now and then
            P = 0.5 * (P + P.T)
    np.negative(K, out=K)
    K *= mask[:, :, None]
    return K


def stationary_terminal_weight(
    A: np.ndarray, B: np.ndarray, active: np.ndarray, Q: np.ndarray, R: np.ndarray | float
) -> np.ndarray:
    """Stationary Riccati solution ``P`` [9, 9] of the final knot (discrete algebraic Riccati
    equation of ``A[-1]`` and the columns of ``B[-1]`` of the feet in contact at the last
    interval): as terminal weight of :func:`lqr_gains`, the gains near the end equal those that
    hold the final stance indefinitely.

    Raises:
        numpy.linalg.LinAlgError: the final contacts cannot stabilize the state (no foot in
            contact, or the Riccati equation has no stabilizing solution).
    """
    from scipy.linalg import solve_discrete_are  # lazy: keeps the package import light

    nx, nu = A.shape[-1], B.shape[-1]
    Qm, Rm = _as_square(Q, nx, "Q"), _as_square(R, nu, "R")
    cols = force_mask(np.asarray(active)[-1:])[0].astype(bool)
    if not cols.any():
        raise np.linalg.LinAlgError("stationary LQR terminal weight: no foot in contact at the end")
    try:
        P = solve_discrete_are(A[-1], B[-1][:, cols], Qm, Rm[np.ix_(cols, cols)])
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise np.linalg.LinAlgError(f"stationary LQR terminal weight: {exc}") from None
    return 0.5 * (P + P.T)


def closed_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Closed-loop state matrices ``A_k + B_k K_k`` [N, 9, 9]."""
    return A + B @ K


def propagate_covariance(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    sigma_w: np.ndarray,
    sigma_theta_stacked: np.ndarray,
) -> np.ndarray:
    """State covariances [N+1, 9, 9] along the horizon by (11b), ``Sigma_0 = 0``.

    Args:
        A: [N, 9, 9], B: [N, 9, 3 n_f], C: [N, 9, 3 n_f] Jacobians; K: [N, 3 n_f, 9] gains.
        sigma_w: [9, 9] additive noise covariance per step.
        sigma_theta_stacked: [3 n_f, 3 n_f] contact-position covariance (block diagonal).
    """
    N = A.shape[0]
    Acl = closed_loop(A, B, K)
    W = C @ sigma_theta_stacked @ np.swapaxes(C, 1, 2) + sigma_w
    Sigma = np.empty((N + 1, NX, NX))
    Sigma[0] = 0.0
    S = Sigma[0]
    for k in range(N):
        S = Acl[k] @ S @ Acl[k].T + W[k]
        Sigma[k + 1] = S
    return 0.5 * (Sigma + np.swapaxes(Sigma, 1, 2))


# --------------------------------------------------------------------------------------------
# derivative of the covariance wrt the trajectory (18)
# --------------------------------------------------------------------------------------------


def _unit_skews(dt: float) -> np.ndarray:
    """``dt * skew(e_a)`` for a = 0, 1, 2: [3, 3, 3]."""
    E = np.zeros((3, 3, 3))
    E[0, 1, 2], E[0, 2, 1] = -1.0, 1.0
    E[1, 0, 2], E[1, 2, 0] = 1.0, -1.0
    E[2, 0, 1], E[2, 1, 0] = -1.0, 1.0
    return E * dt


def _congruence_operator(Acl: np.ndarray) -> np.ndarray:
    """Matrices [N, 45, 45] of ``s -> symvec(Acl unsymvec(s) Acl^T)``."""
    N = Acl.shape[0]
    Af = np.zeros((N, NX * NX + 1))
    Af[:, :-1] = Acl.reshape(N, NX * NX)
    T = Af[:, _CONG_IA] * Af[:, _CONG_JB]
    T += Af[:, _CONG_IB] * Af[:, _CONG_JA]
    return T


def _sym_fold(M: np.ndarray) -> np.ndarray:
    """``symvec(M + M^T)`` [..., 45] of square matrices M [..., 9, 9]."""
    Mf = M.reshape(M.shape[:-2] + (NX * NX,))
    return Mf[..., _FLAT_UP] + Mf[..., _FLAT_LOW]


def covariance_tangent(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    Sigma: np.ndarray,
    sigma_theta_stacked: np.ndarray,
    P: np.ndarray,
    X: np.ndarray,
    U: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact linear recursion of the covariance perturbation (18), gains fixed.

    ``dsigma_{k+1} = T_k dsigma_k + D_k [dc_k; df_k]`` with ``dsigma_k = symvec(dSigma_k)``,
    ``dsigma_0 = 0``, where ``dc_k`` is the CoM perturbation of state knot k and ``df_k`` [3 n_f]
    the force perturbation of interval k (all feet; the dynamics Jacobians use every force
    component, contact or not). Differentiating (11b):

        dSigma_{k+1} = Acl dSigma_k Acl' + (dAcl Sigma_k Acl' + dC St C' + transposes).

    Only the kappa rows of the Jacobians depend on the trajectory, and only on (c, f):
    ``A[kappa, c] = dt skew(sum_i f_i)``, ``B[kappa, f_i] = dt skew(p_i - c)``,
    ``C[kappa, p_i] = -dt skew(f_i)``. With ``E_a = dt skew(e_a)`` and ``K_i`` the rows
    ``3i:3i+3`` of K (zero for swing feet):

        d Acl / d c_a   = -E_a sum_i K_i    (kappa rows),
        d Acl / d f_ia  =  E_a              (kappa rows, c columns), for every foot i,
        d C   / d f_ia  = -E_a              (kappa rows, p_i columns),

    and ``A`` does not depend on c, nor ``B`` on f, nor ``C`` on c.

    Args:
        A, B, C: [N, 9, ...] Jacobians at ``(X, U, P)``; K: [N, 3 n_f, 9] gains.
        Sigma: [N+1, 9, 9] covariances from :func:`propagate_covariance` (only 0..N-1 used).
        sigma_theta_stacked: [3 n_f, 3 n_f].
        P, X, U: contact positions, states, forces of the linearization (the derivative of the
            Jacobians wrt (c, f) does not depend on them; kept for a uniform signature).
        dt: time step.

    Returns:
        T: [N, 45, 45], D: [N, 45, 3 + 3 n_f].
    """
    N, _, nu = B.shape
    n_f = nu // 3
    m = 3 + 3 * n_f
    Acl = closed_loop(A, B, K)
    T = _congruence_operator(Acl)
    Ea = _unit_skews(dt)
    # kappa rows of dM = dAcl Sigma Acl' + dC St C' for every direction [N, m, 3, 9]
    SAt = Sigma[:N] @ np.swapaxes(Acl, 1, 2)  # [N, 9, 9]
    Ksum = K.reshape(N, n_f, 3, NX).sum(axis=1)  # [N, 3, 9]
    dM = np.zeros((N, m, NX, NX))
    # d/dc_a: dAcl = -E_a Ksum (kappa rows)
    dM[:, :3, SLICE_K] = -(Ea[None] @ (Ksum @ SAt)[:, None])
    # d/df_ia: dAcl = E_a on (kappa, c); dC = -E_a on (kappa, p_i)
    dAf = Ea[None] @ SAt[:, None, SLICE_C]  # [N, 3, 3, 9], the same for every foot
    StCt = (sigma_theta_stacked @ np.swapaxes(C, 1, 2)).reshape(N, n_f, 1, 3, NX)
    dCf = -(Ea[None, None] @ StCt)  # [N, n_f, 3, 3, 9]
    dM[:, 3:, SLICE_K] = (dAf[:, None] + dCf).reshape(N, 3 * n_f, 3, NX)
    D = np.swapaxes(_sym_fold(dM), 1, 2)  # [N, 45, m]
    return T, D


def trajectory_direction(dX: np.ndarray, dU: np.ndarray) -> np.ndarray:
    """Per-interval perturbation ``[dc_k; df_k]`` [N, 3 + 3 n_f] of a direction (dX, dU)."""
    N = dU.shape[0]
    return np.concatenate([dX[:N, SLICE_C], dU], axis=1)


def tangent_rollout(T: np.ndarray, D: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Symmetric vectors [N+1, 45] of ``dSigma_k`` from ``dz`` [N, 3 + 3 n_f] by the recursion."""
    N = T.shape[0]
    out = np.zeros((N + 1, NSYM))
    drive = np.einsum("kij,kj->ki", D, dz)
    for k in range(N):
        out[k + 1] = T[k] @ out[k] + drive[k]
    return out


def covariance_jvp(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    Sigma: np.ndarray,
    sigma_theta_stacked: np.ndarray,
    P: np.ndarray,
    X: np.ndarray,
    U: np.ndarray,
    dt: float,
    dX: np.ndarray,
    dU: np.ndarray,
) -> np.ndarray:
    """Directional derivative [N+1, 9, 9] of all ``Sigma_k`` along (dX [N+1, 9], dU [N, 3 n_f]).

    Gains K held fixed; arguments as in :func:`covariance_tangent`.
    """
    T, D = covariance_tangent(A, B, K, C, Sigma, sigma_theta_stacked, P, X, U, dt)
    return unsymvec(tangent_rollout(T, D, trajectory_direction(dX, dU)))


def chain_sensitivity(T: np.ndarray, D: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Dense sensitivities ``d eta_k / d z_j`` [M, r, N, 3 + 3 n_f] of knot-wise functions.

    ``E`` [M, r, 45] (M <= N+1) is the gradient of r quantities at knot k wrt ``symvec(Sigma_k)``
    (e.g. :func:`robust_centroidal.chance.friction_backoff_gradient` reshaped). The result is
    ``E_k T_{k-1} ... T_{j+1} D_j`` for ``j < k`` and zero otherwise, so that
    ``d eta_k = sum_j J[k, :, j] @ dz_j``. Cost O(45^2 m N^2 / 2): about 0.1-0.3 s for N = 165.
    """
    N, _, m = D.shape
    M, r, _ = E.shape
    J = np.zeros((M, r, N * m))
    Phi = np.zeros((N * m, NSYM))  # row j*m + i: d sigma_k / d z_{j,i}, transposed, j < k
    for k in range(1, M):
        j = k - 1
        Phi[: j * m] = Phi[: j * m] @ T[j].T
        Phi[j * m : k * m] = D[j].T
        J[k, :, : k * m] = E[k] @ Phi[: k * m].T
    return J.reshape(M, r, N, m)
