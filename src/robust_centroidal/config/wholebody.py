"""Settings of the whole-body stage (config section ``wholebody``); no Crocoddyl import.

``wholebody.weights`` are the cost weights of the paper's Table 1, ``wholebody.settings`` the
solver and problem settings, ``wholebody.rounds`` and ``wholebody.scp_reference`` drive the
alternation between SCP and whole-body tracking (:mod:`robust_centroidal.wholebody.alternation`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..validation import Choice, Integer, Nested, Number, Section, setting

SOLVERS = ("fddp", "csqp")
COM_PROFILES = ("linear", "smooth")
#: what the SCP tracks: the whole-body warm start's centroidal trajectory (paper Fig. 1, Table 2)
#: or the gait's own reference (CoM over the supports, zero angular momentum; simple_guess)
SCP_REFERENCES = ("ddp", "gait")

_WEIGHT = Number(0.0)  # a cost weight: finite and >= 0 (0 removes the cost)
_POSITIVE = Number(0.0, lo_open=True)


@dataclass(frozen=True)
class WholeBodyWeights(Section):
    """Cost weights of the whole-body DDP (paper Table 1; defaults: trot column).

    Config section ``wholebody.weights``. Every weight must be finite and ``>= 0`` (0 removes the
    cost). Use :meth:`for_gait` for the bound column. ``force_regularization`` is an addition to
    Table 1 used by the warm start only (the tracking solve tracks the SCP forces instead).
    """

    section = "wholebody.weights"

    swing_foot: float = setting(1e6, _WEIGHT)  #: swing-foot translation tracking
    com_tracking: float = setting(1e3, _WEIGHT)  #: CoM tracking (progression or SCP CoM)
    centroidal_tracking: float = setting(1e3, _WEIGHT)  #: centroidal momentum (l, kappa) tracking
    force_tracking: float = setting(1e2, _WEIGHT)  #: contact-force tracking
    friction_cone: float = setting(2e2, _WEIGHT)  #: friction-cone barrier
    state_reg: float = setting(1e-1, _WEIGHT)  #: state regularization
    control_reg: float = setting(1e0, _WEIGHT)  #: control regularization
    contact_impact: float = setting(2e1, _WEIGHT)  #: touchdown foot velocity (and landing position)
    #: warm start only (not in Table 1): contact forces to the static share of the weight; without
    #: it the warm start squeezes the ground with internal forces at the cone's edge and takes
    #: more iterations (docs/decisions/wholebody_settings.md)
    force_regularization: float = setting(3e-1, _WEIGHT)
    #: not in Table 1, off by default: a quadratic barrier that keeps every leg's knee (the
    #: foot frame's parent joint) at least its rounded end's radius above the floor; without
    #: it the bound plan's front knees reach the floor (docs/studies/closed_loop.md)
    knee_clearance: float = setting(0.0, _WEIGHT)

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


@dataclass(frozen=True)
class WholeBodySettings(Section):
    """Solver and problem settings of the whole-body DDP (config section ``wholebody.settings``).

    Convergence is the solver's own test, never a guess from the iteration count:

    * FDDP converges when Crocoddyl's stopping criterion, the expected cost reduction of a full
      step ``|d1 + d2 / 2|`` (in cost units), falls below ``N * th_stop`` on a dynamically
      feasible trajectory. The cost is a sum over the ``N`` knots, so ``th_stop`` is a reduction
      per knot; the default stops where the trajectory no longer changes visibly
      (``docs/decisions/wholebody_settings.md``).
    * CSQP converges when its KKT residual (``stop``) falls below ``kkt_tolerance``.
    """

    section = "wholebody.settings"

    #: "fddp" (Crocoddyl's box-constrained FDDP: torque bounds) or "csqp" (mim_solvers: hard
    #: friction cones and torque bounds)
    solver: str = setting("fddp", Choice(SOLVERS))
    max_iterations: int = setting(100, Integer(1))  #: iteration limit of one solve
    th_stop: float = setting(1e-6, _POSITIVE)  #: FDDP stopping threshold per knot (see above)
    kkt_tolerance: float = setting(1e-4, _POSITIVE)  #: CSQP stopping threshold on the KKT residual
    init_reg: float = setting(1e-9, _POSITIVE)  #: initial regularization of the backward pass
    mu: float = setting(0.5, _POSITIVE)  #: friction coefficient of the cones (paper §4: 0.5)
    cone_facets: int = setting(4, Integer(4, even=True))  #: facets of the inner friction pyramid
    #: lower bound on the normal force inside the cone (N)
    min_normal_force: float = setting(0.0, _WEIGHT)
    #: contact position gain (1/s^2) of the Baumgarte stabilization
    baumgarte_kp: float = setting(50.0, _WEIGHT)
    #: contact velocity gain (1/s) of the Baumgarte stabilization
    baumgarte_kd: float = setting(50.0, _WEIGHT)
    base_orientation_weight: float = setting(500.0, _WEIGHT)  #: state-reg. of the base orientation
    joint_position_weight: float = setting(0.01, _WEIGHT)  #: state-reg. of the joint positions
    base_velocity_weight: float = setting(10.0, _WEIGHT)  #: state-reg. of the base twist
    joint_velocity_weight: float = setting(1.0, _WEIGHT)  #: state-reg. of the joint velocities
    #: factor on the two velocity weights above in the tracking solve (the warm start keeps
    #: them): there the SCP's momentum and forces set the motion, and the full velocity
    #: regularization outweighed their tracking (docs/decisions/wholebody_settings.md)
    tracking_velocity_factor: float = setting(0.01, _WEIGHT)
    #: stance-foot position weight, relative to the swing foot
    stance_foot_factor: float = setting(0.1, _WEIGHT)
    #: state regularization factor of the terminal model
    terminal_factor: float = setting(100.0, _WEIGHT)
    #: share of the model's joint effort limits (``RobotModel.torque_limits``) that bounds the
    #: planned joint torques (hard bounds of both solvers)
    torque_limit_factor: float = setting(1.0, Number(0.0, 1.0, lo_open=True))
    #: bound the warm start's torques too (the tracking solve's, the plan's, always are)
    warm_start_torque_limits: bool = setting(False, Choice((True, False)))
    #: warm-start CoM progression: "linear" or "smooth" in time
    com_profile: str = setting("linear", Choice(COM_PROFILES))
    #: damping (1/kg) added to J M^-1 J^T of the contact dynamics before its Cholesky: 0 for a
    #: full-rank contact Jacobian; needed where it is rank deficient (Solo8's two-joint legs
    #: cannot move a foot sideways, so four 3-D contacts are 11 independent rows, not 12)
    contact_damping: float = setting(0.0, _WEIGHT)
    #: threads of the shooting problem; only effective with an OpenMP build of Crocoddyl (the
    #: crocoddyl 3.2.1 wheel has none: it then warns and runs on one thread)
    n_threads: int = setting(1, Integer(1))


@dataclass(frozen=True)
class WholeBodyOptions(Section):
    """Config section ``wholebody``: Table 1 weights, solver settings and alternation rounds.

    ``rounds`` is the largest number of SCP -> tracking rounds; after the first, a round runs
    only while it improves the consensus residual (CoM RMS between whole-body and SCP).
    ``scp_reference``: ``ddp`` (paper: the SCP tracks the warm start's centroidal trajectory) or
    ``gait`` (the SCP tracks the gait's reference and is only warm-started by the DDP). The DDP
    warm start's motion is gentle, so with ``ddp`` the nominal plans rarely load the friction
    cones and the chance constraints rarely bind; with ``gait`` they do (bound).
    """

    section = "wholebody"

    weights: WholeBodyWeights = setting(WholeBodyWeights(), Nested(WholeBodyWeights))
    settings: WholeBodySettings = setting(WholeBodySettings(), Nested(WholeBodySettings))
    rounds: int = setting(1, Integer(1, 20))
    scp_reference: str = setting("ddp", Choice(SCP_REFERENCES))
