"""GANAM: global nonlinear aerodynamic models by multivariate orthogonal functions.

The paper's section 2.9 (after Morelli, 1995), as fixed by SPEC section 5::

    from flexvehicle.ganam import fit, load_database
    data = load_database("examples/vehicle_a_synthetic_aero.csv")  # alpha_deg -> alpha [rad]
    model = fit(data, "CN", ["alpha", "beta", "mach"], max_order=3)
    model.terms, model.coefficients, model.equation(), model.predict(data)

- :func:`fit` -- candidates, orthogonal functions (Householder QR of [X y], or two-pass
  modified Gram-Schmidt), DERR ranking, PSE selection (Morelli's sigma0^2 or the residual
  estimate with Mallows' k = 2) or K-fold cross-validation,
- :func:`holdout_report` -- held-out RMS error of the selected and of the full candidate model,
- :func:`load_database` -- a database CSV as columns (``_deg`` columns in radians),
- :class:`GanamModel` -- the fitted polynomial (predict, gradient, equation, JSON, mirror),
- :class:`GanamInputError` -- bad input (a ``ValueError`` via ``flexvehicle.errors.InputError``).
"""

from .candidates import candidate_exponents, parse_term, term_name
from .errors import GanamInputError
from .dataio import load_database
from .fit import fit, full_candidate_model, selection_statistics, sigma0_squared
from .model import GanamModel
from .validation import holdout_report, kfold_indices

__all__ = [
    "GanamInputError",
    "GanamModel",
    "candidate_exponents",
    "fit",
    "full_candidate_model",
    "holdout_report",
    "kfold_indices",
    "load_database",
    "parse_term",
    "selection_statistics",
    "sigma0_squared",
    "term_name",
]
