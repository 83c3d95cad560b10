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
#: its used risk, convex in the margin, is accurate there; at a converged point it is inactive)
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
    u = used_risk(margins, sd)
    return np.where(u.max(axis=-1) > 0, np.argmax(u, axis=-1), np.argmin(margins, axis=-1))


@dataclass(frozen=True, eq=False)
class AllocatedBackoffs(FrictionBackoffs):
    """Back-offs of (12b'): ``eta`` [N, n_f, 5] is zero but on the designated faces
    ``designated`` [N, n_f]; ``dq`` and ``dm`` [N, n_f, 5] are the derivatives of each
    designated back-off in the variances ``q_l`` and the margins ``m_l`` of its pyramid's faces
    (``dm`` zero on the designated face itself), so that

        d eta_d = sum_l dq_l dq_l + dm_l dm_l,   dq_l = a_l dSigma a_l' (+ the mu term),
        dm_l = -g_l R' dv_i.

    ``force_rows`` [N, n_f, 5, 3] are the rows ``g_l R'``; the other fields as in the base."""

    designated: np.ndarray | None = None
    dq: np.ndarray | None = None
    dm: np.ndarray | None = None
    force_rows: np.ndarray | None = None
    dmm: np.ndarray | None = None

    def force_hessian(self) -> np.ndarray:
        """``d^2 eta_d / d v_i^2`` [N, n_f, 5, 3, 3] through the margins (``dmm`` [N, n_f, 5, 5],
        PSD), at the designated faces: the curvature of (12b') that the QP's cost carries."""
        G = self.force_rows
        return self._at_designated(np.einsum("kila,kilm,kimb->kiab", G, self.dmm, G))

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
        k, i = np.indices(self.designated.shape)
        wd = w[k, i, self.designated]  # [N, n_f]
        wl = wd[..., None] * self.dq
        G = np.einsum("kil,kila,kilb->kab", wl, self.rows, self.rows)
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
) -> AllocatedBackoffs:
    """The back-offs (12b') of the pyramids of ``form`` (its variances and rows; any split),
    at mean forces ``forces`` [N, n_f, 3], for the joint ``risk`` of every (knot, foot) and the
    designated faces ``designated`` [N, n_f] (:func:`designate` of these forces if None)."""
    _, ndtri = _ndtr()
    rows = friction_rows(mu, orientations)  # [N, n_f, 5, 3]
    m = -np.einsum("kijb,kib->kij", rows, np.asarray(forces).reshape(rows.shape[:2] + (3,)))
    q = np.maximum(form.var, 0.0)
    sd = np.sqrt(q)
    if designated is None:
        designated = designate(m, sd)
    k, i = np.indices(designated.shape)
    own = np.zeros(q.shape, dtype=bool)
    own[k, i, designated] = True
    u = np.where(own, 0.0, used_risk(m, sd))
    r = np.minimum(risk - u.sum(axis=-1), 0.5)  # the designated face's risk
    # below r_lo (the others use nearly all of the risk) z continues linearly in r
    r_lo = LINEAR_BELOW * risk
    z_lo = -ndtri(r_lo)
    low = r < r_lo
    z = np.where(low, z_lo + (r_lo - r) / _pdf(z_lo), -ndtri(np.maximum(r, r_lo)))
    z_slope = np.where(low, z_lo, z)  # where phi(z) is evaluated for the derivatives
    sd_d = sd[k, i, designated]
    on = np.asarray(active, dtype=bool)
    eta_d = np.where(on, z * sd_d, 0.0)
    # derivatives: d eta_d / d r = -sd_d / phi(z); d r / d m_l = phi(t_l) / sd_l and
    # d r / d q_l = -phi(t_l) t_l / (2 q_l) for the other faces (t = m / sd); d eta / d q_d
    ok = (sd > 0) & ~own & on[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ok, m / np.where(ok, sd, 1.0), 0.0)
        lever = np.where(on, sd_d / _pdf(z_slope), 0.0)[..., None]
        dm = np.where(ok, -lever * _pdf(t) / np.where(ok, sd, 1.0), 0.0)
        dq = np.where(ok, lever * _pdf(t) * t / (2.0 * np.where(ok, q, 1.0)), 0.0)
        dq_d = np.where(on & (sd_d > 0), 0.5 * z / np.where(sd_d > 0, sd_d, 1.0), 0.0)
    dq[k, i, designated] = dq_d
    # d^2 eta_d / dm_l dm_m = sd_d (z / phi(z)^2 p_l p_m + max(t_l, 0) phi(t_l) / (phi(z) sd_l^2)),
    # p_l = phi(t_l) / sd_l: PSD (the curvature of the other faces' used risk, t >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        p_l = np.where(ok, _pdf(t) / np.where(ok, sd, 1.0), 0.0)
        own_c = np.where(ok, np.maximum(t, 0.0) * _pdf(t) / np.where(ok, q, 1.0), 0.0)
        curv = on & ~low & (sd_d > 0)
        zc = np.where(curv, sd_d * np.maximum(z, 0.0) / _pdf(np.where(curv, z, 0.0)) ** 2, 0.0)
        zc = zc[..., None, None]
        dmm = zc * p_l[..., :, None] * p_l[..., None, :]
        dmm += np.einsum("kil,lm->kilm", lever[..., 0][..., None] * own_c, np.eye(q.shape[-1]))
    # the other faces: a trust box, the risk they use grows at most RISK_GROWTH-fold in a step
    # (or to RISK_FLOOR * risk): their used risk, convex in the margin, is linearized there
    cap = np.minimum(np.maximum(RISK_GROWTH * u, RISK_FLOOR * risk), 0.5)
    eta = np.where(ok, np.minimum(-ndtri(cap) * sd, np.maximum(m, 0.0)), 0.0)
    eta[k, i, designated] = eta_d
    return AllocatedBackoffs(
        eta=eta, rows=form.rows, slope=np.zeros_like(q), var=form.var, factor=form.factor,
        mu_var=form.mu_var, normal_rows=form.normal_rows, normal_force=form.normal_force,
        normals=form.normals, designated=designated, dq=dq, dm=dm, force_rows=rows, dmm=dmm,
    )  # fmt: skip


def spread_allocation(used: np.ndarray, sd: np.ndarray, risk: float) -> np.ndarray:
    """Face risks [..., 5] of a pyramid's guarantee: at least the risk each face uses, ``used``
    (clipped to [:data:`MIN_FACE_RISK`, ``risk``]), the rest of ``risk`` where it lowers the sum
    of the back-offs ``sum_j Phi^-1(1 - eps_j) sd_j`` most: the solution of that convex problem,
    ``eps_j = max(used_j, Phi(-z_j))`` with ``phi(z_j) = sd_j / nu`` and ``nu`` set by bisection
    so that the risks sum to ``risk`` (where the used risks exceed it they are scaled to it)."""
    ndtr, _ = _ndtr()
    u = np.clip(used, MIN_FACE_RISK, risk)
    slack = risk - u.sum(axis=-1, keepdims=True)

    def at(log_nu: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(sd > 0, np.exp(log_nu) / (sd * np.sqrt(2.0 * np.pi)), np.inf)
            z = np.sqrt(2.0 * np.log(np.maximum(ratio, 1.0)))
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
