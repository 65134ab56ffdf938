"""flexvehicle: aeroelastic stability of flexible supersonic flight vehicles.

The package holds the physics and analysis, and no FMI code:

- :mod:`flexvehicle.ganam` -- global nonlinear aerodynamic models (GANAM) fitted with
  multivariate orthogonal modeling functions (paper section 2.9),
- :mod:`flexvehicle.aero` -- the vehicle's aerodynamic model set (CA, CY, CN, Cl, Cm, Cn),
- :mod:`flexvehicle.vehicle` and :mod:`flexvehicle.structure` -- vehicle data and free-free
  modal analysis,
- :mod:`flexvehicle.dynamics`, :mod:`flexvehicle.integrate`, :mod:`flexvehicle.simulate` --
  equations of motion, RK4 and monolithic flight simulation,
- :mod:`flexvehicle.stability` -- divergence dynamic pressure three ways.

SI units everywhere inside (m, kg, s, N, rad, Pa); degrees only at user-facing edges.
"""

__version__ = "0.1.0"
