"""GANAM: global nonlinear aerodynamic models by multivariate orthogonal functions.

The paper's section 2.9 (after Morelli, 1995), as fixed by SPEC section 5::

    from flexvehicle.ganam import fit
    model = fit(data, "CN", ["alpha", "beta", "mach"], max_order=3)
    model.terms, model.coefficients, model.equation(), model.predict(data)

- :func:`fit` -- candidates, two-pass modified Gram-Schmidt, DERR ranking, PSE selection,
- :class:`GanamModel` -- the fitted polynomial (predict, gradient, equation, JSON, mirror),
- :class:`GanamInputError` -- bad input (a ``ValueError`` via ``flexvehicle.errors.InputError``).
"""

from .candidates import candidate_exponents, parse_term, term_name
from .errors import GanamInputError
from .fit import fit, selection_statistics, sigma0_squared
from .model import GanamModel

__all__ = [
    "GanamInputError",
    "GanamModel",
    "candidate_exponents",
    "fit",
    "parse_term",
    "selection_statistics",
    "sigma0_squared",
    "term_name",
]
