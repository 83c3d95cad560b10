"""Settings of the whole-body stage (config section ``wholebody``); no Crocoddyl import.

``wholebody.weights`` are the cost weights of the paper's Table 1, ``wholebody.settings`` the
solver and problem settings, ``wholebody.rounds`` and ``wholebody.scp_reference`` drive the
alternation between SCP and whole-body tracking (:mod:`robust_centroidal.wholebody.alternation`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from ..config import PlannerConfig, check_int, check_range, coerce_number
from ..errors import ConfigError

SOLVERS = ("fddp", "csqp")
COM_PROFILES = ("linear", "smooth")


# ----------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------


def _check_number(section: str, name: str, value: Any, lo: float, lo_open: bool = False) -> float:
    """A finite real ``>= lo`` (``> lo`` if ``lo_open``) or a :class:`ConfigError`."""
    return check_range(f"{section}.{name}", value, lo, lo_open=lo_open)


def _check_int(section: str, name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f"{section}.{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _from_mapping(cls: type, section: str, d: Mapping[str, Any], base: Any) -> Any:
    """Instance of dataclass ``cls`` from ``base`` (or defaults) overridden by ``d``."""
    if not isinstance(d, Mapping):
        raise ConfigError(f"{section} must be a mapping, got {type(d).__name__}")
    valid = [f.name for f in fields(cls)]
    unknown = sorted(set(d) - set(valid))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {section}; valid keys: {valid}")
    values = {name: getattr(base, name) for name in valid} if base is not None else {}
    # YAML 1.1 reads "1e3" as a string: numeric strings count as numbers, as in every section
    values.update({k: coerce_number(v) for k, v in d.items()})
    return cls(**values)


@dataclass(frozen=True)
class WholeBodyWeights:
    """Cost weights of the whole-body DDP (paper Table 1; defaults: trot column).

    Config section ``wholebody.weights``. Every weight must be finite and ``>= 0`` (0 removes the
    cost). Use :meth:`for_gait` for the bound column. ``force_regularization`` is an addition to
    Table 1 used by the warm start only (the tracking solve tracks the SCP forces instead).
    """

    swing_foot: float = 1e6  #: swing-foot translation tracking
    com_tracking: float = 1e3  #: CoM tracking (progression or SCP CoM)
    centroidal_tracking: float = 1e3  #: centroidal momentum (l, kappa) tracking
    force_tracking: float = 1e2  #: contact-force tracking
    friction_cone: float = 2e2  #: friction-cone barrier
    state_reg: float = 1e-1  #: state regularization
    control_reg: float = 1e0  #: control regularization
    contact_impact: float = 2e1  #: touchdown foot velocity (and landing position)
    #: warm start only (not in Table 1): contact forces to the static share of the weight. Without
    #: it the warm start squeezes the ground with internal forces at the cone's edge (a third of
    #: the trot's and most of the bound's stance forces saturate the pyramid; 4 % and 27 % with
    #: it) and takes more iterations.
    force_regularization: float = 3e-1

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_number("wholebody.weights", f.name, getattr(self, f.name), 0.0)

    @classmethod
    def for_gait(cls, gait: str) -> WholeBodyWeights:
        """The Table 1 column of a gait: ``"bound"`` gets the bound column, others the trot one."""
        if gait == "bound":
            return cls(
                swing_foot=1e6,
                com_tracking=1e1,
                centroidal_tracking=1e3,
                force_tracking=8e1,
                friction_cone=2e0,
                state_reg=1e-1,
                control_reg=1e0,
                contact_impact=2e1,
                force_regularization=1e0,
            )
        return cls()

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], base: WholeBodyWeights | None = None
    ) -> WholeBodyWeights:
        """Weights from a config mapping; missing keys keep ``base`` (default: trot column)."""
        return _from_mapping(cls, "wholebody.weights", d, base)


@dataclass(frozen=True)
class WholeBodySettings:
    """Solver and problem settings of the whole-body DDP (config section ``wholebody.settings``).

    Convergence is the solver's own test, never a guess from the iteration count:

    * FDDP converges when Crocoddyl's stopping criterion, the expected cost reduction of a full
      step ``|d1 + d2 / 2|`` (in cost units), falls below ``N * th_stop`` on a dynamically
      feasible trajectory. The cost is a sum over the ``N`` knots, so ``th_stop`` is a reduction
      per knot. With the Table 1 weights and ``dt = 0.01`` the optimal cost is about 0.15-0.5 per
      knot on the paper's trot and bound, so the default ``th_stop = 1e-6`` stops at a relative
      expected reduction below ~1e-5, where the trajectory no longer changes visibly (the last
      iterations before it move the cost in its sixth digit); on the paper's trot and bound it
      is met in 7-13 iterations from standing and in 1-16 when tracking.
    * CSQP converges when its KKT residual (``stop``) falls below ``kkt_tolerance``.
    """

    solver: str = "fddp"  #: "fddp" (Crocoddyl) or "csqp" (mim_solvers, hard friction cones)
    max_iterations: int = 100  #: iteration limit of one solve
    th_stop: float = 1e-6  #: FDDP stopping threshold per knot (see class docstring)
    kkt_tolerance: float = 1e-4  #: CSQP stopping threshold on the KKT residual
    init_reg: float = 1e-9  #: initial regularization of the backward pass
    mu: float = 0.5  #: friction coefficient of the cones (paper §4: 0.5)
    cone_facets: int = 4  #: facets of the inner friction pyramid (even, >= 4)
    min_normal_force: float = 0.0  #: lower bound on the normal force inside the cone (N)
    baumgarte_kp: float = 50.0  #: contact position gain (1/s^2) of the Baumgarte stabilization
    baumgarte_kd: float = 50.0  #: contact velocity gain (1/s) of the Baumgarte stabilization
    base_orientation_weight: float = 500.0  #: state-reg. weight of the base orientation
    joint_position_weight: float = 0.01  #: state-reg. weight of the joint positions
    base_velocity_weight: float = 10.0  #: state-reg. weight of the base twist
    joint_velocity_weight: float = 1.0  #: state-reg. weight of the joint velocities
    stance_foot_factor: float = 0.1  #: stance-foot position weight, relative to the swing foot
    terminal_factor: float = 100.0  #: state regularization factor of the terminal model
    com_profile: str = "linear"  #: warm-start CoM progression: "linear" or "smooth" in time
    #: threads of the shooting problem; only effective with an OpenMP build of Crocoddyl (the
    #: crocoddyl 3.2.1 wheel has none: it then warns and runs on one thread)
    n_threads: int = 1

    def __post_init__(self) -> None:
        s = "wholebody.settings"
        if self.solver not in SOLVERS:
            raise ConfigError(f"{s}.solver must be one of {list(SOLVERS)}, got {self.solver!r}")
        if self.com_profile not in COM_PROFILES:
            raise ConfigError(
                f"{s}.com_profile must be one of {list(COM_PROFILES)}, got {self.com_profile!r}"
            )
        _check_int(s, "max_iterations", self.max_iterations, 1)
        _check_int(s, "n_threads", self.n_threads, 1)
        facets = _check_int(s, "cone_facets", self.cone_facets, 4)
        if facets % 2:
            raise ConfigError(f"{s}.cone_facets must be even, got {facets}")
        for name in ("th_stop", "kkt_tolerance", "init_reg", "mu"):
            _check_number(s, name, getattr(self, name), 0.0, lo_open=True)
        for name in (
            "min_normal_force",
            "baumgarte_kp",
            "baumgarte_kd",
            "base_orientation_weight",
            "joint_position_weight",
            "base_velocity_weight",
            "joint_velocity_weight",
            "stance_foot_factor",
            "terminal_factor",
        ):
            _check_number(s, name, getattr(self, name), 0.0)

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], base: WholeBodySettings | None = None
    ) -> WholeBodySettings:
        """Settings from a config mapping; missing keys keep ``base`` (default: the defaults)."""
        return _from_mapping(cls, "wholebody.settings", d, base)


_WB_KEYS = ("weights", "settings", "rounds", "scp_reference")
#: what the SCP tracks: the whole-body warm start's centroidal trajectory (paper Fig. 1, Table 2)
#: or the gait's own reference (CoM over the supports, zero angular momentum; simple_guess)
SCP_REFERENCES = ("ddp", "gait")


@dataclass(frozen=True)
class WholeBodyOptions:
    """Config section ``wholebody``: Table 1 weights, solver settings and alternation rounds.

    ``rounds`` is the largest number of SCP -> tracking rounds; after the first, a round runs
    only while the consensus residual (CoM RMS between whole-body and SCP) keeps decreasing.
    ``scp_reference``: ``ddp`` (paper: the SCP tracks the warm start's centroidal trajectory) or
    ``gait`` (the SCP tracks the gait's reference and is only warm-started by the DDP). The DDP
    warm start's motion is gentle, so with ``ddp`` the nominal plans rarely load the friction
    cones and the chance constraints rarely bind; with ``gait`` they do (bound).
    """

    weights: WholeBodyWeights
    settings: WholeBodySettings
    rounds: int = 1
    scp_reference: str = "ddp"


def wholebody_options(config: PlannerConfig) -> WholeBodyOptions:
    """The validated section ``wholebody`` of a config (weights based on the gait's column)."""
    data = dict(config.extra.get("wholebody") or {})
    unknown = sorted(set(data) - set(_WB_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown key(s) in 'wholebody': {', '.join(unknown)}; "
            f"valid keys: {', '.join(_WB_KEYS)}"
        )
    base = WholeBodyWeights.for_gait(config.gait.type)
    weights = WholeBodyWeights.from_dict(data.get("weights") or {}, base)
    settings = WholeBodySettings.from_dict(data.get("settings") or {})
    rounds = check_int("wholebody.rounds", data.get("rounds", 1), 1, 20)
    reference = data.get("scp_reference", "ddp")
    if reference not in SCP_REFERENCES:
        raise ConfigError(
            f"wholebody.scp_reference must be one of {list(SCP_REFERENCES)}, got {reference!r}"
        )
    return WholeBodyOptions(weights, settings, rounds, reference)
