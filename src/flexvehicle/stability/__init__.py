"""Aeroelastic stability of the flexible vehicle: divergence dynamic pressure three ways (SPEC section 7).

- :mod:`~flexvehicle.stability.quasi_static` -- effective static stiffness of the deformed
  vehicle in pitch and yaw together (cross-derivatives included), effective static margins, the
  coupled and single-plane divergence pressures, the one-mode closed form;
- :mod:`~flexvehicle.stability.linear` -- Jacobian of the speed-held right-hand side,
  eigenvalues against the dynamic pressure, static divergence and flutter with the onset
  frequency;
- :mod:`~flexvehicle.stability.time_domain` -- nonlinear runs at fixed Mach and density,
  classified as decaying, oscillatory growing or diverging; bisection to 1 %;
- :mod:`~flexvehicle.stability.sweeps` -- parameter sweeps on local processes or Dask;
- :mod:`~flexvehicle.stability.table9` -- the paper's Table 9 comparison;
- :mod:`~flexvehicle.stability.analytic` -- the analytic reference cases (point-lift beam,
  Beal's follower-force flutter).
- :mod:`~flexvehicle.stability.servo` -- the closed autopilot loop (SPEC section 10): fin inputs
  and gyro, sampled loop with the co-simulation's delays, margins, critical rate gain.

Every method works at a straight-flight :class:`OperatingPoint` with gravity off and the axial-load
terms only when a thrust is given (:func:`analysis_options`).
"""

from .analytic import (
    BEAL_FLUTTER_LOAD_PARAMETER,
    NoAerodynamics,
    linear_aero_model,
    point_lift_divergence_parameter,
    uniform_beam_vehicle,
)
from .linear import (
    EigenBoundary,
    LinearizedSystem,
    SpeedHeldSystem,
    eigen_boundary,
    eigenvalues_along,
    linearize,
)
from .operating_point import OperatingPoint, analysis_options
from .quasi_static import (
    QuasiStaticDivergence,
    StaticDerivatives,
    effective_static_margin,
    one_mode_divergence,
    quasi_static_divergence,
    rigid_stability_lost_mach,
    static_derivatives,
)
from .sweeps import METHODS, StabilityCase, SweepResult, evaluate_case, run_cases, sweep
from .table9 import PUBLISHED_Q_DIV_PA, Table9, table9
from .time_domain import TimeDomainBoundary, TimeResponse, time_domain_divergence, time_response

__all__ = [
    "BEAL_FLUTTER_LOAD_PARAMETER", "EigenBoundary", "LinearizedSystem", "METHODS", "NoAerodynamics",
    "OperatingPoint", "PUBLISHED_Q_DIV_PA", "QuasiStaticDivergence", "SpeedHeldSystem", "StabilityCase",
    "StaticDerivatives", "SweepResult", "Table9", "TimeDomainBoundary", "TimeResponse", "analysis_options",
    "effective_static_margin", "eigen_boundary", "eigenvalues_along", "evaluate_case", "linear_aero_model",
    "linearize", "one_mode_divergence", "point_lift_divergence_parameter", "quasi_static_divergence",
    "rigid_stability_lost_mach", "run_cases", "static_derivatives", "sweep", "table9", "time_domain_divergence",
    "time_response", "uniform_beam_vehicle",
]
