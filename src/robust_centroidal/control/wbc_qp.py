"""The whole-body QP of one control step as tasks and constraints (TSID's vocabulary).

The decision vector is ``x = (a, f)``: generalized accelerations [nv] (free-flyer first) and the
world-frame forces [3 n_c] of the stance feet. A **task** is a weighted least-squares term

    1/2 || J x[cols] - r ||^2_W        (W = diag(w), or a scalar weight)

given by its columns ``cols`` (a slice of ``x``), its Jacobian ``J`` (None: the identity on
``cols``), its reference ``r`` and its weight ``w`` (:class:`TaskTerm`); it adds ``J' W J`` to the
Hessian and ``-J' W r`` to the gradient. A **constraint** owns a block of rows of the QP: an
equality ``A x = b`` or an inequality ``l <= C x <= u``; it fills its rows and bounds at every step
(:meth:`Constraint.fill`). A new task or constraint (e.g. a backed-off friction cone) is one more
object in the lists of :func:`default_tasks` / :func:`default_constraints`.

Every task and constraint reads the step's quantities from one :class:`StepTerms` (model terms
of Pinocchio at the measured state, references of the step, the force demand, the stance set).

What is the same at every step of one stance set is made once per workspace, not per step:
the Hessian of the identity terms (``J`` None) and the regularization, and the rows a
constraint writes in :meth:`Constraint.setup` (the friction pyramid's). So an identity term's
columns and weight may depend on the workspace, not on the step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..qp import DenseQpProblem, QpBackend, QpResult, QpSettings, make_dense_backend
from .mpc_problem import capture_point_offset


@dataclass(eq=False)
class StepTerms:
    """The quantities of one step that tasks and constraints read (shapes for ``n_f`` feet).

    ``s``: control step; ``q`` [nq], ``v`` [nv]: measured state; ``M`` [nv, nv], ``h`` [nv]:
    mass matrix and nonlinear effects; ``J`` [n_f, 3, nv], ``drift`` [n_f, 3], ``pos`` [n_f, 3]:
    foot Jacobians, ``dJ v`` and positions (LOCAL_WORLD_ALIGNED); ``x_hat`` [9]: measured
    centroidal state; ``rot`` [3, 3]: base rotation; ``f_des`` [3 n_f]: the force demand;
    ``foot_shift`` [n_f, 2] or None (see ``WbcController.track_policy``); ``Jc`` [3 n_c, nv]: the
    stance Jacobian; ``contact_rows`` [r, nv] and ``contact_rhs`` [r]: the stance-foot rows;
    ``backoffs`` [n_f, 5]: the step's friction back-offs (:class:`BackedOffPyramid`), or None.
    """

    s: int
    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    drift: np.ndarray
    pos: np.ndarray
    x_hat: np.ndarray
    rot: np.ndarray
    f_des: np.ndarray
    foot_shift: np.ndarray | None
    Jc: np.ndarray
    contact_rows: np.ndarray
    contact_rhs: np.ndarray
    backoffs: np.ndarray | None = None


@dataclass(eq=False, slots=True)
class TaskTerm:
    """One task's term: ``1/2 || J x[cols] - r ||^2_w`` (``J`` None: identity; ``w`` a scalar
    or one weight per row of ``r``)."""

    cols: slice
    J: np.ndarray | None
    r: np.ndarray
    w: float | np.ndarray


class Task(Protocol):
    """A cost term of the QP (module docstring); None: inactive at this step."""

    name: str

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm | None: ...


class Constraint(Protocol):
    """Rows of the QP (module docstring): ``equality`` rows of ``A x = b`` or inequality rows
    ``l <= C x <= u``; ``n_rows`` for a workspace, ``setup`` once per workspace (what does not
    change between steps), ``fill`` at every step (the rest)."""

    name: str
    equality: bool

    def n_rows(self, ws: QpWorkspace) -> int: ...

    def setup(self, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, ws: QpWorkspace) -> None:
        """Write the entries of the rows and bounds that are the same at every step."""
        ...

    def fill(
        self, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, t: StepTerms, ws: QpWorkspace
    ) -> None:
        """Write the rows [k, n] and their bounds [k] (equalities: ``lo`` is ``hi`` is ``b``)."""
        ...


class QpWorkspace:
    """The QP of one stance set: its sizes, constraint row blocks, arrays and solver (one per
    stance set and number of stance-foot rows, reused at every step; its dense backend keeps
    the previous solution's active set as the warm start of the next)."""

    def __init__(
        self,
        stance: tuple[int, ...],
        n_f: int,
        nv: int,
        tasks: list[Task],
        constraints: list[Constraint],
        solver: str,
        settings: QpSettings,
        n_contact_rows: int | None = None,
    ) -> None:
        self.stance = stance
        self.swing = tuple(i for i in range(n_f) if i not in stance)
        self.stance_index, self.swing_index = np.array(stance, int), np.array(self.swing, int)
        #: entries of the stance feet's forces in a [3 n_f] force vector
        self.rows = np.array([3 * i + a for i in stance for a in range(3)], dtype=int)
        self.nv, self.nc = nv, len(stance)
        self.n = nv + 3 * self.nc
        self.n_contact_rows = 3 * self.nc if n_contact_rows is None else n_contact_rows
        self.tasks, self.constraints = tasks, constraints
        self.blocks: list[tuple[Constraint, slice]] = []
        sizes = {True: 0, False: 0}
        for c in constraints:
            k = c.n_rows(self)
            self.blocks.append((c, slice(sizes[c.equality], sizes[c.equality] + k)))
            sizes[c.equality] += k
        self.n_eq, self.n_in = sizes[True], sizes[False]
        n_rows = self.n_eq + self.n_in
        self.H = np.zeros((self.n, self.n))
        self.g = np.zeros(self.n)
        # the rows and bounds stacked, equalities first (DAQP's form); A, b, C, l, u are views
        self.rows_all = np.zeros((n_rows, self.n))
        self.upper, self.lower = np.full(n_rows, np.inf), np.full(n_rows, -np.inf)
        self.A, self.C = self.rows_all[: self.n_eq], self.rows_all[self.n_eq :]
        self.b = self.upper[: self.n_eq]
        self.l, self.u = self.lower[self.n_eq :], self.upper[self.n_eq :]  # noqa: E741
        # every constraint's row and bound views, made once (the arrays are reused)
        self.views = []
        for con, rows in self.blocks:
            if con.equality:
                self.views.append((con, self.A[rows], self.b[rows], self.b[rows]))
            else:
                self.views.append((con, self.C[rows], self.l[rows], self.u[rows]))
        for con, rows, lo, hi in self.views:
            con.setup(rows, lo, hi, self)
        self._H0: np.ndarray | None = None  # the Hessian's constant part (module docstring)
        self._regularization = np.nan
        self.settings = settings
        self.backend: QpBackend = make_dense_backend(solver)
        self.result: QpResult | None = None
        #: the task terms of the last assembly (for checks and diagnostics)
        self.last_terms: list[TaskTerm] = []

    def assemble(self, t: StepTerms, regularization: float) -> None:
        """Fill the cost from the tasks (plus ``regularization`` times the identity) and the
        rows from the constraints."""
        terms = [term for task in self.tasks if (term := task.term(t, self)) is not None]
        self.last_terms = terms
        if self._H0 is None or regularization != self._regularization:
            self._H0 = self._constant_hessian(terms, regularization)
            self._regularization = regularization
        H, g = self.H, self.g
        np.copyto(H, self._H0)
        g.fill(0.0)
        for term in terms:
            c, w, J = term.cols, term.w, term.J
            if J is None:
                g[c] -= w * term.r
            else:
                WJ = (w[:, None] * J) if isinstance(w, np.ndarray) else w * J
                H[c, c] += J.T @ WJ
                g[c] -= WJ.T @ term.r
        for con, rows, lo, hi in self.views:
            con.fill(rows, lo, hi, t, self)
        self.lower[: self.n_eq] = self.b  # an equality's two bounds

    def _constant_hessian(self, terms: list[TaskTerm], regularization: float) -> np.ndarray:
        """``regularization`` times the identity plus the identity terms' weights on their
        diagonals (the part of H that is the same at every step of this workspace)."""
        H0 = np.zeros((self.n, self.n))
        diagonal = H0.reshape(-1)[:: self.n + 1]  # a view
        diagonal[:] = regularization
        for term in terms:
            if term.J is None:
                diagonal[term.cols] += term.w
        return H0

    def solve(self) -> QpResult:
        """Solve the assembled QP with the workspace's backend."""
        problem = DenseQpProblem(
            self.H, self.g, self.A, self.b, self.C, self.l, self.u,
            (self.rows_all, self.upper, self.lower),
        )  # fmt: skip
        self.result = self.backend.solve(problem, self.settings)
        return self.result


# --------------------------------------------------------------------------------------------
# tasks
# --------------------------------------------------------------------------------------------


_BASE_ANGULAR = slice(3, 6)  # the free-flyer's angular acceleration in x


@dataclass(frozen=True)
class BaseOrientationTask:
    """``omega_dot -> alpha_ref + kp log3(R_ref R') + kd (omega_ref - omega)`` (world frame); the
    free-flyer's ``a[3:6]`` is ``R' omega_dot``. References: ``tracks.base_*``."""

    tracks: object
    weight: float
    kp: float
    kd: float
    name: str = "base_orientation"

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm:
        import pinocchio as pin

        tr, rot, rot_t, s = self.tracks, t.rot, t.rot.T, t.s
        alpha = tr.base_alpha[s] + self.kd * (tr.base_omega[s] - rot @ t.v[3:6])
        alpha += self.kp * pin.log3(tr.base_rot[s] @ rot_t)
        return TaskTerm(_BASE_ANGULAR, None, rot_t @ alpha, self.weight)


@dataclass(frozen=True)
class PostureTask:
    """Joint accelerations toward a PD on the plan's joint trajectory (low weight)."""

    tracks: object
    weight: float
    kp: float
    kd: float
    name: str = "posture"

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm:
        tr, s = self.tracks, t.s
        a = (
            tr.joint_a[s]
            + self.kp * (tr.joint_q[s] - t.q[7:])
            + self.kd * (tr.joint_v[s] - t.v[6:])
        )
        return TaskTerm(slice(6, ws.nv), None, a, self.weight)


@dataclass(frozen=True)
class SwingFootTask:
    """``J a + dJ v -> a_ref + kp (p_ref - p) + kd (v_ref - J v)`` on the plan's swing
    trajectories, the target shifted horizontally as the swing proceeds: by ``t.foot_shift``
    (adapted footholds) or else by the capture-point rule
    :func:`~.mpc_problem.capture_point_offset`, uncapped, with the plan's CoM height: gain
    ``adaptation`` times ``(c - c_ref) + sqrt(z_ref / g) (cdot - cdot_ref)`` (0: none)."""

    tracks: object
    weight: float
    kp: float
    kd: float
    adaptation: float
    mass: float
    g: float
    name: str = "swing_feet"

    def __post_init__(self) -> None:
        # the share of the shift [S, n_f]: smoothstep of the swing's progress, all of it for
        # a late touch-down (a foot the plan has in stance)
        tr = self.tracks
        phi = np.where(tr.stance, 1.0, tr.swing_phase)
        object.__setattr__(self, "blend", phi * phi * (3.0 - 2.0 * phi))
        # the feet's references [S, 3, n_f, 3] (position, velocity, acceleration): one index
        refs = np.stack([tr.foot_pos, tr.foot_vel, tr.foot_acc], axis=1)
        object.__setattr__(self, "refs", refs)

    def _shift(self, t: StepTerms, ws: QpWorkspace) -> np.ndarray | None:
        if t.foot_shift is not None:
            return np.asarray(t.foot_shift)[ws.swing_index]
        if not self.adaptation:
            return None
        ref, x, m = self.tracks.state[t.s], t.x_hat, self.mass
        return capture_point_offset(
            x[3:6] / m, ref[3:6] / m, ref[2], self.g, self.adaptation, np.inf, x[:2] - ref[:2]
        )

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm | None:
        if not ws.swing:
            return None
        s, sw, nv = t.s, ws.swing_index, ws.nv
        Js = t.J[sw]  # [m, 3, nv]
        target, vel, acc = self.refs[s][:, sw]  # a copy (an index array)
        shift = self._shift(t, ws)
        if shift is not None:
            target[:, :2] += self.blend[s, sw][:, None] * shift
        a = acc + self.kp * (target - t.pos[sw])
        a += self.kd * (vel - Js @ t.v) - t.drift[sw]
        return TaskTerm(slice(0, nv), Js.reshape(-1, nv), a.ravel(), self.weight)


@dataclass(frozen=True)
class ForceTask:
    """The stance feet's forces toward the demand ``f_des`` (the plan's or the MPC's policy)."""

    weight: float
    name: str = "forces"

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm | None:
        if not ws.stance:
            return None
        return TaskTerm(slice(ws.nv, ws.n), None, t.f_des[ws.rows], self.weight)


@dataclass(frozen=True)
class MomentumRateTask:
    """The net wrench of ``f`` about the CoM (by the unactuated rows, the centroidal momentum
    rate) toward that of ``f_des``: weights (horizontal, horizontal, vertical) on the net force,
    ``angular`` on the net torque."""

    linear: float
    vertical: float
    angular: float
    name: str = "momentum_rate"

    def __post_init__(self) -> None:
        w = np.array([self.linear, self.linear, self.vertical] + [self.angular] * 3)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "_maps", {})

    def _map(self, nc: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The wrench map [6, 3 nc] of ``nc`` feet with its constant entries, the flat indices
        of its lever-arm entries, the entries of ``r`` [nc, 3] (flat) they take and their signs
        (the rows ``[I ...; skew(r_i) ...]``)."""
        if nc not in self._maps:
            W = np.zeros((6, nc, 3))
            W[0, :, 0] = W[1, :, 1] = W[2, :, 2] = 1.0
            # (row, column axis, r axis, sign) of skew(r): its rows r x f
            skew = [(3, 1, 2, -1), (3, 2, 1, 1), (4, 0, 2, 1), (4, 2, 0, -1), (5, 0, 1, -1),
                    (5, 1, 0, 1)]  # fmt: skip
            foot = np.arange(nc)
            flat = [row * 3 * nc + 3 * foot + col for row, col, _, _ in skew]
            src = [3 * foot + axis for _, _, axis, _ in skew]
            sign = [np.full(nc, float(sg)) for *_, sg in skew]
            self._maps[nc] = (W.reshape(6, 3 * nc), *map(np.concatenate, (flat, src, sign)))
        return self._maps[nc]

    def term(self, t: StepTerms, ws: QpWorkspace) -> TaskTerm | None:
        if not ws.stance:
            return None
        template, flat, src, sign = self._map(ws.nc)
        W = template.copy()  # the wrench map [net force; sum (p_i - c) x f_i]
        r = t.pos[ws.stance_index] - t.x_hat[:3]  # [n_c, 3]
        W.flat[flat] = r.reshape(-1)[src] * sign
        return TaskTerm(slice(ws.nv, ws.n), W, W @ t.f_des[ws.rows], self.weights)


# --------------------------------------------------------------------------------------------
# constraints
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FloatingBaseDynamics:
    """The 6 unactuated rows of ``M a + h = S' tau + J_C' f``: ``M_u a - J_u' f = -h_u``."""

    name: str = "floating_base_dynamics"
    equality: bool = True

    def n_rows(self, ws: QpWorkspace) -> int:
        return 6

    def setup(self, rows, lo, hi, ws: QpWorkspace) -> None:
        pass

    def fill(self, rows, lo, hi, t: StepTerms, ws: QpWorkspace) -> None:
        rows[:, : ws.nv] = t.M[:6]
        np.negative(t.Jc[:, :6].T, out=rows[:, ws.nv :])
        np.negative(t.h[:6], out=lo)


@dataclass(frozen=True)
class StanceContact:
    """Stance feet do not accelerate: ``J_C a = -(dJ v + k_c J_C v)``, or its row basis where
    ``J_C`` is rank-deficient (``t.contact_rows``, ``t.contact_rhs``)."""

    name: str = "stance_contact"
    equality: bool = True

    def n_rows(self, ws: QpWorkspace) -> int:
        return ws.n_contact_rows

    def setup(self, rows, lo, hi, ws: QpWorkspace) -> None:
        pass

    def fill(self, rows, lo, hi, t: StepTerms, ws: QpWorkspace) -> None:
        rows[:, : ws.nv] = t.contact_rows
        lo[:] = t.contact_rhs


@dataclass(frozen=True)
class FrictionPyramid:
    """The friction pyramid of every stance foot with ``f_z >= f_min``: ``G f_i <= (0, 0, 0, 0,
    -f_min)`` with ``G`` the faces at ``mu``
    (:func:`~robust_centroidal.centroidal.problem.friction_faces`; world frame, flat ground)."""

    mu: float
    min_normal_force: float
    name: str = "friction_pyramid"
    equality: bool = False

    def __post_init__(self) -> None:
        from ..centroidal.problem import friction_faces

        object.__setattr__(self, "faces", friction_faces(self.mu))  # [5, 3]

    def n_rows(self, ws: QpWorkspace) -> int:
        return 5 * ws.nc

    def setup(self, rows, lo, hi, ws: QpWorkspace) -> None:
        for j in range(ws.nc):
            rows[5 * j : 5 * j + 5, ws.nv + 3 * j : ws.nv + 3 * j + 3] = self.faces
        hi[:] = 0.0
        hi[4::5] = -self.min_normal_force

    def fill(self, rows, lo, hi, t: StepTerms, ws: QpWorkspace) -> None:
        pass  # the same rows and bounds at every step (``setup``)


@dataclass(frozen=True)
class BackedOffPyramid(FrictionPyramid):
    """The friction pyramid tightened by the step's back-offs ``eta = t.backoffs`` [n_f, 5]:
    ``G f_i <= -eta_i`` for the lateral faces and ``f_z >= max(f_min, eta_i5)`` (the robust
    set of a stochastic plan, 12b: ``g v <= -eta``, here on the commanded force itself, so
    that the policy's feedback ``K (x - s)`` stays in it too; or a fixed margin in N). The rows
    are :class:`FrictionPyramid`'s; only the bounds move with the step."""

    name: str = "backed_off_friction_pyramid"

    def fill(self, rows, lo, hi, t: StepTerms, ws: QpWorkspace) -> None:
        eta = np.asarray(t.backoffs)[ws.stance_index]  # [n_c, 5]
        bounds = -eta
        bounds[:, 4] = -np.maximum(self.min_normal_force, eta[:, 4])
        hi[:] = bounds.ravel()


@dataclass(frozen=True, eq=False)
class TorqueLimits:
    """``-tau_max <= M_a a + h_a - J_a' f <= tau_max`` on the actuated rows [nv - 6]."""

    tau_max: np.ndarray
    name: str = "torque_limits"
    equality: bool = False

    def n_rows(self, ws: QpWorkspace) -> int:
        return ws.nv - 6

    def setup(self, rows, lo, hi, ws: QpWorkspace) -> None:
        pass

    def __post_init__(self) -> None:
        object.__setattr__(self, "_lower", -self.tau_max)

    def fill(self, rows, lo, hi, t: StepTerms, ws: QpWorkspace) -> None:
        h = t.h[6:]
        rows[:, : ws.nv] = t.M[6:]
        np.negative(t.Jc[:, 6:].T, out=rows[:, ws.nv :])
        np.subtract(self._lower, h, out=lo)
        np.subtract(self.tau_max, h, out=hi)
