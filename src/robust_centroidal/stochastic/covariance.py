"""Pre-stabilizing feedback and linearized covariance propagation (paper §3.2, 11b, 18).

The stochastic centroidal dynamics (6b) are linearized about the current mean trajectory
``(X, U)`` (states [N+1, 9], forces [N, 3 n_f]) with the Jacobians ``A, B, C`` of
:func:`robust_centroidal.centroidal.dynamics.jacobians`. Under the feedback policy
``u_k = v_k + K_k (x_k - s_k)`` the state covariance evolves as (11b)

    Sigma_0 = 0,   Sigma_{k+1} = Acl_k Sigma_k Acl_k^T + C_k Sigma_theta C_k^T + Sigma_w,

(a receding horizon may start from a given ``Sigma_0``, see :func:`propagate_covariance`),

with ``Acl_k = A_k + B_k K_k``. The back-offs of the chance constraints (12) depend on ``Sigma_k``,
which depends on the trajectory through ``A, B, C``; :func:`covariance_tangent` gives the exact
linear recursion of that dependence (18), with the gains held fixed:

    dsigma_{k+1} = T_k dsigma_k + D_k [dc_k; df_k],   dsigma_0 = 0,

in the symmetric-vector coordinates of :mod:`robust_centroidal.centroidal.symvec`.
:func:`covariance_vjp` is its transpose: the gradient of a weighted sum of the covariances
wrt the trajectory, by one backward (adjoint) sweep of 9x9 products.
"""

from __future__ import annotations

import numpy as np

from ..centroidal.dynamics import NX, SLICE_C, SLICE_K
from ..centroidal.symvec import congruence_operator, sym_fold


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


def final_stance_weight(
    c: np.ndarray,
    positions: np.ndarray,
    feet: np.ndarray,
    mass: float,
    gravity: np.ndarray,
    dt: float,
    Q: np.ndarray,
    R: np.ndarray | float,
) -> np.ndarray:
    """The stationary LQR terminal weight ``P`` [9, 9] of ``lqr_terminal: stationary``: the
    Riccati solution of the final stance held at rest (:func:`stationary_terminal_weight` of the
    dynamics (5b) linearized there), so that the gains near the end equal those that keep
    standing after the plan ends.

    Rest: CoM ``c`` [3], zero momenta, the feet in contact ``feet`` [n_f] (bool) at
    ``positions`` [n_f, 3] carrying the weight; ``A`` depends on the forces only through their
    sum, ``-m g``, and ``B`` on the levers ``p_i - c``. Not the linearization at a plan's last
    interval: plans stop their motion there, with forces far from the weight (the Solo12
    pace's nominal plan: 2.3 m g vertical and 1.2 m g lateral).

    Raises:
        numpy.linalg.LinAlgError: no foot in contact, or no stabilizing Riccati solution.
    """
    from ..centroidal.dynamics import jacobians

    feet = np.asarray(feet, dtype=bool)
    forces = np.zeros((1, feet.size, 3))
    forces[0, feet] = -mass * np.asarray(gravity, dtype=float) / max(int(feet.sum()), 1)
    A, B, _ = jacobians(
        np.concatenate([c, np.zeros(6)])[None], forces.reshape(1, -1), positions[None], mass, dt
    )
    return stationary_terminal_weight(A, B, feet[None], Q, R)


def closed_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Closed-loop state matrices ``A_k + B_k K_k`` [N, 9, 9]."""
    return A + B @ K


def step_noise(C: np.ndarray, sigma_w: np.ndarray, sigma_theta_stacked: np.ndarray) -> np.ndarray:
    """Covariance ``C_k Sigma_theta C_k' + Sigma_w`` [N, 9, 9] added per step by (11b)."""
    return C @ sigma_theta_stacked @ np.swapaxes(C, 1, 2) + sigma_w


def propagate_covariance(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    sigma_w: np.ndarray,
    sigma_theta_stacked: np.ndarray,
    sigma0: np.ndarray | None = None,
) -> np.ndarray:
    """State covariances [N+1, 9, 9] along the horizon by (11b) from ``Sigma_0 = sigma0``
    (default 0, the planner's: the plan starts at a known state).

    Args:
        A: [N, 9, 9], B: [N, 9, 3 n_f], C: [N, 9, 3 n_f] Jacobians; K: [N, 3 n_f, 9] gains.
        sigma_w: [9, 9] additive noise covariance per step.
        sigma_theta_stacked: [3 n_f, 3 n_f] contact-position covariance (block diagonal).
        sigma0: [9, 9] covariance of the initial state (held fixed: the tangent (18) keeps
            ``dSigma_0 = 0``), or None.
    """
    N = A.shape[0]
    Acl = closed_loop(A, B, K)
    W = step_noise(C, sigma_w, sigma_theta_stacked)
    Sigma = np.empty((N + 1, NX, NX))
    Sigma[0] = 0.0 if sigma0 is None else sigma0
    S = Sigma[0]
    for k in range(N):
        S = Acl[k] @ S @ Acl[k].T + W[k]
        Sigma[k + 1] = S
    return 0.5 * (Sigma + np.swapaxes(Sigma, 1, 2))


def stationary_covariance(Acl: np.ndarray, W: np.ndarray) -> np.ndarray:
    """The covariance [9, 9] that the closed loop ``x+ = Acl x + w``, ``cov(w) = W``, keeps
    (``Sigma = Acl Sigma Acl' + W``, the discrete Lyapunov equation).

    Raises:
        numpy.linalg.LinAlgError: ``Acl`` is not stable (spectral radius >= 1): no stationary
            covariance.
    """
    from scipy.linalg import solve_discrete_lyapunov  # lazy: keeps the package import light

    radius = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    if not radius < 1.0:
        raise np.linalg.LinAlgError(
            f"no stationary covariance: the closed loop's spectral radius is {radius:.6g}"
        )
    S = solve_discrete_lyapunov(Acl, W)
    return 0.5 * (S + S.T)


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
    T = congruence_operator(Acl)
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
    D = np.swapaxes(sym_fold(dM), 1, 2)  # [N, 45, m]
    return T, D


def covariance_vjp(
    A: np.ndarray,
    B: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    Sigma: np.ndarray,
    sigma_theta_stacked: np.ndarray,
    dt: float,
    G: np.ndarray,
) -> np.ndarray:
    """Gradient [N, 3 + 3 n_f] of ``phi = sum_k <G_k, Sigma_k>`` wrt ``z_j = [dc_j; df_j]``.

    The transpose of the tangent recursion (18), gains fixed: with the adjoint matrices
    ``M_N = G_N``, ``M_k = G_k + Acl_k' M_{k+1} Acl_k`` (one backward sweep), the perturbation
    ``dSigma_{j+1} = Acl dSigma_j Acl' + dAcl_j Sigma_j Acl_j' + dC_j St C_j' + transposes``
    contributes ``<M_{j+1}, .>``, i.e. ``<2 M Acl Sigma, dAcl> + <2 M C St, dC>`` with the
    derivatives of the Jacobians listed in :func:`covariance_tangent`. It equals
    ``sum_k symvec_grad(G_k) . tangent_rollout(T, D, dz)_k`` for every ``dz``, without forming T.

    Args:
        A, B, C: [N, 9, ...] Jacobians; K: [N, 3 n_f, 9] gains; Sigma: [N+1, 9, 9] covariances.
        sigma_theta_stacked: [3 n_f, 3 n_f]; dt: time step.
        G: [M, 9, 9] symmetric weights of ``Sigma_0 .. Sigma_{M-1}`` (M <= N+1; ``G_0`` has no
            effect, ``Sigma_0 = 0`` is fixed).
    """
    N, _, nu = B.shape
    n_f = nu // 3
    Acl = closed_loop(A, B, K)
    M = np.zeros((N + 1, NX, NX))
    M[: G.shape[0]] = G
    for k in range(N - 1, 0, -1):  # M_k = G_k + Acl_k' M_{k+1} Acl_k
        M[k] += Acl[k].T @ M[k + 1] @ Acl[k]
    Mn = M[1:]  # M_{j+1} for j = 0..N-1
    # kappa rows of 2 M Acl Sigma [N, 3, 9] and of 2 M C St [N, 3, 3 n_f]
    PA = 2.0 * (Mn[:, SLICE_K] @ Acl) @ Sigma[:N]
    PC = 2.0 * (Mn[:, SLICE_K] @ C) @ sigma_theta_stacked
    Ea = _unit_skews(dt)  # [3 (a), 3, 3]
    Ksum = K.reshape(N, n_f, 3, NX).sum(axis=1)  # [N, 3, 9]
    out = np.empty((N, 3 + nu))
    # d Acl / d c_a = -E_a Ksum on the kappa rows
    out[:, :3] = -np.einsum("kij,aim,kmj->ka", PA, Ea, Ksum)
    # d Acl / d f_ia = E_a on (kappa, c), the same for every foot;
    # d C / d f_ia = -E_a on (kappa, p_i)
    via_acl = np.einsum("kij,aij->ka", PA[:, :, SLICE_C], Ea)
    via_c = np.einsum("kifj,aij->kfa", PC.reshape(N, 3, n_f, 3), Ea)
    out[:, 3:] = (via_acl[:, None, :] - via_c).reshape(N, nu)
    return out
