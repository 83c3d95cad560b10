"""The only code that knows flat QP indices: builds the SCP subproblem (paper Problem 4) and
unpacks its solution.

The QP is written in *delta form* around the current iterate ``(X^j, U^j)``: the decision vector
is ``d = (dX, dF, t, ds)`` with

* ``dX`` [N+1, 9]: state steps, knot-major;
* ``dF``: force steps of the feet in contact only (3 per active (knot, foot); swing feet carry no
  variable, so their force is exactly zero);
* ``t`` [N+1, 3]: slacks of the L1 trust-region penalty on angular momentum (15, 16g);
* ``ds`` [N, 45] (``lifted`` layout of the exact back-off derivative only): the perturbation of
  the state covariance ``symvec(Sigma_k)``, k = 1..N, with its own linear recursion (eq. 18 lifted
  into the QP), so that every back-off is linearized exactly (16e-16f) while the QP stays sparse.

The other exact form keeps the QP of frozen back-offs and adds the back-offs' gradient to the
cost, weighted by the multipliers of the previous QP (``duals`` of :meth:`QpLayout.assemble`,
computed by the adjoint product ``Linearization.backoff_vjp``): at a fixed point (multipliers
repeat) its KKT conditions are those of the lifted QP, i.e. of Problem 3, at the cost and
sparsity of the frozen QP.

``soft_reach`` (receding horizon): the reachability rows become an exact L1 penalty, slacks
``s_k`` [2, 3] >= 0 per knot (shared by its feet) with the linear cost ``soft_reach * sum s``,
so a pushed state outside the boxes still has a QP; the friction pyramids stay hard.

``max_normal_force`` (receding horizon; off by default): rows ``n' (F + dF) <= f_max - eta``
per (knot, foot), ``n`` the contact normal (the third column of the contact frame), ``f_max``
[N], ``eta`` the back-off of the pyramid's unilateral face ``-n' f <= 0`` (the same variance, so
the same back-off at the same risk; zero in nominal problems). The rows come after the trust
region rows, so every other row keeps its index; without the option the QP is unchanged.

Constraints: initial and final states (16h-16i), linearized dynamics (16b), the friction pyramid of
every active foot with its back-off (5c-5d, 12b, 16f), CoM reachability boxes with back-offs (5e,
12a, 16e), and the trust-region rows ``|dkappa_k| - Omega <= t_k`` with ``t >= 0``.
With a ``terminal_weight`` in the OCP the final-state rows are replaced by the terminal cost.
``all_feet=True`` gives every (knot, foot) a force variable and its rows, whatever the contact
schedule: the values of swing feet are zero (decoupled variables, no bounds), so problems of the
same size share one sparsity pattern (a receding horizon whose schedule shifts).
The index arrays are built once per problem (:class:`QpLayout`); each SCP iteration only computes
the numerical values, in vectorized form, and scatters them into fixed CSC patterns.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..qp import QpProblem
from .problem import N_FRICTION_FACES, N_REACH_FACES, CentroidalOCP, Trajectory, friction_rows
from .symvec import NSYM


@dataclass
class Linearization:
    """Per-iteration quantities at the iterate (the solver's workspace, never the OCP).

    ``defects`` [N, 9]; ``A`` [N, 9, 9]; ``B`` [N, 9, 3 n_f]; friction back-offs ``eta_f``
    [N, n_f, 5] and reachability back-offs ``eta_r`` [N, 3] (zeros for the nominal problem);
    for the lifted exact stochastic linearization also ``T`` [N, 45, 45], ``D`` [N, 45, 3 + 3 n_f],
    ``E_f`` [N, n_f, 5, 45] and ``E_r`` [N, 3, 45] (d eta / d symvec(Sigma_k)); for the adjoint
    form ``backoff_vjp(w_f [N, n_f, 5], w_r [N, 3])``: the gradient [N, 3 + 3 n_f] of
    ``sum w_f eta_f + w_r eta_r`` wrt ``z_j = [dc_j; df_j]`` (CoM of knot j, forces of interval j).
    """

    defects: np.ndarray
    A: np.ndarray
    B: np.ndarray
    eta_f: np.ndarray
    eta_r: np.ndarray
    T: np.ndarray | None = None
    D: np.ndarray | None = None
    E_f: np.ndarray | None = None
    E_r: np.ndarray | None = None
    backoff_vjp: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    #: [N, n_f, 5, 3] d eta_f / d (force of the same foot and interval): the direct dependence
    #: of the back-offs on the mean forces (the floor's mu uncertainty), in the friction rows
    eta_f_force: np.ndarray | None = None
    #: [N, n_f, 5, 3, 3] the second derivative of eta_f in that force (PSD): weighted by the
    #: previous multipliers it is the Lagrangian's curvature the QP's cost carries in the
    #: force blocks of a ``force_curvature`` layout
    eta_f_force_hessian: np.ndarray | None = None


class _SparsityPattern:
    """A sparse matrix with a fixed pattern: COO triplets collected once, values scattered fast."""

    def __init__(self, shape: tuple[int, int]):
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._sizes: list[int] = []

    def add(self, rows: np.ndarray, cols: np.ndarray) -> int:
        """Register a block of entries (broadcast shapes); returns its slot."""
        rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
        self._rows.append(rows.ravel())
        self._cols.append(cols.ravel())
        self._sizes.append(rows.size)
        return len(self._sizes) - 1

    def finalize(self) -> None:
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, int)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, int)
        nnz = rows.size
        probe = sp.csc_matrix((np.arange(1, nnz + 1, dtype=float), (rows, cols)), shape=self.shape)
        if probe.nnz != nnz:
            raise RuntimeError("duplicate entries in a QP sparsity pattern")
        probe.sort_indices()
        self._perm = probe.data.astype(np.int64) - 1
        self._indices = probe.indices.copy()
        self._indptr = probe.indptr.copy()
        self._offsets = np.concatenate([[0], np.cumsum(self._sizes)])

    def build(self, values: list[np.ndarray]) -> sp.csc_matrix:
        flat = np.concatenate([np.ravel(v) for v in values]) if values else np.zeros(0)
        data = flat[self._perm]
        return sp.csc_matrix((data, self._indices, self._indptr), shape=self.shape)


class QpLayout:
    """Index bookkeeping of the SCP subproblem for one CentroidalOCP (built once)."""

    def __init__(
        self,
        ocp: CentroidalOCP,
        lifted: bool = False,
        all_feet: bool = False,
        soft_reach: float | None = None,
        max_normal_force: float | None = None,
        force_curvature: bool = False,
    ):
        """``force_curvature``: 3x3 Hessian blocks on the forces of every active (knot, foot),
        for the back-offs' curvature (``Linearization.eta_f_force_hessian``)."""
        self.ocp = ocp
        self.lifted = lifted
        self.force_curvature = force_curvature
        self.all_feet = all_feet
        self.soft_reach = soft_reach
        if max_normal_force is not None and not max_normal_force > 0:
            raise ValueError(f"max_normal_force must be > 0 N, got {max_normal_force}")
        self.max_normal_force = max_normal_force
        self.terminal = ocp.terminal_weight is not None
        N, n_f = ocp.n_knots, ocp.n_feet
        self.N, self.n_f = N, n_f
        act = np.ones_like(ocp.active) if all_feet else ocp.active
        self.act_k, self.act_i = np.nonzero(act)  # active (knot, foot) pairs, knot-major
        n_act = self.act_k.size
        self.n_act = n_act
        # ---- variables, stage-wise: knot k holds (x_k, forces of interval k, t_k, ds_k), so the
        # KKT system is block-banded (PIQP's multistage factorization exploits this)
        n_act_k = act.sum(axis=1)
        size = np.full(N + 1, 9 + 3)
        size[:N] += 3 * n_act_k
        if lifted:
            size[1:] += NSYM
        before_slack = size.copy()
        if soft_reach is not None:
            size[:N] += 2 * 3
        start = np.concatenate([[0], np.cumsum(size)[:-1]])
        self.stage_sizes = size
        # optimal-control form (qp.QpProblem.stage_*): x_k first in every stage; the lifted
        # covariance steps ds_k sit after the controls, so that layout has none
        self.stage_starts = np.concatenate([[0], np.cumsum(size)])
        self.stage_states = None if lifted else np.full(N + 1, 9)
        self.ix = start[:, None] + np.arange(9)
        rank = np.cumsum(act, axis=1) - 1  # position of an active foot within its knot
        first = start[self.act_k] + 9 + 3 * rank[self.act_k, self.act_i]
        self.iF = first[:, None] + np.arange(3)
        self.force_index = -np.ones((N, n_f), dtype=int)
        self.force_index[self.act_k, self.act_i] = first
        nf_k = np.concatenate([3 * n_act_k, [0]])
        self.it = (start + 9 + nf_k)[:, None] + np.arange(3)
        if lifted:  # ds_k for k = 1..N, after t_k
            self.isig = (start[1:] + 12 + nf_k[1:])[:, None] + np.arange(NSYM)
        if soft_reach is not None:  # s_k [2, 3] (upper, lower side) at the end of stage k
            self.isr = (start[:N] + before_slack[:N])[:, None, None] + np.arange(6).reshape(2, 3)
        self.n = int(size.sum())
        # columns of z_j = [dc_j; df_j] (the argument of a back-off gradient); -1: no variable
        self.z_cols = -np.ones((N, 3 + 3 * n_f), dtype=int)
        self.z_cols[:, :3] = self.ix[:N, :3]
        self.z_cols[self.act_k[:, None], 3 + 3 * self.act_i[:, None] + np.arange(3)] = self.iF
        # ---- Hessian (upper triangle): the diagonal, and the terminal block's strict upper part
        self.P_pat = _SparsityPattern((self.n, self.n))
        self.P_pat.add(np.arange(self.n), np.arange(self.n))
        if self.terminal:
            self.iu_term = np.triu_indices(9, 1)
            self.P_pat.add(self.ix[N][self.iu_term[0]], self.ix[N][self.iu_term[1]])
        if force_curvature:  # strict upper triangles of the force blocks
            self.iu_force = np.triu_indices(3, 1)
            self.P_pat.add(self.iF[:, self.iu_force[0]], self.iF[:, self.iu_force[1]])
        self.P_pat.finalize()
        # ---- equality rows
        self._build_equalities()
        self._build_inequalities()

    # -- equalities: x0 (9), dynamics (9N), xN (9), covariance recursion (45N, lifted) --
    def _build_equalities(self) -> None:
        N = self.N
        ix = self.ix
        n_fin = 0 if self.terminal else 9
        n_eq = 9 + 9 * N + n_fin + (NSYM * N if self.lifted else 0)
        pat = _SparsityPattern((n_eq, self.n))
        r = np.arange(9)
        pat.add(r, ix[0])  # slot 0: dx_0 = x_init - X_0
        rows_dyn = 9 + np.arange(9 * N).reshape(N, 9)
        pat.add(rows_dyn, ix[1:])  # slot 1: + dx_{k+1}
        self.A_rows, self.A_cols = _state_jacobian_pattern()
        pat.add(rows_dyn[:, self.A_rows], ix[:-1][:, self.A_cols])  # slot 2: - A_k dx_k
        # slot 3: - B_k df_k, per active (k, i): rows l (3 diag) and kappa (3x3)
        bk = self.act_k
        br = np.concatenate([np.arange(3, 6), np.repeat(np.arange(6, 9), 3)])
        bc = np.concatenate([np.arange(3), np.tile(np.arange(3), 3)])
        self.B_rows, self.B_cols = br, bc
        pat.add(rows_dyn[bk][:, br], self.iF[:, bc])
        if not self.terminal:
            rows_fin = 9 + 9 * N + np.arange(9)
            pat.add(rows_fin, ix[N])  # slot 4
        if self.lifted:
            base = 9 + 9 * N + n_fin
            rows_sig = base + np.arange(NSYM * N).reshape(N, NSYM)
            self.rows_sig = rows_sig
            pat.add(rows_sig, self.isig)  # slot 5: + ds_{k+1} (row block k+1 -> index k)
            # slot 6: - T_k ds_k for k = 1..N-1 (ds_1 .. ds_{N-1} drive ds_2 .. ds_N)
            pat.add(rows_sig[1:, :, None], self.isig[:-1, None, :])
            # slot 7: - D_k [dc_k] for k = 0..N-1
            pat.add(rows_sig[:, :, None], ix[:-1, None, :3])
            # slot 8: - D_k [df_k] for the active feet of knot k
            pat.add(rows_sig[bk][:, :, None], self.iF[:, None, :])
        pat.finalize()
        self.eq = pat
        self.n_eq = n_eq

    # -- inequalities: friction (5 per active), reachability (3 per active), trust region (6 per k)
    def _build_inequalities(self) -> None:
        N, n_act = self.N, self.n_act
        n_fric = N_FRICTION_FACES * n_act
        n_reach = N_REACH_FACES * n_act
        n_tr = 6 * (N + 1)
        m = n_fric + n_reach + n_tr
        self.row_fric = np.arange(n_fric).reshape(n_act, N_FRICTION_FACES)
        self.row_reach = n_fric + np.arange(n_reach).reshape(n_act, 2, 3)  # upper, lower side
        self.row_tr = n_fric + n_reach + np.arange(n_tr).reshape(N + 1, 2, 3)
        self.row_fz = None
        if self.max_normal_force is not None:  # n' df <= f_max - n' F - eta, one per active
            self.row_fz = m + np.arange(n_act)
            m += n_act
        pat = _SparsityPattern((m, self.n))
        pat.add(self.row_fric[:, :, None], self.iF[:, None, :])  # slot 0: g R' df
        pat.add(self.row_reach, self.ix[self.act_k][:, None, :3])  # slot 1: dc (both sides)
        kap = self.ix[:, 6:9]
        pat.add(self.row_tr[:, 0], kap)  # slot 2: dkappa - t <= Omega
        pat.add(self.row_tr[:, 0], self.it)  # slot 3
        pat.add(self.row_tr[:, 1], kap)  # slot 4: dkappa + t >= -Omega
        pat.add(self.row_tr[:, 1], self.it)  # slot 5
        if self.lifted:
            # back-off gradients act on ds_k; knot 0 has Sigma_0 = 0 (no variable)
            sel = self.act_k >= 1
            self.lift_sel = sel
            ks = self.act_k[sel] - 1
            pat.add(self.row_fric[sel][:, :, None], self.isig[ks][:, None, :])  # slot 6
            pat.add(self.row_reach[sel][..., None], self.isig[ks][:, None, None, :])  # slot 7
        if self.soft_reach is not None:  # - s_k (upper side), + s_k (lower side)
            pat.add(self.row_reach, self.isr[self.act_k])
        if self.row_fz is not None:  # last slots: n' df (and its back-off's gradient, lifted)
            pat.add(self.row_fz[:, None], self.iF)
            if self.lifted:
                sel = self.lift_sel
                pat.add(self.row_fz[sel][:, None], self.isig[self.act_k[sel] - 1])
        pat.finalize()
        self.ineq = pat
        self.m = m
        self.n_fric, self.n_reach = n_fric, n_reach

    # ---------------------------------------------------------------------------------------
    def assemble(
        self,
        traj: Trajectory,
        lin: Linearization,
        radius: float,
        weight: float,
        prox: float = 0.0,
        duals: np.ndarray | None = None,
    ) -> QpProblem:
        """The QP of one SCP iteration at ``traj`` (trust radius ``radius``, penalty ``weight``).

        ``duals`` [m]: inequality multipliers of a previous QP of this layout; with a
        ``lin.backoff_vjp`` they weight the back-off gradient added to the cost (adjoint form).
        """
        P, q = self._cost(traj, weight, prox, self._force_curvature(lin, duals))
        if duals is not None and lin.backoff_vjp is not None and not self.lifted:
            q += self.backoff_correction(lin, duals)
        Aeq, b = self._equalities(traj, lin)
        G = self.ineq.build(self._inequality_values(lin))
        g_lo, g_hi = self._inequality_bounds(traj, lin, radius)
        x_lo = np.full(self.n, -np.inf)
        x_hi = np.full(self.n, np.inf)
        x_lo[self.it] = 0.0
        if self.soft_reach is not None:
            x_lo[self.isr] = 0.0
        return QpProblem(
            P,
            q,
            Aeq,
            b,
            G,
            g_lo,
            g_hi,
            x_lo,
            x_hi,
            stage_size=int(self.stage_sizes.max()),
            P_upper=True,
            stage_starts=self.stage_starts,
            stage_states=self.stage_states,
        )

    def _in_contact(self) -> np.ndarray:
        """1.0 for the (knot, foot) pairs of the layout in contact [n_act] (all ones unless
        ``all_feet``): the factor that zeroes the rows of swing feet."""
        return self.ocp.active[self.act_k, self.act_i].astype(float)

    def _force_curvature(self, lin: Linearization, duals: np.ndarray | None) -> np.ndarray | None:
        """``sum_j z_j d^2 eta_j / df^2`` [n_act, 3, 3] of a ``force_curvature`` layout: the
        back-offs' curvature in the forces weighted by the previous QP's multipliers ``z``
        (zero without them); None for other layouts."""
        if not self.force_curvature:
            return None
        if duals is None or lin.eta_f_force_hessian is None:
            return np.zeros((self.n_act, 3, 3))
        k, i = self.act_k, self.act_i
        z = np.maximum(duals[self.row_fric], 0.0) * self._in_contact()[:, None]
        return np.einsum("nj,njab->nab", z, lin.eta_f_force_hessian[k, i])

    def _cost(
        self, traj: Trajectory, weight: float, prox: float, curvature: np.ndarray | None = None
    ) -> tuple[sp.csc_matrix, np.ndarray]:
        """Hessian (upper triangle) and gradient of the QP's cost in the step: the OCP's
        tracking cost, the trust-region penalty ``weight`` on the slacks, the proximal
        (Levenberg-Marquardt) damping ``prox``, the softened rows' L1 penalty and the
        ``curvature`` [n_act, 3, 3] of a ``force_curvature`` layout's force blocks."""
        ocp, N = self.ocp, self.N
        X, F = traj.X, traj.forces
        k, i = self.act_k, self.act_i
        wx = np.broadcast_to(ocp.state_weights, (N + 1, 9))
        wf = np.broadcast_to(ocp.force_weights, (self.n_act, 3))
        diag = np.zeros(self.n)
        diag[self.ix] = 2 * wx
        diag[self.iF] = 2 * wf
        q = np.zeros(self.n)
        q[self.ix] = 2 * wx * (X - ocp.X_ref)
        F_ref = 0.0 if ocp.U_ref is None else ocp.U_ref.reshape(N, -1, 3)[k, i]
        q[self.iF] = 2 * wf * (F[k, i] - F_ref)
        q[self.it] = weight
        p_vals = [diag]
        if self.terminal:
            W = ocp.terminal_weight
            diag[self.ix[N]] += 2 * np.diagonal(W)
            q[self.ix[N]] += 2 * W @ (X[N] - ocp.X_ref[N])
            p_vals.append(2 * (1.0 + prox) * W[self.iu_term])
        if curvature is not None:
            diag[self.iF] += np.diagonal(curvature, axis1=1, axis2=2)
            p_vals.append((1.0 + prox) * curvature[:, self.iu_force[0], self.iu_force[1]])
        # the damping is scaled by the cost's own weights: it bounds the steps in c and f,
        # where the exact back-offs are nonlinear too
        diag *= 1.0 + prox
        if self.soft_reach is not None:
            q[self.isr] = self.soft_reach
        return self.P_pat.build(p_vals), q

    def _equalities(self, traj: Trajectory, lin: Linearization) -> tuple[sp.csc_matrix, np.ndarray]:
        """Rows and right-hand side of the equalities (slots of :meth:`_build_equalities`)."""
        ocp, N, X = self.ocp, self.N, traj.X
        k, i = self.act_k, self.act_i
        on = self._in_contact()
        Am = lin.A[:, self.A_rows, self.A_cols]
        Bm = lin.B.reshape(N, 9, self.n_f, 3)[k, :, i, :][:, self.B_rows, self.B_cols]
        Bm = Bm * on[:, None]
        vals = [np.ones(9), np.ones(9 * N), -Am, -Bm]
        b = [ocp.x_init - X[0], -lin.defects.ravel()]
        if not self.terminal:
            vals.append(np.ones(9))
            b.append(ocp.x_final - X[N])
        b = np.concatenate(b)
        if self.lifted:
            Dc = lin.D[:, :, :3]
            Df = lin.D[:, :, 3:].reshape(N, NSYM, self.n_f, 3)[k, :, i, :] * on[:, None, None]
            vals += [np.ones(NSYM * N), -lin.T[1:], -Dc, -Df]
            b = np.concatenate([b, np.zeros(NSYM * N)])
        return self.eq.build(vals), b

    def _friction_rows(self) -> np.ndarray:
        """``g R^T`` [n_act, 5, 3] of every (knot, foot) of the layout, zero for swing feet."""
        GR = friction_rows(self.ocp.mu, self.ocp.orientations[self.act_k, self.act_i])
        return GR * self._in_contact()[:, None, None]

    def _normals(self) -> np.ndarray:
        """Contact normals [n_act, 3] (third column of the contact frame), zero for swing feet."""
        return self.ocp.orientations[self.act_k, self.act_i][:, :, 2] * self._in_contact()[:, None]

    def _inequality_values(self, lin: Linearization) -> list[np.ndarray]:
        """Values of the inequality rows, slot by slot (:meth:`_build_inequalities`)."""
        k, i = self.act_k, self.act_i
        on = self._in_contact()
        ones = np.ones((self.N + 1, 3))
        reach_vals = np.broadcast_to(on[:, None, None], (self.n_act, 2, 3))
        GR = self._friction_rows()
        if lin.eta_f_force is not None:  # rows g R' df + (d eta / d f) df
            GR = GR + lin.eta_f_force[k, i] * on[:, None, None]
        gvals = [GR, reach_vals, ones, -ones, ones, ones]
        if self.lifted:
            sel = self.lift_sel
            ks = k[sel]
            on_s = on[sel][:, None, None]
            Er = lin.E_r[ks] * on_s  # [n_sel, 3, 45]
            gvals += [lin.E_f[ks, i[sel]] * on_s, np.stack([Er, -Er], axis=1)]
        if self.soft_reach is not None:
            sign = np.array([-1.0, 1.0])[None, :, None]
            gvals.append(sign * np.broadcast_to(on[:, None, None], (self.n_act, 2, 3)))
        if self.row_fz is not None:
            gvals.append(self._normals())
            if self.lifted:
                sel = self.lift_sel
                gvals.append(lin.E_f[k[sel], i[sel], N_FRICTION_FACES - 1] * on[sel][:, None])
        return gvals

    def _inequality_bounds(
        self, traj: Trajectory, lin: Linearization, radius: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds [m] of the inequality rows: friction, reachability, trust
        region (radius ``radius``) and normal force, in row order."""
        ocp, N, n_act = self.ocp, self.N, self.n_act
        X, F = traj.X, traj.forces
        k, i = self.act_k, self.act_i
        on = self._in_contact()
        fric_hi = -np.einsum("nfb,nb->nf", self._friction_rows(), F[k, i]) - lin.eta_f[k, i]
        fric_hi[on == 0] = 1.0  # zero rows of swing feet: a finite, always slack bound
        lever = X[k, :3] - ocp.positions[k, i]
        reach = ocp.reach
        reach_lo = np.where(on[:, None] > 0, -reach + lin.eta_r[k] - lever, -1.0)
        reach_hi = np.where(on[:, None] > 0, reach - lin.eta_r[k] - lever, 1.0)
        fz_hi = np.zeros(0)
        if self.row_fz is not None:
            fz_hi = self.max_normal_force - np.einsum("nb,nb->n", self._normals(), F[k, i])
            fz_hi -= lin.eta_f[k, i, N_FRICTION_FACES - 1]
            fz_hi[on == 0] = 1.0  # zero rows of swing feet: a finite, always slack bound
        r_lo = np.stack([np.full((n_act, 3), -np.inf), reach_lo], axis=1)
        r_hi = np.stack([reach_hi, np.full((n_act, 3), np.inf)], axis=1)
        # trust rows [N+1, 2, 3] like row_tr: dkappa - t <= Omega (side 0), dkappa + t >= -Omega
        inf, om = np.full((N + 1, 3), np.inf), np.full((N + 1, 3), radius)
        t_lo = np.stack([-inf, -om], axis=1)
        t_hi = np.stack([om, inf], axis=1)
        fz_lo = np.full(fz_hi.size, -np.inf)
        g_lo = np.concatenate([np.full(self.n_fric, -np.inf), r_lo.ravel(), t_lo.ravel(), fz_lo])
        g_hi = np.concatenate([fric_hi.ravel(), r_hi.ravel(), t_hi.ravel(), fz_hi])
        return g_lo, g_hi

    def backoff_correction(self, lin: Linearization, z: np.ndarray) -> np.ndarray:
        """``sum_r z_r d eta_r / d x`` [n] for the inequality multipliers ``z`` [m]: the gradient
        of the back-offs that the lifted QP carries in its rows, weighted as in its Lagrangian.

        A friction row ``g R' df <= -g R' F - eta`` has multiplier ``z >= 0``; a reachability
        row pair ``lo + eta <= dc <= hi - eta`` has ``z_up >= 0`` and ``z_lo <= 0``: the back-off
        enters with ``z_up - z_lo``, summed over the feet of a knot (their back-off is shared).
        """
        N, n_f = self.N, self.n_f
        k, i = self.act_k, self.act_i
        on = self._in_contact()
        w_f = np.zeros((N, n_f, N_FRICTION_FACES))
        w_f[k, i] = z[self.row_fric] * on[:, None]
        if self.row_fz is not None:  # the normal-force rows carry the unilateral face's eta
            w_f[k, i, N_FRICTION_FACES - 1] += z[self.row_fz] * on
        zr = z[self.row_reach]  # [n_act, 2, 3]
        w_r = np.zeros((N, 3))
        np.add.at(w_r, k, (zr[:, 0] - zr[:, 1]) * on[:, None])
        grad = lin.backoff_vjp(w_f, w_r)
        out = np.zeros(self.n)
        ok = self.z_cols >= 0
        out[self.z_cols[ok]] = grad[ok]
        if self.all_feet:  # forces of swing feet stay decoupled
            out[self.iF] *= on[:, None]
        return out

    def reach_slack(self, d: np.ndarray) -> float:
        """Total slack of the softened reachability rows in a QP solution ``d`` (0 if hard)."""
        if self.soft_reach is None:
            return 0.0
        return float(np.sum(d[self.isr]))

    def unpack(self, traj: Trajectory, d: np.ndarray) -> tuple[Trajectory, np.ndarray]:
        """New trajectory ``(X^j + dX, U^j + dU)`` and the trust-region slacks [N+1, 3]."""
        X = traj.X + d[self.ix]
        F = traj.forces.copy()
        dF = d[self.iF]
        if self.all_feet:  # swing feet keep their (zero) force
            dF = dF * self.ocp.active[self.act_k, self.act_i][:, None]
        F[self.act_k, self.act_i] += dF
        return Trajectory(X=X, U=F.reshape(self.N, -1)), d[self.it]

    def rebind(self, ocp: CentroidalOCP) -> QpLayout:
        """This layout for another problem of the same structure (same N, n_f and terminal
        option; the same contact schedule unless ``all_feet``): no index is recomputed."""
        same = (
            ocp.n_knots == self.N
            and ocp.n_feet == self.n_f
            and (ocp.terminal_weight is not None) == self.terminal
            and (self.all_feet or np.array_equal(ocp.active, self.ocp.active))
        )
        if not same:
            raise ValueError("rebind: the problem does not have this layout's structure")
        out = copy.copy(self)
        out.ocp = ocp
        return out

    def shift_duals(self, z: np.ndarray, knots: int) -> np.ndarray:
        """Inequality multipliers [m] moved ``knots`` knots earlier (receding horizon, all-feet
        layout): the rows of knot k take those of knot k + knots; the last knots get zeros."""
        if not self.all_feet:
            raise ValueError("shift_duals needs the all-feet layout (one row block per knot)")
        out = np.zeros_like(z)
        groups = [self.row_fric, self.row_reach]
        if self.row_fz is not None:
            groups.append(self.row_fz)
        for rows in groups:
            blocks = rows.reshape(self.N, -1)  # knot-major: every knot has n_f feet
            out[blocks[: self.N - knots]] = z[blocks[knots:]]
        return out

    def dynamics_duals(self, y: np.ndarray) -> np.ndarray:
        """Multipliers of the linearized dynamics rows [N, 9]."""
        return y[9 : 9 + 9 * self.N].reshape(self.N, 9)

    def friction_rows(self) -> np.ndarray:
        """Row indices [n_act, 5] of the friction constraints, with ``act_k``/``act_i``."""
        return self.row_fric


def _state_jacobian_pattern() -> tuple[np.ndarray, np.ndarray]:
    """Structural nonzeros of A_k = d x+ / d x: identity, c-l block, kappa-c block."""
    rows = list(range(9)) + [0, 1, 2]
    cols = list(range(9)) + [3, 4, 5]
    for r in range(6, 9):
        for c in range(3):
            rows.append(r)
            cols.append(c)
    return np.array(rows), np.array(cols)
