"""Stop conditions: end a co-simulation early, with the reason, when its results stop meaning anything.

A stop condition is an object with ``bind(components)`` (called once by the master, to prepare
its readers) and ``check(time_s) -> str | None`` (called at every communication point after
the step; a string ends the run and becomes its reason).

:class:`AngleLimit` is the divergence criterion of SPEC section 6: the run stops when |alpha| or
|beta| exceeds the limit (10 deg by default; the aerodynamic models are fitted within +-6 deg)
or either angle becomes non-finite. Its reasons read like the monolithic simulation's
(:func:`flexvehicle.simulate.simulate`), e.g. ``|alpha| = 10.012 deg exceeded the limit 10 deg
at t = 4.291 s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from flexvehicle.constants import DEG_PER_RAD, RAD_PER_DEG

from .errors import InputError


class AngleLimit:
    """Stop when an angle output exceeds a limit in magnitude or becomes non-finite.

    Parameters
    ----------
    component : str
        The component with the angle outputs (e.g. ``FlexibleVehicle``).
    limit_deg : float
        Limit on the magnitude [deg] (> 0; SPEC section 6: 10 deg).
    angles : sequence of str
        Output names of the angles [rad]; ``("alpha", "beta")``.
    """

    def __init__(self, component: str, limit_deg: float = 10.0, angles: Sequence[str] = ("alpha", "beta")):
        if not (math.isfinite(limit_deg) and limit_deg > 0.0):
            raise InputError(f"divergence limit {limit_deg!r} deg must be > 0")
        self.component = component
        self.limit_deg = float(limit_deg)
        self.limit_rad = self.limit_deg * RAD_PER_DEG
        self.angles = tuple(angles)
        self._read = None

    def bind(self, components: Mapping[str, object]) -> None:
        if self.component not in components:
            raise InputError(f"divergence criterion: there is no component {self.component!r}")
        self._read = components[self.component].reader(self.angles)

    def check(self, time_s: float) -> str | None:
        """The reason to stop at ``time_s``, or None."""
        values = self._read()
        worst_index, worst = 0, -1.0
        for index, value in enumerate(values):
            if not math.isfinite(value):
                return (f"{self.component}.{self.angles[index]} became non-finite ({value}) at "
                        f"t = {time_s:.6g} s")
            if abs(value) > worst:
                worst_index, worst = index, abs(value)
        if worst > self.limit_rad:
            return (f"|{self.angles[worst_index]}| = {worst * DEG_PER_RAD:.3f} deg exceeded the "
                    f"limit {self.limit_deg:g} deg at t = {time_s:.6g} s")
        return None
