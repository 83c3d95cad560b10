"""Sparse convex QP solvers behind one small interface.

A :class:`QpProblem` is

    minimize    1/2 x' P x + q' x
    subject to  A x = b,    g_lo <= G x <= g_hi,    x_lo <= x <= x_hi

with ``P``, ``A``, ``G`` scipy CSC matrices (``P`` upper-triangular or full, symmetric). Backends:
``piqp`` (default; proximal interior point) and ``clarabel`` (interior point, conic form). They are
imported lazily. Every solve returns a :class:`QpResult` with a :class:`QpStatus`; nothing raises
for an infeasible or unsolved problem.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from .validation import Choice, Integer, Number, Section, check_choice, setting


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
    eps_rel: float = setting(1e-10, Number(0.0, 1.0, lo_open=True, hi_open=True))
    max_iter: int = setting(200, Integer(1))
    #: PIQP's KKT factorization: ``sparse_multistage`` exploits the stage-wise (block-banded)
    #: variable order of the SCP subproblem; ``sparse_ldlt`` is the general sparse LDL'; ``auto``
    #: takes multistage for problems with large stages (the lifted covariance variables) only.
    kkt_solver: str = setting("auto", Choice(KKT_SOLVERS))


class QpBackend(Protocol):
    def solve(self, problem: QpProblem, settings: QpSettings) -> QpResult: ...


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
        mapping = {
            piqp.Status.PIQP_SOLVED: QpStatus.SOLVED,
            piqp.Status.PIQP_PRIMAL_INFEASIBLE: QpStatus.PRIMAL_INFEASIBLE,
            piqp.Status.PIQP_DUAL_INFEASIBLE: QpStatus.DUAL_INFEASIBLE,
            piqp.Status.PIQP_MAX_ITER_REACHED: QpStatus.MAX_ITER,
        }
        qs = mapping.get(status, QpStatus.NUMERICAL_ERROR)
        if qs is not QpStatus.SOLVED:
            return _failed(problem, qs, iters, elapsed)
        z = np.asarray(res.z_u) - np.asarray(res.z_l)
        z_box = np.asarray(res.z_bu) - np.asarray(res.z_bl)
        return QpResult(qs, np.array(res.x), np.array(res.y), z, z_box, iters, elapsed)


class ClarabelBackend:
    """Clarabel interior-point solver; the QP in conic form (zero and nonnegative cones)."""

    def solve(self, problem: QpProblem, settings: QpSettings) -> QpResult:
        import clarabel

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


BACKENDS: dict[str, type] = {"piqp": PiqpBackend, "clarabel": ClarabelBackend}


def make_backend(settings: QpSettings | None = None) -> QpBackend:
    """A backend object for repeated solves (keeps solver state between problems)."""
    return BACKENDS[(settings or QpSettings()).solver]()


def solve_qp(
    problem: QpProblem, settings: QpSettings | None = None, backend: QpBackend | None = None
) -> QpResult:
    """Solve ``problem`` with the backend named in ``settings`` (or the given backend object)."""
    settings = settings or QpSettings()
    backend = backend if backend is not None else make_backend(settings)
    return backend.solve(problem, settings)


def kkt_residuals(problem: QpProblem, result: QpResult) -> dict[str, float]:
    """Max-abs KKT residuals of a QP solution: stationarity, primal feasibility, complementarity.

    Stationarity: P x + q + A' y + G' z + z_box = 0 with the sign rule of :class:`QpResult`.
    """
    x, y, z, zb = result.x, result.y, result.z, result.z_box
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
