"""Chance constraints: friction pyramid, risk allocation, back-offs and their linearization.

A polytopic joint chance constraint with ``n`` faces and violation risk ``eps`` is made
conservative by Boole's inequality (7-10): every face gets risk ``eps / n`` and is tightened by
the back-off ``eta = Phi^-1(1 - eps / n) * sqrt(a Sigma a')`` (12), where ``a`` maps the state
deviation to the face's left-hand side. Linearizing the back-off in the trajectory (16e-16f, 17)
needs ``d eta / d Sigma``, returned here in the symmetric-vector coordinates of
:func:`robust_centroidal.uncertainty.symvec`: for a symmetric perturbation ``dSigma``,
``d eta = E . symvec(dSigma)``, the gradient of an off-diagonal entry counting both of the
matrix entries it stands for.

Friction (12b): the force of foot i during interval k is ``u_i = v_i + K_i (x_k - s_k)`` with
``K_i`` the rows ``3i:3i+3`` of ``K_k``; its covariance is ``K_i Sigma_k K_i'`` and face ``g``
(in the contact frame, ``f_local = R' f_world``) has ``a = g R' K_i``.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np

from .dynamics import NX, SLICE_C

_IU0, _IU1 = np.triu_indices(NX)  # symvec order of robust_centroidal.uncertainty.symvec
_SYM_WEIGHT = np.where(_IU0 == _IU1, 1.0, 2.0)

#: Number of faces of the friction pyramid incl. the unilateral one.
N_FRICTION_FACES = 5
#: Variance below which a back-off counts as zero and gets a zero gradient (sqrt is not
#: differentiable at 0; this happens at knot 0 where Sigma_0 = 0).
MIN_VARIANCE = 1e-18


def friction_faces(mu: float) -> np.ndarray:
    """Faces G [5, 3] of the linearized friction cone, ``G @ f_local <= 0`` (5c-5d).

    Rows: ``+x - mu z``, ``-x - mu z``, ``+y - mu z``, ``-y - mu z``, ``-z`` (local frame:
    tangent x, tangent y, normal).
    """
    if not mu > 0:
        raise ValueError(f"mu must be > 0, got {mu}")
    return np.array(
        [
            [1.0, 0.0, -mu],
            [-1.0, 0.0, -mu],
            [0.0, 1.0, -mu],
            [0.0, -1.0, -mu],
            [0.0, 0.0, -1.0],
        ]
    )


def face_risk(risk: float, n_faces: int) -> float:
    """Risk per face ``eps / n`` of a joint constraint of ``n_faces`` faces (Boole, 9-10)."""
    if not 0.0 < risk < 1.0:
        raise ValueError(f"risk must be in (0, 1), got {risk}")
    return risk / n_faces


def backoff_factor(eps: float) -> float:
    """``Phi^-1(1 - eps)``: the number of standard deviations of an individual constraint.

    (``statistics.NormalDist`` agrees with ``scipy.special.ndtri`` to rounding and keeps the
    import light.)
    """
    if not 0.0 < eps < 1.0:
        raise ValueError(f"eps must be in (0, 1), got {eps}")
    return NormalDist().inv_cdf(1.0 - eps)


def _sqrt_and_grad(
    q: np.ndarray, a: np.ndarray, factor: float, with_grad: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """``eta = factor sqrt(q)``, ``q = a Sigma a'``, and if asked its gradient wrt symvec(Sigma)."""
    q = np.maximum(q, 0.0)
    eta = factor * np.sqrt(q)
    if not with_grad:
        return eta, None
    ok = q > MIN_VARIANCE
    scale = np.where(ok, 0.5 * factor / np.sqrt(np.where(ok, q, 1.0)), 0.0)
    # symvec gradient of scale * a Sigma a': scale * a_i a_j, off-diagonal entries twice
    grad = (scale[..., None] * a[..., _IU0]) * (a[..., _IU1] * _SYM_WEIGHT)
    return eta, grad


def _friction_rows(
    K: np.ndarray, orientations: np.ndarray, active: np.ndarray, mu: float
) -> np.ndarray:
    """Rows ``a = g R' K_i`` [N, n_f, 5, 9], zero for feet not in contact."""
    N, nu, _ = K.shape
    n_f = nu // 3
    Ki = K.reshape(N, n_f, 3, NX)
    GR = np.einsum("jb,kiab->kija", friction_faces(mu), orientations)  # g R' as rows
    a = np.einsum("kija,kiac->kijc", GR, Ki)
    return a * np.asarray(active, dtype=float)[:, :, None, None]


def _friction(
    K: np.ndarray,
    Sigma: np.ndarray,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    risk: float,
    with_grad: bool,
) -> tuple[np.ndarray, np.ndarray | None]:
    N = K.shape[0]
    a = _friction_rows(K, orientations, active, mu)
    n_f = a.shape[1]
    a2 = a.reshape(N, n_f * N_FRICTION_FACES, NX)
    q = np.einsum("krc,krc->kr", a2 @ Sigma[:N], a2).reshape(N, n_f, N_FRICTION_FACES)
    factor = backoff_factor(face_risk(risk, N_FRICTION_FACES))
    return _sqrt_and_grad(q, a, factor, with_grad)


def friction_backoffs(
    K: np.ndarray,
    Sigma: np.ndarray,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    risk: float,
) -> np.ndarray:
    """Friction-pyramid back-offs eta [N, n_f, 5] (12b), zero for feet not in contact.

    ``eta[k, i, j] = Phi^-1(1 - risk / 5) * sqrt(g_j R' K_i Sigma_k K_i' R g_j')`` with the full
    state covariance; the tightened constraint is ``g_j R' v_i <= -eta``.

    Args:
        K: [N, 3 n_f, 9] gains; Sigma: [N+1, 9, 9] (or [N, ...]) state covariances.
        orientations: [N, n_f, 3, 3] contact frames (columns tangent x, tangent y, normal).
        active: [N, n_f] contact mask; mu: friction coefficient; risk: per foot and knot.
    """
    return _friction(K, Sigma, orientations, active, mu, risk, with_grad=False)[0]


def friction_backoff_gradient(
    K: np.ndarray,
    Sigma: np.ndarray,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    risk: float,
) -> np.ndarray:
    """Gradient E [N, n_f, 5, 45] of :func:`friction_backoffs` wrt ``symvec(Sigma_k)``, K fixed.

    The linearized back-off (16f) is ``eta + E . symvec(dSigma_k)``. ``E`` is
    ``factor / (2 sqrt(q)) * a a'`` in symvec form with the off-diagonal entries doubled (as
    :func:`~robust_centroidal.uncertainty.symvec_grad` folds a matrix gradient). Where the
    variance ``q <= MIN_VARIANCE`` (Sigma_0 = 0, or a foot in swing) the gradient is set to 0
    instead of the infinite one-sided slope of sqrt.
    """
    return _friction(K, Sigma, orientations, active, mu, risk, with_grad=True)[1]


def friction_backoffs_and_gradient(
    K: np.ndarray,
    Sigma: np.ndarray,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    risk: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Both of :func:`friction_backoffs` and :func:`friction_backoff_gradient` in one pass."""
    eta, E = _friction(K, Sigma, orientations, active, mu, risk, with_grad=True)
    return eta, E  # type: ignore[return-value]


def _state(
    Sigma: np.ndarray, risk: float, n_faces: int, with_grad: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    n = Sigma.shape[0]
    a = np.zeros((n, 3, NX))
    a[:, np.arange(3), np.arange(3)] = 1.0  # rows e_a over the CoM block
    q = np.diagonal(Sigma[:, SLICE_C, SLICE_C], axis1=1, axis2=2)
    factor = backoff_factor(face_risk(risk, n_faces))
    return _sqrt_and_grad(q, a, factor, with_grad)


def state_backoffs(Sigma: np.ndarray, risk: float, n_faces: int = 6) -> np.ndarray:
    """Reachability back-offs eta [N+1, 3] (12a) of the box ``|c_a - p_ia| <= L_a``.

    ``eta[k, a] = Phi^-1(1 - risk / n_faces) * sqrt(Sigma_k[a, a])``, shared by the ``+`` and
    ``-`` faces of axis a and by every foot. Only the CoM block of Sigma enters: the contact
    position is the nominal foothold of the plan and its own uncertainty (which at knot k is
    independent of c_k) is neglected, i.e. the box bounds the CoM relative to the planned foothold.
    """
    return _state(Sigma, risk, n_faces, with_grad=False)[0]


def state_backoff_gradient(Sigma: np.ndarray, risk: float, n_faces: int = 6) -> np.ndarray:
    """Gradient [N+1, 3, 45] of :func:`state_backoffs` wrt ``symvec(Sigma_k)`` (16e, 17).

    Nonzero only at the diagonal CoM entries; zero where ``Sigma_k[a, a] <= MIN_VARIANCE``.
    """
    return _state(Sigma, risk, n_faces, with_grad=True)[1]


def empirical_friction_violation(
    forces_samples: np.ndarray,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    tol: float = 0.0,
) -> np.ndarray:
    """Fraction [N, n_f] of samples in which ANY face of a foot's friction pyramid is violated.

    Args:
        forces_samples: [S, N, n_f, 3] world-frame forces of S sampled closed-loop rollouts.
        orientations: [N, n_f, 3, 3]; active: [N, n_f] (feet not in contact report 0).
        mu: friction coefficient; tol: a face counts as violated when ``g . f_local > tol``.
    """
    f_local = np.einsum("kiab,skia->skib", orientations, forces_samples)
    lhs = np.einsum("jb,skib->skij", friction_faces(mu), f_local)
    violated = np.any(lhs > tol, axis=-1)
    return violated.mean(axis=0) * np.asarray(active, dtype=float)


__all__ = [
    "MIN_VARIANCE",
    "N_FRICTION_FACES",
    "backoff_factor",
    "empirical_friction_violation",
    "face_risk",
    "friction_backoff_gradient",
    "friction_backoffs",
    "friction_backoffs_and_gradient",
    "friction_faces",
    "state_backoff_gradient",
    "state_backoffs",
]
