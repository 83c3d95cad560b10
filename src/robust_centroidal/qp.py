"""Convex QP solvers behind one protocol: sparse problems (the planners' and the MPC's) and
small dense ones (the whole-body controller's).

A sparse :class:`QpProblem` is

    minimize    1/2 x' P x + q' x
    subject to  A x = b,    g_lo <= G x <= g_hi,    x_lo <= x <= x_hi

with ``P``, ``A``, ``G`` scipy CSC matrices (``P`` upper-triangular or full, symmetric); a
:class:`DenseQpProblem` is the same problem without variable bounds, with dense arrays. A backend
has one method, ``solve(problem, settings) -> QpResult``; one backend object keeps its solver
between calls, so a sequence of problems of one structure reuses the factorization pattern
(sparse) or the active set (dense, warm start). Sparse backends (:data:`BACKENDS`): ``piqp``
(default; proximal interior point, the reference) and ``clarabel`` (interior point, conic form).
Dense backends (:data:`DENSE_BACKENDS`): ``daqp`` (dual active set, warm-started with the
previous solve's active set; deterministic) and ``piqp`` (PIQP's dense interior point, the
reference). Solvers are imported lazily. Every solve returns a :class:`QpResult` with a
:class:`QpStatus`; nothing raises for an infeasible or unsolved problem.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import require_extra
from .validation import Choice, Integer, Number, Section, check_choice, setting

if TYPE_CHECKING:  # imported where a problem is built or solved: configuration reads this module
    import scipy.sparse as sp


class QpStatus(enum.Enum):
    SOLVED = "solved"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    DUAL_INFEASIBLE = "dual_infeasible"
    MAX_ITER = "max_iterations"
    NUMERICAL_ERROR = "numerical_error"


@dataclass
class QpProblem:
    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    G: sp.csc_matrix
    g_lo: np.ndarray
    g_hi: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    #: largest number of variables of one stage (knot) of a stage-wise ordered problem
    stage_size: int = 0
    #: ``P`` holds its upper triangle only (with a fixed pattern), e.g. a diagonal
    P_upper: bool = False
    #: stage-wise structure (optimal-control form) for the backends that exploit it: the first
    #: column of every stage [n_stages + 1] (the last entry ``n``) and the number of state
    #: variables at the start of every stage [n_stages]; None: no such structure
    stage_starts: np.ndarray | None = None
    stage_states: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.q.shape[0])


@dataclass
class QpResult:
    """Primal solution ``x`` and multipliers.

    ``y``: of ``A x = b``; ``z``: of ``G x`` (positive on the upper side, negative on the lower
    side); ``z_box``: of the variable bounds (same sign rule).
    """

    status: QpStatus
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    z_box: np.ndarray
    iterations: int
    solve_time_s: float


#: PIQP's KKT factorizations (``QpSettings.kkt_solver``).
KKT_SOLVERS = ("auto", "sparse_multistage", "sparse_ldlt")


def _backend_name(name: str, value: object) -> object:
    return check_choice(name, value, sorted(BACKENDS))  # BACKENDS: defined with the backends


@dataclass(frozen=True)
class QpSettings(Section):
    """Solver accuracy and limits (config section ``scp.qp``)."""

    section = "scp.qp"

    solver: str = setting("piqp", _backend_name)
    eps_abs: float = setting(1e-9, Number(0.0, 1.0, lo_open=True, hi_open=True))
    eps_rel: float = setting(1e-10, Number(0.0, 1.0, hi_open=True))
    max_iter: int = setting(200, Integer(1))
    #: PIQP's KKT factorization: ``sparse_multistage`` exploits the stage-wise (block-banded)
    #: variable order of the SCP subproblem; ``sparse_ldlt`` is the general sparse LDL'; ``auto``
    #: takes multistage for problems with large stages (the lifted covariance variables) only.
    kkt_solver: str = setting("auto", Choice(KKT_SOLVERS))


@dataclass
class DenseQpProblem:
    """``minimize 1/2 x'Hx + g'x  s.t.  A x = b,  l <= C x <= u`` with dense arrays: ``H``
    [n, n] symmetric, ``g`` [n], ``A`` [p, n], ``b`` [p], ``C`` [m, n], ``l``, ``u`` [m]
    (infinite entries: no bound). A :class:`QpResult` of it has ``y`` [p], ``z`` [m] and an
    empty ``z_box``."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - the usual name
    u: np.ndarray
    #: ``([A; C], [b; u], [b; l])``, the rows and bounds stacked with the equalities first (the
    #: form DAQP takes), where the caller keeps them so (then ``A``, ``C`` and the bounds are
    #: views of these); None: the backend stacks them
    stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return int(self.g.shape[0])

    def as_sparse(self) -> QpProblem:
        """The same problem as a :class:`QpProblem` (no variable bounds), e.g. for a sparse
        backend or :func:`kkt_residuals`."""
        import scipy.sparse as sp

        inf = np.full(self.n, np.inf)
        csc = sp.csc_matrix
        return QpProblem(
            csc(self.H), self.g, csc(self.A), self.b, csc(self.C), self.l, self.u, -inf, inf
        )


class QpBackend(Protocol):
    """A QP solver kept between solves (see the module docstring)."""

    def solve(self, problem: Any, settings: QpSettings) -> QpResult: ...


def _failed(problem: QpProblem, status: QpStatus, iters: int, t: float) -> QpResult:
    nan = np.full
    return QpResult(
        status,
        nan(problem.n, np.nan),
        nan(problem.A.shape[0], np.nan),
        nan(problem.G.shape[0], np.nan),
        nan(problem.n, np.nan),
        iters,
        t,
    )


class PiqpBackend:
    """PIQP sparse solver (default).

    One backend object keeps its PIQP solver between calls: a problem with the same sparsity
    pattern as the previous one (the SCP's subproblems) is passed to ``update`` and reuses the
    symbolic factorization, instead of a new ``setup``.
    """

    def __init__(self) -> None:
        self._solver = None
        self._signature: tuple | None = None

    @staticmethod
    def _pattern(problem: QpProblem, kkt: str) -> tuple:
        return (
            kkt,
            problem.n,
            problem.P.nnz,
            problem.A.shape,
            problem.A.nnz,
            problem.G.shape,
            problem.G.nnz,
        )

    def solve(self, problem: QpProblem, settings: QpSettings) -> QpResult:
        import piqp
        import scipy.sparse as sp

        t0 = time.perf_counter()
        kkt = settings.kkt_solver
        if kkt == "auto":
            kkt = "sparse_multistage" if problem.stage_size > 30 else "sparse_ldlt"
        P = problem.P if problem.P_upper else sp.triu(problem.P, format="csc")
        args = (
            problem.q,
            problem.A,
            problem.b,
            problem.G,
            problem.g_lo,
            problem.g_hi,
            problem.x_lo,
            problem.x_hi,
        )
        signature = self._pattern(problem, kkt) + (settings,)
        solver = self._solver
        if solver is not None and signature == self._signature:
            solver.update(P, *args)
        else:
            solver = piqp.SparseSolver()
            s = solver.settings
            s.eps_abs = settings.eps_abs
            s.eps_rel = settings.eps_rel
            s.max_iter = settings.max_iter
            s.verbose = False
            s.compute_timings = False
            s.kkt_solver = getattr(piqp.KKTSolver, kkt)
            solver.setup(P, *args)
            self._solver, self._signature = solver, signature
        status = solver.solve()
        elapsed = time.perf_counter() - t0
        res = solver.result
        iters = int(res.info.iter)
        qs = _piqp_status(status)
        if qs is not QpStatus.SOLVED:
            return _failed(problem, qs, iters, elapsed)
        z = np.asarray(res.z_u) - np.asarray(res.z_l)
        z_box = np.asarray(res.z_bu) - np.asarray(res.z_bl)
        return QpResult(qs, np.array(res.x), np.array(res.y), z, z_box, iters, elapsed)


class ClarabelBackend:
    """Clarabel interior-point solver; the QP in conic form (zero and nonnegative cones)."""

    def solve(self, problem: QpProblem, settings: QpSettings) -> QpResult:
        import clarabel
        import scipy.sparse as sp

        t0 = time.perf_counter()
        n = problem.n
        eye = sp.identity(n, format="csc")
        fin_hi = np.isfinite(problem.g_hi)
        fin_lo = np.isfinite(problem.g_lo)
        bfin_hi = np.isfinite(problem.x_hi)
        bfin_lo = np.isfinite(problem.x_lo)
        blocks = [
            problem.A,
            problem.G[fin_hi],
            -problem.G[fin_lo],
            eye[bfin_hi],
            -eye[bfin_lo],
        ]
        rhs = [
            problem.b,
            problem.g_hi[fin_hi],
            -problem.g_lo[fin_lo],
            problem.x_hi[bfin_hi],
            -problem.x_lo[bfin_lo],
        ]
        Ac = sp.vstack(blocks, format="csc")
        bc = np.concatenate(rhs)
        m_eq = problem.A.shape[0]
        cones = [clarabel.ZeroConeT(m_eq), clarabel.NonnegativeConeT(Ac.shape[0] - m_eq)]
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.tol_gap_abs = settings.eps_abs
        s.tol_gap_rel = settings.eps_rel
        s.tol_feas = settings.eps_abs
        s.max_iter = settings.max_iter
        solver = clarabel.DefaultSolver(
            sp.triu(problem.P, format="csc"), problem.q, Ac, bc, cones, s
        )
        sol = solver.solve()
        elapsed = time.perf_counter() - t0
        name = str(sol.status)
        iters = int(sol.iterations)
        if "Solved" not in name or "Almost" in name:
            qs = {
                "PrimalInfeasible": QpStatus.PRIMAL_INFEASIBLE,
                "DualInfeasible": QpStatus.DUAL_INFEASIBLE,
                "MaxIterations": QpStatus.MAX_ITER,
            }.get(name, QpStatus.NUMERICAL_ERROR)
            return _failed(problem, qs, iters, elapsed)
        zc = np.asarray(sol.z)
        # Clarabel's dual of A x + s = b is y with the Lagrangian x'(A'y); PIQP's sign: A'y too.
        y = zc[:m_eq]
        off = m_eq
        z = np.zeros(problem.G.shape[0])
        k = int(fin_hi.sum())
        z[fin_hi] += zc[off : off + k]
        off += k
        k = int(fin_lo.sum())
        z[fin_lo] -= zc[off : off + k]
        off += k
        z_box = np.zeros(n)
        k = int(bfin_hi.sum())
        z_box[bfin_hi] += zc[off : off + k]
        off += k
        k = int(bfin_lo.sum())
        z_box[bfin_lo] -= zc[off : off + k]
        return QpResult(QpStatus.SOLVED, np.array(sol.x), y, z, z_box, iters, elapsed)


class HpipmBackend:
    """HPIPM (Riccati-based interior point) through casadi's ``conic`` interface, for problems
    with a stage-wise structure (``QpProblem.stage_starts``, ``stage_states``).

    Stage ``k`` holds ``x_k`` (its first ``stage_states[k]`` columns) and ``u_k`` (the others);
    an equality row with columns in stages ``k`` and ``k + 1`` whose stage-``k+1`` part is one
    state column is a dynamics row of that state; every other row lies in one stage. casadi's
    interface wants no controls in the last stage, so those become states of an augmented last
    stage driven by as many new controls of the stage before (``u_N = w_{N-1}``, exact: ``w``
    has no cost and its multipliers are dropped). The row permutation and the data maps are set
    up once per sparsity pattern; a solve scatters the values and calls the solver. Needs
    ``casadi`` (the ``hpipm`` extra). Infinite bounds become +-1e8 (casadi's ``inf``).
    """

    def __init__(self) -> None:
        require_extra("hpipm", "the QP solver hpipm")
        self._signature: tuple | None = None

    def _setup(self, p: QpProblem, settings: QpSettings) -> None:
        import casadi as ca
        import scipy.sparse as sp

        if p.stage_starts is None or p.stage_states is None:
            raise ValueError("hpipm needs a stage-wise QpProblem (stage_starts, stage_states)")
        starts, nx = np.asarray(p.stage_starts), np.asarray(p.stage_states)
        N = nx.size - 1
        nu = np.diff(starts) - nx
        n_w = int(nu[N])  # controls of the last stage: states of the augmented last stage
        n = p.n
        col = np.arange(n) + np.where(np.arange(n) >= starts[N], n_w, 0)  # old -> new column
        w_cols = starts[N] + np.arange(n_w)  # new columns of w_{N-1}
        uN = starts[N] + nx[N] + np.arange(n_w)  # old columns of u_N
        A, G = p.A.tocsr(), p.G.tocsr()
        stage = np.searchsorted(starts, np.arange(n), side="right") - 1
        rows_lo, rows_hi = np.zeros(A.shape[0], int), np.zeros(A.shape[0], int)
        for r in range(A.shape[0]):
            st = stage[A.indices[A.indptr[r] : A.indptr[r + 1]]]
            rows_lo[r], rows_hi[r] = st.min(), st.max()
        g_stage = np.array([stage[G.indices[G.indptr[r]]] for r in range(G.shape[0])], int)
        m_a, m_g = A.shape[0], G.shape[0]
        order = []  # rows of [A; G; w rows] in casadi's order
        for k in range(N + 1):
            if k < N:
                gap = np.flatnonzero((rows_lo == k) & (rows_hi == k + 1))
                gap_state = [A.indices[A.indptr[r] : A.indptr[r + 1]].max() for r in gap]
                order.append(gap[np.argsort(gap_state)])
                if k == N - 1:
                    order.append(m_a + m_g + np.arange(n_w))
            order.append(np.flatnonzero((rows_lo == k) & (rows_hi == k)))
            order.append(m_a + np.flatnonzero(g_stage == k))
        order = np.concatenate(order)
        ng = [
            int(np.sum((rows_lo == k) & (rows_hi == k)) + np.sum(g_stage == k))
            for k in range(N + 1)
        ]
        # the combined matrix [A; G; u_N - w = 0] in the new columns, rows in casadi's order
        Ac, Gc = p.A.tocoo(), p.G.tocoo()  # the data order of the solves' CSC matrices
        w_rows = np.arange(n_w)
        rows = np.concatenate([Ac.row, m_a + Gc.row, m_a + m_g + w_rows, m_a + m_g + w_rows])
        cols = np.concatenate([col[Ac.col], col[Gc.col], col[uN], w_cols])
        where = np.empty(order.size, int)
        where[order] = np.arange(order.size)
        slot = np.arange(rows.size, dtype=float) + 1.0
        M = sp.csc_matrix((slot, (where[rows], cols)), shape=(order.size, n + n_w))
        self._M_perm = M.data.astype(int) - 1
        self._M_sp = ca.Sparsity(M.shape[0], M.shape[1], M.indptr.tolist(), M.indices.tolist())
        Pc = (p.P if p.P_upper else sp.triu(p.P)).tocoo()
        off = Pc.row != Pc.col
        Hr = np.concatenate([col[Pc.row], col[Pc.col][off]])
        Hc = np.concatenate([col[Pc.col], col[Pc.row][off]])
        Hm = sp.csc_matrix((np.arange(Hr.size) + 1.0, (Hr, Hc)), shape=(n + n_w,) * 2)
        self._H_perm = Hm.data.astype(int) - 1
        self._H_off = off
        self._H_sp = ca.Sparsity(Hm.shape[0], Hm.shape[1], Hm.indptr.tolist(), Hm.indices.tolist())
        self._order, self._col, self._n_w, self._m = order, col, n_w, (m_a, m_g)
        nx_c = [int(v) for v in nx[:N]] + [int(nx[N] + n_w)]
        nu_c = [int(v) for v in nu[: N - 1]] + [int(nu[N - 1] + n_w), 0]
        tol = settings.eps_abs
        opts = {
            "N": int(N), "nx": nx_c, "nu": nu_c, "ng": ng, "error_on_fail": False,
            "hpipm": {"mode": "speed", "iter_max": settings.max_iter, "res_g_max": tol,
                      "res_b_max": tol, "res_d_max": tol, "res_m_max": tol},
        }  # fmt: skip
        self._solver = ca.conic("qp", "hpipm", {"h": self._H_sp, "a": self._M_sp}, opts)

    def solve(self, problem: QpProblem, settings: QpSettings) -> QpResult:
        import casadi as ca
        import scipy.sparse as sp

        t0 = time.perf_counter()
        p = problem
        A, G, P = p.A, p.G, p.P if p.P_upper else sp.triu(p.P, format="csc")
        signature = (p.n, A.shape, G.shape, A.indices.tobytes(), G.indices.tobytes(), settings)
        if signature != self._signature:
            self._setup(p, settings)
            self._signature = signature
        n, n_w, (m_a, m_g), col = p.n, self._n_w, self._m, self._col
        ones = np.ones(2 * n_w)
        ones[n_w:] = -1.0
        Pc = P.tocoo()
        h_vals = np.concatenate([Pc.data, Pc.data[self._H_off]])[self._H_perm]
        m_vals = np.concatenate([A.tocoo().data, G.tocoo().data, ones])[self._M_perm]
        zeros = np.zeros(n_w)
        lba = np.concatenate([p.b, p.g_lo, zeros])[self._order]
        uba = np.concatenate([p.b, p.g_hi, zeros])[self._order]
        g = np.zeros(n + n_w)
        g[col] = p.q
        lbx, ubx = np.full(n + n_w, -np.inf), np.full(n + n_w, np.inf)
        lbx[col], ubx[col] = p.x_lo, p.x_hi
        out = self._solver(
            h=ca.DM(self._H_sp, h_vals), g=g, a=ca.DM(self._M_sp, m_vals),
            lba=lba, uba=uba, lbx=lbx, ubx=ubx,
        )  # fmt: skip
        stats = self._solver.stats()
        elapsed = time.perf_counter() - t0
        iters = int(stats.get("iter_count", -1))
        flag = stats.get("return_status", -1)
        qs = {0: QpStatus.SOLVED, 1: QpStatus.MAX_ITER}.get(flag, QpStatus.NUMERICAL_ERROR)
        if qs is not QpStatus.SOLVED:
            return _failed(p, qs, iters, elapsed)
        lam = np.empty(self._order.size)
        lam[self._order] = np.asarray(out["lam_a"]).ravel()
        x = np.asarray(out["x"]).ravel()[col]
        z_box = np.asarray(out["lam_x"]).ravel()[col]
        return QpResult(qs, x, lam[:m_a], lam[m_a : m_a + m_g], z_box, iters, elapsed)


class PiqpDenseBackend:
    """PIQP's dense interior-point solver for :class:`DenseQpProblem` (no warm start): set up at
    the first solve, updated at the next ones of the same shape and settings."""

    def __init__(self) -> None:
        self._solver = None
        self._signature: tuple | None = None

    def solve(self, problem: DenseQpProblem, settings: QpSettings) -> QpResult:
        import piqp

        t0 = time.perf_counter()
        p = problem
        H, A, C = (np.asfortranarray(M) for M in (p.H, p.A, p.C))
        signature = (p.H.shape, p.A.shape, p.C.shape, settings)
        if self._solver is not None and signature == self._signature:
            self._solver.update(P=H, c=p.g, A=A, b=p.b, G=C, h_l=p.l, h_u=p.u)
        else:
            self._solver = piqp.DenseSolver()
            s = self._solver.settings
            s.eps_abs, s.eps_rel, s.max_iter = settings.eps_abs, settings.eps_rel, settings.max_iter
            s.verbose = False
            self._solver.setup(H, p.g, A, p.b, C, p.l, p.u)
            self._signature = signature
        status = self._solver.solve()
        elapsed = time.perf_counter() - t0
        res = self._solver.result
        iters = int(res.info.iter)
        qs = _piqp_status(status)
        if qs is not QpStatus.SOLVED:
            return _failed_dense(p, qs, iters, elapsed)
        z = np.asarray(res.z_u) - np.asarray(res.z_l)
        return QpResult(qs, np.array(res.x), np.array(res.y), z, np.zeros(0), iters, elapsed)


def _piqp_status(status: object) -> QpStatus:
    """PIQP's status as a :class:`QpStatus` (the one mapping of both PIQP backends)."""
    import piqp

    if not _PIQP_STATUS:  # filled at the first solve: piqp is imported lazily
        _PIQP_STATUS[piqp.Status.PIQP_SOLVED] = QpStatus.SOLVED
        _PIQP_STATUS[piqp.Status.PIQP_PRIMAL_INFEASIBLE] = QpStatus.PRIMAL_INFEASIBLE
        _PIQP_STATUS[piqp.Status.PIQP_DUAL_INFEASIBLE] = QpStatus.DUAL_INFEASIBLE
        _PIQP_STATUS[piqp.Status.PIQP_MAX_ITER_REACHED] = QpStatus.MAX_ITER
    return _PIQP_STATUS.get(status, QpStatus.NUMERICAL_ERROR)


_PIQP_STATUS: dict = {}

#: DAQP's exit flags (its documented codes) as a :class:`QpStatus`; others: numerical error.
_DAQP_STATUS = {1: QpStatus.SOLVED, -1: QpStatus.PRIMAL_INFEASIBLE, -3: QpStatus.DUAL_INFEASIBLE}
_DAQP_ITERATION_LIMIT = -4
#: DAQP's sense flag of an equality row (active and immutable).
_DAQP_EQUALITY = 5


class DaqpBackend:
    """DAQP's dual active-set solver for :class:`DenseQpProblem`, warm-started.

    The first solve (and the first after a failure or a change of shape) sets DAQP up cold; the
    next ones update the data and start from the previous solve's working set, which for a
    sequence of nearby problems (one control step to the next) is usually the optimal one, so a
    solve is one or two iterations. The algorithm has no randomness and no threads: the same
    sequence of problems gives bitwise the same solutions. ``eps_abs`` is DAQP's primal and
    dual tolerance; an active-set solution is exact up to rounding otherwise.
    """

    def __init__(self) -> None:
        self._model = None
        self._signature: tuple | None = None

    def solve(self, problem: DenseQpProblem, settings: QpSettings) -> QpResult:
        import daqp

        t0 = time.perf_counter()
        p = problem
        p_eq = p.b.shape[0]
        if p.stacked is None:
            M = np.concatenate([p.A, p.C])
            upper, lower = np.concatenate([p.b, p.u]), np.concatenate([p.b, p.l])
        else:
            M, upper, lower = p.stacked
        signature = (p.H.shape, p.A.shape, p.C.shape, settings)
        if self._model is not None and self._same(signature):
            self._model.update(H=p.H, f=p.g, A=M, bupper=upper, blower=lower)
        else:
            sense = np.zeros(M.shape[0], dtype=np.int32)
            sense[:p_eq] = _DAQP_EQUALITY
            self._model = daqp.Model()
            self._model.settings = {
                "primal_tol": settings.eps_abs,
                "dual_tol": settings.eps_abs,
                "iter_limit": settings.max_iter,
            }
            self._model.setup(p.H, p.g, M, upper, lower, sense)
            self._signature = signature
        x, _, flag, info = self._model.solve()
        elapsed = time.perf_counter() - t0
        iters = int(info["iterations"])
        qs = QpStatus.MAX_ITER if flag == _DAQP_ITERATION_LIMIT else _DAQP_STATUS.get(flag)
        if qs is not QpStatus.SOLVED:
            self._model, self._signature = None, None  # the next solve starts cold
            return _failed_dense(p, qs or QpStatus.NUMERICAL_ERROR, iters, elapsed)
        lam = np.asarray(info["lam"], dtype=float)
        return QpResult(
            qs, np.asarray(x, float), lam[:p_eq], lam[p_eq:], np.zeros(0), iters, elapsed
        )

    def _same(self, signature: tuple) -> bool:
        """Whether ``signature`` (shapes and settings) is the set-up model's; the settings by
        identity first (the controller passes the same object at every step)."""
        old = self._signature
        if old is None or signature[:3] != old[:3]:
            return False
        return signature[3] is old[3] or signature[3] == old[3]


def _failed_dense(problem: DenseQpProblem, status: QpStatus, iters: int, t: float) -> QpResult:
    nan = np.full
    p = problem
    return QpResult(
        status, nan(p.n, np.nan), nan(p.b.shape[0], np.nan), nan(p.l.shape[0], np.nan),
        np.zeros(0), iters, t,
    )  # fmt: skip


BACKENDS: dict[str, type] = {
    "piqp": PiqpBackend,
    "clarabel": ClarabelBackend,
    "hpipm": HpipmBackend,
}
#: Backends of :class:`DenseQpProblem`.
DENSE_BACKENDS: dict[str, type] = {"daqp": DaqpBackend, "piqp": PiqpDenseBackend}


def make_backend(settings: QpSettings | None = None) -> QpBackend:
    """A sparse backend object for repeated solves (keeps solver state between problems)."""
    return BACKENDS[(settings or QpSettings()).solver]()


def make_dense_backend(name: str) -> QpBackend:
    """A dense backend object (:data:`DENSE_BACKENDS`) for repeated solves."""
    return DENSE_BACKENDS[check_choice("qp solver", name, sorted(DENSE_BACKENDS))]()


def solve_qp(
    problem: QpProblem, settings: QpSettings | None = None, backend: QpBackend | None = None
) -> QpResult:
    """Solve ``problem`` with the backend named in ``settings`` (or the given backend object)."""
    settings = settings or QpSettings()
    backend = backend if backend is not None else make_backend(settings)
    return backend.solve(problem, settings)


def kkt_residuals(problem: QpProblem | DenseQpProblem, result: QpResult) -> dict[str, float]:
    """Max-abs KKT residuals of a QP solution: stationarity, primal feasibility, complementarity.

    Stationarity: P x + q + A' y + G' z + z_box = 0 with the sign rule of :class:`QpResult`.
    """
    if isinstance(problem, DenseQpProblem):
        problem = problem.as_sparse()
    x, y, z, zb = result.x, result.y, result.z, result.z_box
    if zb.size == 0:
        zb = np.zeros_like(x)
    P = problem.P
    Px = P @ x
    if problem.P_upper:  # only the upper triangle is stored: add the strict lower part
        Px += P.T @ x - P.diagonal() * x
    stat = Px + problem.q + problem.A.T @ y + problem.G.T @ z + zb
    Gx = problem.G @ x
    prim = max(
        float(np.max(np.abs(problem.A @ x - problem.b), initial=0.0)),
        float(np.max(np.maximum(Gx - problem.g_hi, 0.0), initial=0.0)),
        float(np.max(np.maximum(problem.g_lo - Gx, 0.0), initial=0.0)),
        float(np.max(np.maximum(x - problem.x_hi, 0.0), initial=0.0)),
        float(np.max(np.maximum(problem.x_lo - x, 0.0), initial=0.0)),
    )
    zp, zn = np.maximum(z, 0), np.maximum(-z, 0)
    with np.errstate(invalid="ignore"):
        comp_g = np.concatenate(
            [
                zp * np.where(np.isfinite(problem.g_hi), problem.g_hi - Gx, 0.0),
                zn * np.where(np.isfinite(problem.g_lo), Gx - problem.g_lo, 0.0),
            ]
        )
    bp, bn = np.maximum(zb, 0), np.maximum(-zb, 0)
    comp_b = np.concatenate(
        [
            bp * np.where(np.isfinite(problem.x_hi), problem.x_hi - x, 0.0),
            bn * np.where(np.isfinite(problem.x_lo), x - problem.x_lo, 0.0),
        ]
    )
    comp = float(np.max(np.abs(np.concatenate([comp_g, comp_b])), initial=0.0))
    return {
        "stationarity": float(np.max(np.abs(stat), initial=0.0)),
        "primal": prim,
        "complementarity": comp,
    }
