"""prr3jax: kinematics and joint-force dynamics of the 3-PRR planar parallel robot in JAX.

Implements S. Staicu, "Calculus of joint forces in dynamics of a 3-PRR planar parallel robot":
inverse kinematics (eqs. 1-5), velocities and accelerations (eqs. 6, 9), virtual motions
(eqs. 7-8), and every joint force by the principle of virtual work (eqs. 10-17), checked against
Newton-Euler. Routines are pure; callers ``jax.jit`` / ``jax.vmap`` / ``jax.grad`` them.
"""

from .accumulate import GRADIENT_CHUNK as GRADIENT_CHUNK
from .accumulate import summed_value_and_grad as summed_value_and_grad
from .assembly import AssemblyModes as AssemblyModes
from .assembly import forward_kinematics_all as forward_kinematics_all
from .checks import NearSingularityWarning as NearSingularityWarning
from .checks import WorkspaceError as WorkspaceError
from .checks import check_motion as check_motion
from .design import Constraints as Constraints
from .design import DesignError as DesignError
from .design import Payload as Payload
from .design import Workspace as Workspace
from .design import design_from_params as design_from_params
from .design import design_params as design_params
from .design import make_problem as make_problem
from .design import moving_mass as moving_mass
from .design import optimize as optimize
from .design import paper_design as paper_design
from .design import pareto_front as pareto_front
from .design import sweep as sweep
from .design import verify_design as verify_design
from .dynamics import METHODS as METHODS
from .dynamics import BodyWrenches as BodyWrenches
from .dynamics import body_wrenches as body_wrenches
from .dynamics import inverse_dynamics as inverse_dynamics
from .dynamics import paper_components as paper_components
from .forward import ForwardSimulation as ForwardSimulation
from .forward import ForwardSimulationError as ForwardSimulationError
from .forward import PlatformAcceleration as PlatformAcceleration
from .forward import TaskSpaceDynamics as TaskSpaceDynamics
from .forward import computed_torque as computed_torque
from .forward import forward_dynamics as forward_dynamics
from .forward import simulate_forward as simulate_forward
from .forward import task_space_dynamics as task_space_dynamics
from .friction import Friction as Friction
from .identification import Excitation as Excitation
from .identification import Identification as Identification
from .identification import excitation_trajectory as excitation_trajectory
from .identification import identify as identify
from .kinematics import FLAG_NONFINITE as FLAG_NONFINITE
from .kinematics import FLAG_OVERFLOW as FLAG_OVERFLOW
from .kinematics import FLAG_PARALLEL as FLAG_PARALLEL
from .kinematics import FLAG_SERIAL as FLAG_SERIAL
from .kinematics import FLAG_UNREACHABLE as FLAG_UNREACHABLE
from .kinematics import Diagnostics as Diagnostics
from .kinematics import LegCoordinates as LegCoordinates
from .kinematics import RelativeAccelerations as RelativeAccelerations
from .kinematics import RelativeRates as RelativeRates
from .kinematics import default_tolerances as default_tolerances
from .kinematics import describe_flags as describe_flags
from .kinematics import diagnostics as diagnostics
from .kinematics import forward_kinematics as forward_kinematics
from .kinematics import inverse_jacobian as inverse_jacobian
from .kinematics import inverse_kinematics as inverse_kinematics
from .kinematics import platform_jacobian as platform_jacobian
from .kinematics import relative_accelerations as relative_accelerations
from .kinematics import relative_velocities as relative_velocities
from .kinematics import rotation_matrices as rotation_matrices
from .model import LEG_NAMES as LEG_NAMES
from .model import PARAM_FIELDS as PARAM_FIELDS
from .model import STATIC_FIELDS as STATIC_FIELDS
from .model import RobotParams as RobotParams
from .model import paper_params as paper_params
from .model import with_payload as with_payload
from .motion import PAPER_EXAMPLES as PAPER_EXAMPLES
from .motion import PlatformMotion as PlatformMotion
from .motion import motion_from_function as motion_from_function
from .motion import motion_from_samples as motion_from_samples
from .motion import motion_from_waypoints as motion_from_waypoints
from .motion import paper_motion as paper_motion
from .newton_euler import energy_rate as energy_rate
from .newton_euler import mechanical_energy as mechanical_energy
from .regressor import INERTIAL_PARAMETER_NAMES as INERTIAL_PARAMETER_NAMES
from .regressor import LOAD_NAMES as LOAD_NAMES
from .regressor import BaseParameters as BaseParameters
from .regressor import base_parameters as base_parameters
from .regressor import inertial_parameters as inertial_parameters
from .regressor import load_regressor as load_regressor
from .regressor import with_inertial_parameters as with_inertial_parameters
from .results import JointLoads as JointLoads
from .results import PaperLoads as PaperLoads
from .workspace import Envelope as Envelope
from .workspace import LoadMap as LoadMap
from .workspace import PeakMap as PeakMap
from .workspace import dynamic_envelope as dynamic_envelope
from .workspace import load_map as load_map
from .workspace import peak_map as peak_map

__version__ = "0.1.0"
