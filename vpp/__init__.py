"""vpp: prescribed performance control with vanishing vector fields, on a Pinocchio-simulated arm.

Modules, one idea of the paper each:
  performance      rho(t), alpha(t) (3)
  transformation   T, V, h, h' (7)-(13) and the classical log transformation
  invariant_set    Theorem 1: condition (17), varsigma1/2, ell (24), Remarks 1-2
  scalar           the scalar system (1) under control (14)
  robot            Pinocchio models; operational-space terms (26)-(30); IK
  controllers      VPP (31)-(32), impedance, switched impedance, classical PPC
  laws             the registry of the laws (name, class, gains, Theorem 1 or not)
  disturbances     tanh pulse, spring obstacle, user spring; their sum
  trajectory       the quintic desired trajectory of Section IV (paper_trajectory: the task on a robot)
  integrators      Runge-Kutta(-Nystroem) tables of the plant integration
  records          per-instant records, samples and run time series
  plant            the plant's acceleration under zero-order hold (ABA, u - J^T Fc)
  plant_trace      the plant between control instants: the state after every plant step
  simulation       stepping object, run() and run_traced(); ZOH control, RK3 plant on ABA
  theorem2         Theorem 2 on the robot: the force levels proven / estimated, stiffness
  zoh_loop         the linearised zero-order-hold loop and its stability boundary in closed form
  task_inertia     Mp along the paper's task: its poses, the eigenvalues, lambda_min(t)
  zoh_margins      the margins of the sampled loop (critical k, critical rate) by bisection
  sampling         sampled-data (zero-order hold) verdict of the laws at a rate; the rate a law needs
  pulse_metrics    the numbers of a pulse run (vpp pulse --json, summary.json)
  experiments      Section IV: pulse, threshold, obstacle
  tables           column tables and the one CSV format
  reproduce/       vpp figures: Section IV on one process pool, typed summary, claims, report, plots
  cli/             the vpp command, one module per subcommand
"""

from vpp.controllers import (
    COMPLIANT,
    STIFF,
    VPP,
    ClassicalPPC,
    Impedance,
    ImpedanceGains,
    SwitchedGains,
    SwitchedImpedance,
    VPPGains,
)
from vpp.disturbances import Disturbances, Pulse, SpringObstacle, UserSpring
from vpp.errors import (
    FunnelViolation,
    InvalidParameter,
    NoInvariantSet,
    SimulationDiverged,
    SingularConfiguration,
    UnreachableTarget,
    VppError,
)
from vpp.laws import LAWS, Law, law, make_controller
from vpp.performance import Performance
from vpp.records import Record
from vpp.robot import Robot, load
from vpp.simulation import RunResult, Sample, SimConfig, Simulation, run
from vpp.trajectory import Quintic

__version__ = "0.1.0"

__all__ = [
    "COMPLIANT",
    "LAWS",
    "Disturbances",
    "Law",
    "Record",
    "STIFF",
    "VPP",
    "ClassicalPPC",
    "FunnelViolation",
    "Impedance",
    "ImpedanceGains",
    "InvalidParameter",
    "NoInvariantSet",
    "Performance",
    "Pulse",
    "Quintic",
    "Robot",
    "RunResult",
    "Sample",
    "SimConfig",
    "Simulation",
    "SimulationDiverged",
    "SingularConfiguration",
    "SpringObstacle",
    "SwitchedGains",
    "SwitchedImpedance",
    "UnreachableTarget",
    "UserSpring",
    "VPPGains",
    "VppError",
    "law",
    "load",
    "make_controller",
    "run",
]
