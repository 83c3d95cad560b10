"""Optimized risk allocation of the friction chance constraints (the paper's Remark 1).

Boole's inequality (7-9) bounds the violation probability of a (knot, foot) pyramid by the sum
of its faces' risks, so the guarantee ``P(any face violated) <= risk`` holds for every split
``sum_j eps_j <= risk`` with each face tightened by ``eta_j = Phi^-1(1 - eps_j) sigma_j`` (12b).
The paper splits equally, ``eps_j = risk / 5`` (9-10), and spends four fifths of the risk on
faces far from active. ``uncertainty.risk_allocation: optimized`` lets the planner choose the
split, i.e. solves Problem 3 with the face risks as decision variables (the paper's ref. [24]):

    min cost   s.t.   g_j R' v_i + Phi^-1(1 - eps_j) sigma_j <= 0,   sum_j eps_j <= risk.

For given forces the least risk face j needs is the risk it uses, ``u_j = Phi(-m_j / sigma_j)``
(margin ``m_j = -g_j R' v_i``), so the split exists iff ``sum_j u_j <= risk``: the allocation
variables eliminate to that one constraint per (knot, foot), exactly (it is also the
linearized Boole bound that ``check`` reports). The planner writes it as a back-off on one
*designated* face ``d`` of the pyramid, the one using the most risk where the allocation is
made:

    g_d R' v_i + sigma_d Phi^-1(1 - r_d) <= 0,   r_d = risk - sum_{l != d} u_l,   (12b')

and the other faces as rows that only bound the step (``g_l R' v_i <= 0`` is implied, since
``u_l < risk < 0.5``). (12b') holds iff ``sum_j u_j <= risk`` whichever face is designated, so
the designation (made at the phase's first iterate and moved to the most used face at accepted
iterates, :func:`redesignate`) only changes how the constraint is linearized, not the problem.
The QP keeps the uniform split's rows and variables. The back-off of (12b') depends on the
forces through the other faces' margins and on the covariance through every face's variance;
both derivatives are exact (:class:`AllocatedBackoffs`), so an exact solve ends at a KKT point
of the problem above (the allocation is optimal, not a rule). The
function is convex in the forces (a convex decreasing function of a concave one), so its
linearization is an outer approximation: the QP's cost carries its curvature (weighted by the
previous multipliers) and the other faces' rows a trust box on the risk they use
(:data:`RISK_GROWTH`), and the SCP's ratio test judges the rest, as for (16f).

The plan records the face risks of the guarantee (``risk_per_face``): ``u_l`` for the faces
that use less than their share and the rest to the others by :func:`spread_allocation`, the
least total back-off among the splits the plan satisfies; its ``friction_backoffs`` are those of
that split, so every face's mean force satisfies its recorded back-off and the risks of each
(knot, foot) sum to at most ``risk``. The reachability boxes keep the uniform split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..centroidal.problem import friction_rows
from ..centroidal.symvec import quadratic_form_grad
from .chance import LATERAL, FrictionBackoffs

#: smallest face risk a plan records (a back-off of ``Phi^-1(1 - 1e-12) = 7.0`` deviations)
MIN_FACE_RISK = 1e-12
#: below this share of the joint risk left to the designated face (the other faces use nearly
#: all of it: an infeasible iterate), its back-off continues linearly in that share, so that
#: the QP's rows stay finite and well scaled (a feasible point never gets there)
LINEAR_BELOW = 1e-3
#: the trust box of the faces that are not designated: in one SCP step the risk a face uses
#: grows at most RISK_GROWTH-fold, or to RISK_FLOOR times the joint risk (the linearization of
#: its used risk, convex in the margin, is accurate there), and never by more than the risk the
#: designated face has (at a converged point it is inactive)
RISK_GROWTH = 2.0
RISK_FLOOR = 0.02
#: a pyramid's designation moves to a face using this many times the designated face's risk
REDESIGNATE = 1.5
#: bisection steps of :func:`spread_allocation` (on the log of its multiplier, from [-60, 60])
SPREAD_STEPS = 60


def _ndtr():
    from scipy.special import ndtr, ndtri  # lazy: keeps the package import light

    return ndtr, ndtri


def _pdf(t: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * t**2) / np.sqrt(2.0 * np.pi)


def used_risk(margins: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """``u = Phi(-m / sd)`` [...]: the risk a face of margin ``m`` and deviation ``sd`` uses
    (a deterministic face, ``sd = 0``: 0 inside, 1 outside)."""
    ndtr, _ = _ndtr()
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sd > 0, ndtr(-margins / np.where(sd > 0, sd, 1.0)), 1.0 * (margins < 0))


def redesignate(designated: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The designated faces [N, n_f] at an accepted iterate whose faces use ``used`` [N, n_f, 5]:
    a pyramid's designation moves to its most used face when that face uses more than
    :data:`REDESIGNATE` times the designated one's risk (hysteresis: no flip-flop)."""
    k, i = np.indices(designated.shape)
    best = np.argmax(used, axis=-1)
    switch = used[k, i, best] > REDESIGNATE * used[k, i, designated]
    return np.where(switch, best, designated)


def designate(margins: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """The designated face [...] of every pyramid (margins, sd [..., 5]): the one using the most
    risk, the smallest margin where none uses any."""
    return _most_used(used_risk(margins, sd), margins)


def _most_used(used: np.ndarray, margins: np.ndarray) -> np.ndarray:
    return np.where(used.max(axis=-1) > 0, np.argmax(used, axis=-1), np.argmin(margins, axis=-1))


@dataclass(frozen=True, eq=False)
class AllocatedBackoffs(FrictionBackoffs):
    """Back-offs of (12b'): ``eta`` [N, n_f, 5] is zero but on the designated faces
    ``designated`` [N, n_f]; ``dq`` and ``dm`` [N, n_f, 5] are the derivatives of each
    designated back-off in the variances ``q_l`` and the margins ``m_l`` of its pyramid's faces
    (``dm`` zero on the designated face itself), so that

        d eta_d = sum_l dq_l dq_l + dm_l dm_l,   dq_l = a_l dSigma a_l' (+ the mu term),
        dm_l = -g_l R' dv_i.

    ``force_rows`` [N, n_f, 5, 3] are the rows ``g_l R'``; ``used`` [N, n_f, 5] the risk every
    face uses at these forces; ``curv_outer`` [N, n_f], ``curv_p`` and ``curv_diag``
    [N, n_f, 5] the second derivative in the margins,
    ``d^2 eta_d / dm_l dm_m = curv_outer p_l p_m + curv_diag_l [l = m]`` (PSD); the other fields
    as in the base."""

    designated: np.ndarray | None = None
    dq: np.ndarray | None = None
    dm: np.ndarray | None = None
    force_rows: np.ndarray | None = None
    used: np.ndarray | None = None
    curv_outer: np.ndarray | None = None
    curv_p: np.ndarray | None = None
    curv_diag: np.ndarray | None = None

    def force_hessian(self) -> np.ndarray:
        """``d^2 eta_d / d v_i^2`` [N, n_f, 5, 3, 3] through the margins, at the designated
        faces: the curvature of (12b') that the QP's cost carries (``G' d^2 eta G`` of the
        class docstring's rank-one plus diagonal form, never the 5x5 matrix)."""
        G = self.force_rows
        Gp = np.einsum("kila,kil->kia", G, self.curv_p)
        H = np.swapaxes(G * self.curv_diag[..., None], -1, -2) @ G
        H += self.curv_outer[..., None, None] * (Gp[..., :, None] * Gp[..., None, :])
        return self._at_designated(H)

    def _at_designated(self, values: np.ndarray) -> np.ndarray:
        out = np.zeros(self.eta.shape + values.shape[2:])
        k, i = np.indices(self.designated.shape)
        out[k, i, self.designated] = values
        return out

    def _mu_weight(self) -> np.ndarray:
        """``sum_l dq_l m_l sigma_mu^2`` [N, n_f]: the normal rows' weight in ``d eta_d``."""
        return (self.dq * LATERAL).sum(axis=-1) * self.mu_var

    def sigma_gradient(self) -> np.ndarray:
        E = np.einsum(
            "kil,kils->kis", self.dq, quadratic_form_grad(self.rows, np.ones_like(self.dq))
        )
        if self.mu_var > 0.0:
            E += quadratic_form_grad(self.normal_rows, self._mu_weight())
        return self._at_designated(E)

    def sigma_weight(self, w: np.ndarray) -> np.ndarray:
        """``G_k`` [N, 9, 9] of the base class: ``sum_il w_d dq_l a_l' a_l``, as one product
        of the stacked rows per knot."""
        k, i = np.indices(self.designated.shape)
        wd = w[k, i, self.designated]  # [N, n_f]
        N = wd.shape[0]
        a = self.rows.reshape(N, -1, self.rows.shape[-1])  # [N, n_f 5, 9]
        G = np.swapaxes(a * (wd[..., None] * self.dq).reshape(N, -1, 1), 1, 2) @ a
        if self.mu_var > 0.0:
            b = self.normal_rows
            G += np.einsum("ki,kia,kib->kab", wd * self._mu_weight(), b, b)
        return G

    def force_gradient(self) -> np.ndarray:
        grad = -np.einsum("kil,kilb->kib", self.dm, self.force_rows)
        if self.mu_var > 0.0:
            grad += (2.0 * self._mu_weight() * self.normal_force)[..., None] * self.normals
        return self._at_designated(grad)


def allocated_backoffs(
    form: FrictionBackoffs,
    orientations: np.ndarray,
    active: np.ndarray,
    mu: float,
    forces: np.ndarray,
    risk: float,
    designated: np.ndarray | None = None,
    *,
    rows: np.ndarray | None = None,
) -> AllocatedBackoffs:
    """The back-offs (12b') of the pyramids of ``form`` (its variances and rows; any split),
    at mean forces ``forces`` [N, n_f, 3], for the joint ``risk`` of every (knot, foot) and the
    designated faces ``designated`` [N, n_f] (:func:`designate` of these forces if None).
    ``rows``: ``friction_rows(mu, orientations)`` if the caller has them (fixed per problem)."""
    rows = friction_rows(mu, orientations) if rows is None else rows  # [N, n_f, 5, 3]
    m = -np.einsum("kijb,kib->kij", rows, np.asarray(forces).reshape(rows.shape[:2] + (3,)))
    sd = np.sqrt(np.maximum(form.var, 0.0))
    used = used_risk(m, sd)
    if designated is None:
        designated = _most_used(used, m)
    k, i = np.indices(designated.shape)
    own = np.zeros(sd.shape, dtype=bool)
    own[k, i, designated] = True
    on = np.asarray(active, dtype=bool)
    ok = (sd > 0) & ~own & on[..., None]  # the other faces with a variance
    sd_l = np.where(ok, sd, 1.0)
    t = np.where(ok, m / sd_l, 0.0)
    p = np.where(ok, _pdf(t) / sd_l, 0.0)  # d u_l / d (-m_l)
    r = np.minimum(risk - np.where(own, 0.0, used).sum(axis=-1), 0.5)  # the designated's risk
    sd_d = sd[k, i, designated]
    z, lever, z_curv = _designated_quantile(r, risk, sd_d, on)
    # d eta_d / d r = -sd_d / phi(z); d r / d m_l = p_l, d r / d q_l = -p_l t_l / (2 sd_l)
    dm = -lever[..., None] * p
    dq = lever[..., None] * p * t / (2.0 * sd_l)
    dq[k, i, designated] = np.where(on & (sd_d > 0), 0.5 * z / np.where(sd_d > 0, sd_d, 1.0), 0.0)
    eta = _trust_box(used, m, sd_l, ok, r, risk)
    eta[k, i, designated] = np.where(on, z * sd_d, 0.0)
    return AllocatedBackoffs(
        eta=eta, rows=form.rows, slope=np.zeros_like(sd), var=form.var, factor=form.factor,
        mu_var=form.mu_var, normal_rows=form.normal_rows, normal_force=form.normal_force,
        normals=form.normals, designated=designated, dq=dq, dm=dm, force_rows=rows, used=used,
        curv_outer=z_curv, curv_p=p, curv_diag=lever[..., None] * p * np.maximum(t, 0.0) / sd_l,
    )  # fmt: skip


def _designated_quantile(
    r: np.ndarray, risk: float, sd_d: np.ndarray, on: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``z = Phi^-1(1 - r)`` [N, n_f] of (12b') for the risk ``r`` the other faces leave to the
    designated one (continued linearly below :data:`LINEAR_BELOW` ``risk``), the lever
    ``sd_d / phi(z)`` (``-d eta_d / d r``; 0 off contact) and the coefficient
    ``sd_d z / phi(z)^2`` of the rank-one part of the curvature (0 in the linear part):

    d^2 eta_d / dm_l dm_m = sd_d (z p_l p_m / phi(z)^2 + [l = m] max(t_l, 0) p_l / (phi(z) sd_l))

    ``p_l = phi(t_l) / sd_l``: PSD (the curvature of the other faces' used risk, t >= 0)."""
    _, ndtri = _ndtr()
    r_lo = LINEAR_BELOW * risk
    z_lo = -ndtri(r_lo)
    low = r < r_lo
    z = np.where(low, z_lo + (r_lo - r) / _pdf(z_lo), -ndtri(np.maximum(r, r_lo)))
    phi = _pdf(np.where(low, z_lo, z))  # where phi(z) is evaluated for the derivatives
    lever = np.where(on, sd_d / phi, 0.0)
    curv = on & ~low & (sd_d > 0)
    return z, lever, np.where(curv, sd_d * np.maximum(z, 0.0) / phi**2, 0.0)


def _trust_box(
    used: np.ndarray, m: np.ndarray, sd: np.ndarray, ok: np.ndarray, r: np.ndarray, risk: float
) -> np.ndarray:
    """Back-offs [N, n_f, 5] of the faces that are not designated (``ok``; ``sd`` their
    deviations, positive elsewhere too): a trust box, the risk they use grows at most
    :data:`RISK_GROWTH`-fold in a step (or to :data:`RISK_FLOOR` ``risk``): their used risk,
    convex in the margin, is linearized there. Nor does a face grow by more than the risk ``r``
    [N, n_f] the designated face has (what the pyramid has left): beyond it the other faces
    alone would use the whole risk, and (12b') fail whatever the designated face does. At a
    feasible point ``r > 0``, so the box is inactive at a converged one."""
    _, ndtri = _ndtr()
    cap = np.maximum(RISK_GROWTH * used, RISK_FLOOR * risk)
    cap = np.minimum(np.minimum(cap, used + np.maximum(r, 0.0)[..., None]), 0.5)
    return np.where(ok, np.minimum(-ndtri(cap) * sd, np.maximum(m, 0.0)), 0.0)


def spread_allocation(used: np.ndarray, sd: np.ndarray, risk: float) -> np.ndarray:
    """Face risks [..., 5] of a pyramid's guarantee: at least the risk each face uses, ``used``
    (clipped to [:data:`MIN_FACE_RISK`, ``risk``]), the rest of ``risk`` where it lowers the sum
    of the back-offs ``sum_j Phi^-1(1 - eps_j) sd_j`` most: the solution of that convex problem,
    ``eps_j = max(used_j, Phi(-z_j))`` with ``phi(z_j) = sd_j / nu`` and ``nu`` set by bisection
    so that the risks sum to ``risk`` (where the used risks exceed it they are scaled to it)."""
    ndtr, _ = _ndtr()
    u = np.clip(used, MIN_FACE_RISK, risk)
    slack = risk - u.sum(axis=-1, keepdims=True)

    with np.errstate(divide="ignore"):  # a face without variance: -inf, z = inf, no risk
        log_scale = np.log(sd * np.sqrt(2.0 * np.pi))

    def at(log_nu: np.ndarray) -> np.ndarray:
        """The risks at multiplier ``exp(log_nu)``: ``phi(z) = sd / nu``, i.e.
        ``z = sqrt(2 log(nu / (sd sqrt(2 pi))))`` where positive, else 0."""
        z = np.sqrt(2.0 * np.maximum(log_nu - log_scale, 0.0))
        return np.maximum(u, ndtr(-z))

    lo = np.full(slack.shape, -60.0)  # nu -> 0: every face at 0.5
    hi = np.full(slack.shape, 60.0)  # nu -> inf: every face at its used risk
    for _ in range(SPREAD_STEPS):
        mid = 0.5 * (lo + hi)
        over = at(mid).sum(axis=-1, keepdims=True) > risk
        lo, hi = np.where(over, mid, lo), np.where(over, hi, mid)
    eps = np.where(slack > 0, at(hi), u)
    total = eps.sum(axis=-1, keepdims=True)
    return np.where(total > risk, eps * (risk / total) * (1.0 - 1e-15), eps)


def used_risk_of(form: AllocatedBackoffs, forces: np.ndarray) -> np.ndarray:
    """The risk [N, n_f, 5] each face of ``form``'s pyramids uses at mean ``forces``."""
    rows = form.force_rows
    m = -np.einsum("kijb,kib->kij", rows, np.asarray(forces).reshape(rows.shape[:2] + (3,)))
    return used_risk(m, np.sqrt(np.maximum(form.var, 0.0)))


def recorded_allocation(
    form: AllocatedBackoffs, used: np.ndarray, risk: float
) -> tuple[np.ndarray, np.ndarray]:
    """The face risks [N, n_f, 5] a plan records (:func:`spread_allocation` of the risks its
    faces use, ``used``) and their back-offs (12b) [N, n_f, 5] (zero off contact)."""
    _, ndtri = _ndtr()
    sd = np.sqrt(np.maximum(form.var, 0.0))
    eps = spread_allocation(used, sd, risk)
    return eps, -ndtri(eps) * sd


__all__ = [
    "MIN_FACE_RISK",
    "AllocatedBackoffs",
    "allocated_backoffs",
    "designate",
    "recorded_allocation",
    "redesignate",
    "spread_allocation",
    "used_risk",
    "used_risk_of",
]
