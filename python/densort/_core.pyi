"""
densort C++ core (private; import densort instead)
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Controller', 'ControllerKind', 'Dynamics', 'ExcitationTrajectory', 'IkResult', 'IkStatus', 'JOINT_PARAMETERS', 'JointDrive', 'Kinematics', 'LocalEngine', 'ModelPoint', 'NeuralInverseModel', 'PidGains', 'QuinticTrajectory', 'Reason', 'Regressor', 'RigidBody', 'RobotModel', 'Scenario', 'Simulation', 'SupervisorState', 'VelocityEstimator', 'VsGains', 'auth_default_key_path', 'auth_load_key', 'auth_sign', 'check_engine_config', 'controller_table', 'engine_config_help', 'engine_config_keys', 'load_gains', 'load_robot', 'load_scenario', 'model_with_parameters', 'reason_table', 'robot_frames', 'standard_parameters', 'state_table', 'status_fields']
class RigidBody:
    """
    Mass m [kg], COM c [m] and inertia about the COM I_c [kg m^2].
    """
    def __getstate__(self) -> tuple:
        ...
    def __init__(self, mass: typing.SupportsFloat | typing.SupportsIndex, com: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], inertia: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def com(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def inertia(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def mass(self) -> float:
        ...
class JointDrive:
    """
    Drive-train parameters of one joint (dissertation Table 6.1; docs/model.md).
    """
    def __getstate__(self) -> dict:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: dict) -> None:
        ...
    @property
    def coulomb_friction(self) -> float:
        """
        tau_c [N m]
        """
    @property
    def coulomb_smoothing(self) -> float:
        """
        [rad/s]; 0 = sign()
        """
    @property
    def current_max(self) -> float:
        """
        [A]
        """
    @property
    def encoder_counts_per_deg(self) -> float:
        ...
    @property
    def gear_ratio(self) -> float:
        """
        G, motor turns per joint turn
        """
    @property
    def name(self) -> str:
        ...
    @property
    def q_max(self) -> float:
        """
        [rad]
        """
    @property
    def q_min(self) -> float:
        """
        [rad]
        """
    @property
    def qd_max(self) -> float:
        """
        [rad/s]
        """
    @property
    def qdd_max(self) -> float:
        """
        [rad/s^2]
        """
    @property
    def rotor_inertia(self) -> float:
        """
        Jm, motor side [kg m^2]
        """
    @property
    def torque_constant(self) -> float:
        """
        Kt, motor side [N m/A]
        """
    @property
    def torque_max(self) -> float:
        """
        G Kt i_max [N m]
        """
    @property
    def viscous_friction(self) -> float:
        """
        b [N m s/rad]
        """
class RobotModel:
    """
    Kinematic and dynamic parameters of a serial arm (data only; compute with Dynamics(model)).
    """
    def __getstate__(self) -> dict:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: dict) -> None:
        ...
    def coriolis(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).coriolis.
        """
    def forward_dynamics(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).forward_dynamics.
        """
    def forward_kinematics(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).forward_kinematics.
        """
    def friction(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).friction.
        """
    def gravity(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).gravity.
        """
    def inverse_dynamics(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).inverse_dynamics.
        """
    def mass_matrix(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).mass_matrix.
        """
    def mass_matrix_batch(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).mass_matrix_batch.
        """
    def nonlinear_effects(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).nonlinear_effects.
        """
    def nonlinear_effects_batch(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).nonlinear_effects_batch.
        """
    def scaled(self, mass_scale: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> RobotModel:
        """
        A copy with link i's mass and inertia scaled by mass_scale[i].
        """
    def set_payload(self, *args, **kwargs) -> typing.Any:
        """
        Deprecated: use densort.Dynamics(model).set_payload.
        """
    @property
    def dof(self) -> int:
        ...
    @property
    def drives(self) -> list[JointDrive]:
        ...
    @property
    def gravity_vector(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [m/s^2] in the base frame
        """
    @property
    def joint_names(self) -> list[str]:
        ...
    @property
    def links(self) -> list[RigidBody]:
        ...
    @property
    def model(self) -> RobotModel:
        """
        Deprecated: the model itself (the factories of earlier versions returned a Dynamics).
        """
    @property
    def name(self) -> str:
        ...
    @property
    def payload(self) -> RigidBody:
        """
        Deprecated: use Dynamics(model).payload.
        """
    @property
    def q_max(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [rad]
        """
    @property
    def q_min(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [rad]
        """
    @property
    def qd_max(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [rad/s]
        """
    @property
    def source(self) -> str:
        ...
    @property
    def tau_max(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        G Kt i_max [N m]
        """
class Dynamics:
    """
    Rigid-body dynamics workspace of a RobotModel: tau = M qdd + N (2.1), qdd = M^-1 (tau - N) (2.2). Each method takes one state (arrays of shape (n,)); the *_batch forms take N states as rows (N, n) and loop in C++.
    """
    def __getstate__(self) -> tuple[dict, tuple]:
        ...
    def __init__(self, model: RobotModel) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    def coriolis(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        V(q,qd) qd [N m].
        """
    def coriolis_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QD: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        V(q, qd) qd for every row pair: (N, n) [N m].
        """
    def forward_dynamics(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], tau: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        qdd [rad/s^2] = M^-1 (tau - N) (2.2).
        """
    def forward_dynamics_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QD: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], TAU: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        qdd for every row (q, qd, tau): (N, n) [rad/s^2].
        """
    def forward_kinematics(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Base -> flange homogeneous transform (4x4).
        """
    def friction(self, qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        F(qd) [N m].
        """
    def gravity(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        G(q) [N m].
        """
    def gravity_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        G(q) for every row q of Q: (N, n) [N m].
        """
    def inverse_dynamics(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        tau [N m] by recursive Newton-Euler (eqs. 2.4-2.12).
        """
    def inverse_dynamics_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QD: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QDD: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        tau for every row (q, qd, qdd): (N, n) arrays in, (N, n) out [N m] (roboticstoolbox's rne(Q, QD, QDD)).
        """
    def mass_matrix(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        M(q) [kg m^2], rotor inertia included.
        """
    def mass_matrix_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        M(q) for every row q of Q: shape (N, n, n) [kg m^2].
        """
    def nonlinear_effects(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        N(q,qd) = V qd + F + G [N m].
        """
    def nonlinear_effects_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QD: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        N(q, qd) for every row pair: (N, n) [N m].
        """
    def set_payload(self, mass: typing.SupportsFloat | typing.SupportsIndex, com: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], inertia: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> None:
        """
        Rigid payload at the flange: mass [kg], COM and inertia about it in the flange frame.
        """
    @property
    def dof(self) -> int:
        ...
    @property
    def model(self) -> RobotModel:
        ...
    @property
    def payload(self) -> RigidBody:
        ...
class Regressor:
    """
    tau = Y(q, qd, qdd) pi from densort's Newton-Euler recursion (regressor.hpp); 13 standard parameters per joint [m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, Ia, fv, fc].
    """
    def __init__(self, model: RobotModel, coulomb_smoothing: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> None:
        """
        coulomb_smoothing < 0: each joint's value from the model's drives (0 = sign).
        """
    def matrix(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Y (n, 13 n).
        """
    def matrix_batch(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Y for N samples: (N, n) arrays in, (N, n, 13 n) out.
        """
    @property
    def dof(self) -> int:
        ...
    @property
    def names(self) -> list[str]:
        ...
    @property
    def parameters(self) -> int:
        ...
class ExcitationTrajectory:
    """
    Periodic Fourier-series excitation (Swevers et al. 1997), at rest at each period's ends.
    """
    @staticmethod
    def load(path: str, dof: typing.SupportsInt | typing.SupportsIndex = 6) -> ExcitationTrajectory:
        ...
    def __init__(self, q0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], b: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], frequency_hz: typing.SupportsFloat | typing.SupportsIndex, periods: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def check_limits(self, q_min: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_max: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd_max: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], dt: typing.SupportsFloat | typing.SupportsIndex = 0.001) -> str:
        """
        '' if one period stays within the limits, else what leaves them.
        """
    def evaluate(self, t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (q, qd, qdd), each (N, n), at the times t [s] (clamped to [0, duration]).
        """
    @property
    def dof(self) -> int:
        ...
    @property
    def duration(self) -> float:
        ...
    @property
    def period(self) -> float:
        ...
    @property
    def periods(self) -> int:
        ...
    @property
    def start(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class ControllerKind:
    """
    Members:
    
      CT : law 1, open-loop computed torque (3.1)
    
      CTPID : law 2, computed torque + PID (3.5)
    
      CTPID_VS : law 3, CT + PID + variable structure (§7.2)
    
      NN_VS : law 4, neural network + variable structure (§7.3)
    
      POSITION : position streaming to a drive with its own servo (b-CAP)
    
      PD_GRAVITY : PD + gravity compensation (Takegaki and Arimoto 1981)
    """
    CT: typing.ClassVar[ControllerKind]
    CTPID: typing.ClassVar[ControllerKind]
    CTPID_VS: typing.ClassVar[ControllerKind]
    NN_VS: typing.ClassVar[ControllerKind]
    PD_GRAVITY: typing.ClassVar[ControllerKind]
    POSITION: typing.ClassVar[ControllerKind]
    __members__: typing.ClassVar[dict[str, ControllerKind]]
    @typing.overload
    def __eq__(self, other: ControllerKind) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: ControllerKind) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class ModelPoint:
    """
    Members:
    
      ACTUAL : model evaluated at the measured state (default)
    
      DESIRED : model evaluated at the desired state (Fig. 3.7)
    """
    ACTUAL: typing.ClassVar[ModelPoint]
    DESIRED: typing.ClassVar[ModelPoint]
    __members__: typing.ClassVar[dict[str, ModelPoint]]
    @typing.overload
    def __eq__(self, other: ModelPoint) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: ModelPoint) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class QuinticTrajectory:
    """
    Quintic reference generator, C² on retargets (dissertation §2.4, App. B).
    """
    def __init__(self, q_min: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_max: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    def reset(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    def set_motion_limits(self, qd_max: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd_max: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], factor: typing.SupportsFloat | typing.SupportsIndex = 0.9, policy: str = 'scale') -> None:
        """
        Velocity [rad/s] and acceleration [rad/s^2] limits; moves are planned to factor x them (policy 'scale' lengthens a move that needs it, 'refuse' refuses it).
        """
    def set_target(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], duration: typing.SupportsFloat | typing.SupportsIndex) -> None:
        """
        Start a move; raises ValueError with the reason if refused.
        """
    def step(self, dt: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        Advance dt seconds; returns (q, qd, qdd).
        """
    def stop(self, duration: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        """
        Natural stop of the motion in progress over about duration s; False if no stop keeps the limits.
        """
    @property
    def duration(self) -> float:
        """
        planned duration of the current move [s]
        """
    @property
    def moving(self) -> bool:
        ...
    @property
    def target(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def time_in_move(self) -> float:
        ...
class VelocityEstimator:
    """
    Filtered finite difference of encoder positions.
    """
    def __init__(self, dof: typing.SupportsInt | typing.SupportsIndex, cutoff_hz: typing.SupportsFloat | typing.SupportsIndex = 100.0, order: typing.SupportsInt | typing.SupportsIndex = 2) -> None:
        ...
    def reset(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    def update(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], dt: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def cutoff_hz(self) -> float:
        ...
class PidGains:
    """
    Diagonal PID gains of (3.5).
    """
    def __getstate__(self) -> tuple:
        ...
    def __init__(self, kp: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None, kv: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None, ki: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None, dof: typing.SupportsInt | typing.SupportsIndex = 6, force: bool = False) -> None:
        """
        Defaults: the dissertation's Kp = Kv = 80, Ki = 4. Refuses gains failing (3.21) unless force.
        """
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def dof(self) -> int:
        ...
    @property
    def ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [1/s^3]
        """
    @property
    def kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [1/s^2]
        """
    @property
    def kv(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        [1/s]
        """
class VsGains:
    """
    Variable-structure gains of §7.2: Y = F y, -alpha Y - beta sgn_delta(Y).
    """
    def __getstate__(self) -> tuple:
        ...
    def __init__(self, F: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None, alpha: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None, beta: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None, boundary_layer: typing.SupportsFloat | typing.SupportsIndex = 1e-13, dof: typing.SupportsInt | typing.SupportsIndex = 6, injection: str = 'torque') -> None:
        """
        Defaults: the dissertation's F (7.1), alpha (7.2), beta, delta = 1e-13 (App. E) and its torque injection (§7.2). injection='model' puts v = -alpha Y - beta sgn(Y) inside M_hat (alpha [1/s], beta [rad/s^2]): the certified law of docs/lmi.md.
        """
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def F(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def alpha(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def beta(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def boundary_layer(self) -> float:
        ...
    @property
    def dof(self) -> int:
        ...
    @property
    def injection(self) -> str:
        """
        'model' (inside M_hat) or 'torque' (the dissertation's §7.2)
        """
class Controller:
    """
    A control law of the registry with a rigid-body model.
    """
    def __init__(self, kind: ControllerKind, model: RobotModel, pid: PidGains, vs: VsGains, point: ModelPoint = ..., force: bool = False) -> None:
        ...
    def compute(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], dt: typing.SupportsFloat | typing.SupportsIndex = 0.001) -> dict:
        ...
    def reset(self) -> None:
        ...
    @property
    def half_step_prediction(self) -> bool:
        """
        evaluate the model at x + xd dt/2 (default True)
        """
    @half_step_prediction.setter
    def half_step_prediction(self, arg1: bool) -> None:
        ...
    @property
    def kind(self) -> ControllerKind:
        ...
    @property
    def name(self) -> str:
        ...
class Scenario:
    """
    An uncertainty scenario: the true plant and the controller's model.
    """
    @property
    def delay_cycles(self) -> int:
        ...
    @property
    def description(self) -> str:
        ...
    @property
    def dt(self) -> float:
        ...
    @property
    def encoder_noise_counts(self) -> float:
        ...
    @property
    def integrator(self) -> str:
        ...
    @property
    def model(self) -> RobotModel:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def payload(self) -> RigidBody:
        ...
    @property
    def plant(self) -> RobotModel:
        ...
    @property
    def quantise(self) -> bool:
        ...
    @property
    def source(self) -> str:
        ...
    @property
    def substeps(self) -> int:
        ...
    @property
    def velocity_cutoff_hz(self) -> float:
        ...
class NeuralInverseModel:
    """
    A learned f_hat(q, qd, qdd) from a densort-nn weight file, as the 1 kHz loop evaluates it.
    """
    def __init__(self, path: str, dof: typing.SupportsInt | typing.SupportsIndex = 6) -> None:
        ...
    def tau(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    def tau_batch(self, X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Evaluate rows [q, qd, qdd] (C++ inference, float64).
        """
    @property
    def parameter_count(self) -> int:
        ...
class Simulation:
    """
    The engine on the simulated plant at a virtual clock, lock-step: the same sequencer, supervisor and status record as densort-engine (densort/simulation.hpp).
    """
    def __init__(self, scenario: Scenario, kind: ControllerKind, pid: PidGains, vs: VsGains, point: ModelPoint = ..., force: bool = False, network: str = '', following_error_deg: typing.SupportsFloat | typing.SupportsIndex = 10.0, position_margin_deg: typing.SupportsFloat | typing.SupportsIndex = 2.0, velocity_factor: typing.SupportsFloat | typing.SupportsIndex = 1.2) -> None:
        """
        The supervisor's limits are the engine's defaults (docs/engine.md, "Supervisor"): it latches FAULT beyond them, and the motors are off from there.
        """
    def reset(self, q_true: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_ref: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    def run(self, setpoints: list, duration: typing.SupportsFloat | typing.SupportsIndex, excitation: ExcitationTrajectory | None = None, excitation_start: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> dict:
        """
        Run lock-step (GIL released). setpoints: [(t [s], q [rad], duration [s])]. Returns a dict of arrays: the status fields (status_t's names and meanings: q measured, qd estimated) and the true plant (q_true, qd_true, qdd_true, tau_applied, tau_model, tau_error, eps, on_stop), t, rejected, faulted, fault_step.
        """
    @property
    def half_step_prediction(self) -> bool:
        """
        the active controller evaluates its model half a period ahead (default True)
        """
    @half_step_prediction.setter
    def half_step_prediction(self, arg1: bool) -> None:
        ...
    @property
    def stop_impacts(self) -> int:
        """
        impacts of the plant's joints on their hard stops since reset (docs/model.md)
        """
    @property
    def stops(self) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        the plant's hard stops (q_min, q_max) [rad]
        """
class SupervisorState(enum.IntEnum):
    """
    The supervisor's states (status_t.state; densort/supervisor.hpp).
    """
    ESTOP = 5
    FAULT = 4
    HOLDING = 1
    PAUSED = 3
    TRACKING = 2
    @classmethod
    def __new__(cls, value):
        ...
    def __format__(self, format_spec):
        ...
class Reason(enum.IntEnum):
    """
    Reason codes of refusals (last_refusal) and faults (fault_code); densort/supervisor.hpp.
    """
    BAD_DURATION = 5
    BAD_GAINS = 8
    BAD_NETWORK = 12
    BEYOND_MOTION_LIMITS = 18
    DRIVE_FAULT = 23
    DRIVE_LINK_LOST = 26
    ESTOP = 24
    FOLLOWING_ERROR = 27
    FORCE_NOT_PERMITTED = 30
    JOINT_LIMIT = 20
    LEASE_BUSY = 17
    NETWORK_TOO_SLOW = 19
    NONE = 0
    NON_FINITE_STATE = 22
    NOT_ALLOWED_NOW = 9
    NOT_FINITE = 3
    NOT_LEASE_HOLDER = 16
    NOT_ON_THIS_DRIVE = 13
    NO_NETWORK_LAW = 36
    OLD_VERSION = 31
    OUT_OF_LIMITS = 4
    QUEUE_FULL = 10
    REPLAYED = 15
    SHUTTING_DOWN = 33
    SIGNAL = 25
    SUPERSEDED = 34
    TOO_MANY_CLIENTS = 32
    UNAUTHENTICATED = 14
    UNDECODABLE = 1
    UNKNOWN_COMMAND = 7
    UNKNOWN_CONTROLLER = 6
    VELOCITY_LIMIT = 21
    WRONG_INSTANCE = 35
    WRONG_JOINT_COUNT = 11
    WRONG_LENGTH = 2
    @classmethod
    def __new__(cls, value):
        ...
    def __format__(self, format_spec):
        ...
class LocalEngine:
    """
    The engine in-process: the same Engine, Loop and Gate as densort-engine, one local client (use densort.Engine).
    """
    def __init__(self, config: str, clock: str = 'virtual', realtime: bool = False, scenario: str = '', drive: str = '') -> None:
        ...
    def close(self) -> None:
        """
        The safe stop (FAULT 25, final) and the end of the loop.
        """
    def command(self, command: typing.SupportsInt | typing.SupportsIndex, controller: typing.SupportsInt | typing.SupportsIndex = 0) -> int:
        ...
    def gains(self, pid: PidGains, vs: VsGains, force: bool = False) -> int:
        ...
    def latest(self) -> dict:
        ...
    def network(self, path: str) -> int:
        ...
    def reply(self, seq: typing.SupportsInt | typing.SupportsIndex, max_cycles: typing.SupportsInt | typing.SupportsIndex = 1000) -> dict | None:
        """
        The reply to request seq (running the loop until it comes), or None.
        """
    def setpoint(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], duration: typing.SupportsFloat | typing.SupportsIndex) -> int:
        """
        Send a setpoint [rad], [s]; returns its seq.
        """
    def step(self, cycles: typing.SupportsInt | typing.SupportsIndex) -> None:
        """
        Virtual clock: run this many cycles; wall clock: wait as many periods.
        """
    def stop(self, estop: bool) -> int:
        ...
    def take_status(self) -> dict:
        """
        Status samples since the last call, as {status_t field: array}.
        """
    @property
    def client_id(self) -> int:
        ...
    @property
    def clock(self) -> str:
        ...
    @property
    def dof(self) -> int:
        ...
    @property
    def dt(self) -> float:
        ...
    @property
    def instance(self) -> int:
        ...
class IkStatus(enum.IntEnum):
    """
    Why an inverse kinematics failed, or OK (densort/ik.hpp; docs/kinematics.md).
    """
    JOINT_LIMITS = 5
    NOT_CONVERGED = 7
    NOT_FINITE = 1
    NOT_RIGID = 3
    NOT_UNIT_QUATERNION = 2
    OK = 0
    SINGULAR = 6
    UNREACHABLE = 4
    WRONG_SIZE = 8
    @classmethod
    def __new__(cls, value):
        ...
    def __format__(self, format_spec):
        ...
class IkResult:
    """
    An inverse kinematics' answer: .ok, .q [rad], .reason, .branch.
    """
    def __repr__(self) -> str:
        ...
    @property
    def branch(self) -> typing.Any:
        """
        'front-up-noflip' ... 'back-down-flip' (shoulder, elbow, wrist), None without the closed-form geometry.
        """
    @property
    def branch_bits(self) -> int:
        """
        The branch as bits: shoulder back 1, elbow down 2, wrist flip 4.
        """
    @property
    def detail(self) -> float:
        """
        UNREACHABLE: m out of reach; JOINT_LIMITS: rad beyond; SINGULAR: the distance; NOT_CONVERGED: best residual.
        """
    @property
    def iterations(self) -> int:
        """
        Numerical solver: iterations used.
        """
    @property
    def joint(self) -> typing.Any:
        """
        JOINT_LIMITS: the joint (0-based) beyond its limit.
        """
    @property
    def ok(self) -> bool:
        """
        Whether a solution was found (residual <= 1e-10 m and rad).
        """
    @property
    def position_error(self) -> float:
        """
        |p - p_target| of the tool [m].
        """
    @property
    def q(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        The joint angles [rad] (the seed on failure).
        """
    @property
    def reason(self) -> str:
        """
        'ok', or why not, with the numbers (docs/kinematics.md).
        """
    @property
    def restarts(self) -> int:
        """
        Numerical solver: restarts used.
        """
    @property
    def rotation_error(self) -> float:
        """
        |log(R_target R^T)| of the tool [rad].
        """
    @property
    def singularity(self) -> typing.Any:
        """
        SINGULAR: 'wrist', 'elbow' or 'shoulder' (None: the numerical solver's manipulability).
        """
    @property
    def status(self) -> IkStatus:
        """
        IkStatus.
        """
class Kinematics:
    """
    Forward and inverse kinematics of a RobotModel and a tool (docs/kinematics.md). Frames: base (the model's frame 0), flange, tool = flange @ tool. Poses are (4, 4) homogeneous transforms in the base frame, positions in m, angles in rad.
    """
    def __init__(self, model: RobotModel, tool: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> None:
        """
        tool: the (4, 4) rigid transform flange -> tool (None: the flange); ConfigError if it is not rigid (R orthonormal within 1e-9, det +1, finite).
        """
    def fk(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], frame: str | None = None) -> numpy.typing.NDArray[numpy.float64]:
        """
        The pose (4, 4) of the tool, or of the named frame (see frames), in the base frame, at joint angles q [rad]; positions in m.
        """
    def fk_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], frame: str | None = None) -> numpy.typing.NDArray[numpy.float64]:
        """
        fk for every row of Q (N, n) [rad]: (N, 4, 4).
        """
    def ik(self, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], q_seed: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], solver: str = 'auto', min_distance: collections.abc.Mapping[str, typing.SupportsFloat | typing.SupportsIndex] | None = None, branch: typing.SupportsInt | typing.SupportsIndex = -1) -> IkResult:
        """
        Joint angles [rad] putting the tool at T (4, 4, base frame), the solution nearest q_seed: an IkResult (.ok, .q, .reason, .branch). solver: 'auto' (the closed form if has_closed_form, else 'numerical'), 'closed_form', 'numerical'. min_distance: {'wrist': rad, 'elbow': m, 'shoulder': m}, solutions closer to a singularity are refused (closed form). branch: 0..7 (IkResult.branch_bits) or -1 for any.
        """
    def ik_all(self, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], q_seed: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None) -> list[IkResult]:
        """
        Every solution within the joint limits (closed form; 2 pi equivalents included), as IkResults; [] if none (ik() says why). q_seed fixes the free joint at a singularity (default zeros).
        """
    def ik_batch(self, T: numpy.ndarray, q_seed: numpy.ndarray, solver: str = 'auto') -> dict:
        """
        ik for every pose of T (N, 4, 4), seeds (n,) for all or (N, n): {'q': (N, n) [rad] (NaN rows where it failed), 'ok': (N,), 'status': (N,) IkStatus codes, 'branch': (N,) branch bits}.
        """
    def jacobian(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Geometric Jacobian (6, n) of the tool origin, rows [v; w] in the base frame (Pinocchio's LOCAL_WORLD_ALIGNED): [m/s; rad/s] per rad/s.
        """
    def jacobian_batch(self, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        jacobian for every row of Q (N, n): (N, 6, n).
        """
    def jdot_qdot(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> numpy.typing.NDArray[numpy.float64]:
        """
        J̇(q, qd) qd (6,): the tool origin's acceleration [m/s^2; rad/s^2] in the base frame at qdd = 0 (Pinocchio's classical acceleration, LOCAL_WORLD_ALIGNED).
        """
    def manipulability(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> float:
        """
        Yoshikawa's sqrt(det(J J^T)) (n = 6; sqrt(det(J^T J)) for n < 6): 0 at a singularity.
        """
    def singularity_distances(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> dict:
        """
        {'wrist': angle between axes 4 and 6 folded into [0, pi/2] [rad], 'elbow': the wrist centre's distance from the plane of axes 2-3 [m], 'shoulder': its distance from axis 1 [m]}; each 0 at its singularity.
        """
    @property
    def dof(self) -> int:
        """
        Number of joints n.
        """
    @property
    def frames(self) -> list[str]:
        """
        Names fk(q, frame=...) takes: 'base', the model file's frames (URDF links, DH link names), 'tool'.
        """
    @property
    def has_closed_form(self) -> bool:
        """
        Whether the model has the geometry of the closed-form IK (a spherical wrist; spherical_arm.hpp).
        """
    @property
    def model(self) -> RobotModel:
        """
        The RobotModel (a copy).
        """
    @property
    def tool(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flange -> tool (4, 4).
        """
def auth_default_key_path() -> str:
    ...
def auth_load_key(path: str) -> bytes:
    """
    Read a key file as the engine does (raises RuntimeError naming the problem)
    """
def auth_sign(key: bytes, prefix: str, data: bytes) -> bytes:
    """
    HMAC-SHA-256(key, prefix || 0x00 || data) (densort/auth.hpp)
    """
def check_engine_config(path: str) -> None:
    """
    Raise ConfigError (a ValueError) naming the field if densort-engine would refuse this config.
    """
def controller_table() -> list[tuple[int, str, str, str, bool]]:
    """
    Every registered control law: (id, name, title, command interface, needs a network); densort/registry.hpp.
    """
def engine_config_help(markdown: bool = False) -> str:
    """
    The keys as `densort-engine --help-config` prints them (markdown: docs/reference/engine-config.md).
    """
def engine_config_keys() -> list:
    """
    The engine config's keys, in the order they are read (densort/engine_config.hpp): [{key, type, default, unit, choices, doc, range}]; range {lo, hi, lo_open, hi_open, whole, text} for a number, else None.
    """
def load_gains(path: str, dof: typing.SupportsInt | typing.SupportsIndex = 6) -> tuple[PidGains, VsGains, bool]:
    """
    Read a gains YAML file: (PidGains, VsGains, force).
    """
def load_robot(robot_file: str, drive_file: str = '', base_link: str = 'base_link', tip_link: str = 'flange') -> RobotModel:
    """
    Load a URDF or standard-DH YAML model and its drive file; errors name file and field.
    """
def load_scenario(path: str) -> Scenario:
    """
    Read a scenario YAML; errors name the file and field.
    """
def model_with_parameters(model: RobotModel, pi: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], coulomb_smoothing: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> RobotModel:
    """
    A copy of the model with these standard parameters; ValueError naming the link if one is not physical.
    """
def reason_table() -> list[tuple[int, str, str]]:
    """
    (code, name, text) of every reason code (densort/supervisor.hpp).
    """
def robot_frames(model: RobotModel) -> tuple[list, numpy.typing.NDArray[numpy.float64]]:
    """
    (joint_origins, flange): ^{i-1}T_i at q_i = 0 (joint i turns about its local z) and ^nT_flange, 4x4 each.
    """
def standard_parameters(model: RobotModel, payload: RigidBody | None = None) -> numpy.typing.NDArray[numpy.float64]:
    """
    The 13 n standard parameters of a model, payload merged into the last link.
    """
def state_table() -> list[tuple[int, str]]:
    """
    (code, name) of every supervisor state (densort/supervisor.hpp).
    """
def status_fields() -> list:
    """
    The status record's field list (densort/status.hpp), in status_t's order: [{name, lcm_type, count, per_joint, origin, doc}]; origin 'cycle' (every cycle), 'wire' (set as it is published), 'seal' (the MAC) or 'local' (not in status_t).
    """
JOINT_PARAMETERS: int = 13
