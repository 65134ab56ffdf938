"""The standalone Wind FMU's model class (native/runtime/wind_fmu.c) in process (SPEC sections 11, 13).

Its field is wind.c (bit for bit flexvehicle.turbulence given the normals: tests/test_runtime_wind.py)
driven by its own portable generator (xoshiro256** + polar normals), since a standalone FMU has no
numpy: the same seed gives this FMU the same field bit for bit, with the statistics of the Python
field, not its sample path. So: the normals are standard normal and independent (moments, a
Kolmogorov-Smirnov test, lag correlations over 10^6 draws), the FMU's turbulence has the Dryden
spectrum (Welch, octave bands) and variance, a gust without turbulence is the Python field's
exactly, and the parameter and input checks give the Python FMU's messages.
"""

from __future__ import annotations

import ctypes
import math
import sys

import numpy as np
import pytest

from flexvehicle.turbulence import WindField, WindSettings, dryden_psd_hz, dryden_scales
from fmu_support import ROOT

library_module = pytest.importorskip("flexvehicle.runtime.library")
try:
    library_module.library()
except Exception as error:  # no C compiler: the whole module is skipped with the reason
    pytest.skip(f"C runtime unavailable: {error}", allow_module_level=True)

from flexvehicle.runtime import ModelInstance  # noqa: E402

if str(ROOT / "fmu") not in sys.path:
    sys.path.insert(0, str(ROOT / "fmu"))
from wind_fmu import INTEGER_PARAMETERS, OUTPUTS, REAL_INPUTS, REAL_PARAMETERS, wind_settings  # noqa: E402

OK, DISCARD, ERROR = 0, 2, 3


def normals(seed: int, count: int) -> np.ndarray:
    lib = library_module.library()
    function = lib.fv_wind_rng_normals
    function.restype = None
    function.argtypes = [ctypes.c_uint64, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    out = np.zeros(count)
    function(seed, count, out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    return out


def test_variable_table_is_the_python_fmus():
    with ModelInstance("fv_wind_class") as wind:
        names = sorted(wind.variables, key=lambda name: wind.variables[name][0])
    expected = ([p[0] for p in REAL_PARAMETERS] + [p[0] for p in INTEGER_PARAMETERS] + [p[0] for p in REAL_INPUTS]
                + list(OUTPUTS))
    assert names == expected


def test_normals_are_standard_and_independent():
    """10^6 normals: mean and variance within 4 standard errors, skewness and excess kurtosis
    within 4 standard errors (sqrt(6/n), sqrt(24/n)), Kolmogorov-Smirnov p > 1e-3, the lag 1-5
    correlations below 4 / sqrt(n); the same seed the same numbers, another seed others."""
    from scipy.stats import kstest

    n = 1_000_000
    x = normals(7, n)
    assert abs(x.mean()) < 4 / math.sqrt(n)
    assert abs(x.var() - 1.0) < 4 * math.sqrt(2 / n)
    z = (x - x.mean()) / x.std()
    assert abs(np.mean(z ** 3)) < 4 * math.sqrt(6 / n)
    assert abs(np.mean(z ** 4) - 3.0) < 4 * math.sqrt(24 / n)
    assert kstest(x, "norm").pvalue > 1e-3
    for lag in range(1, 6):
        assert abs(np.corrcoef(x[:-lag], x[lag:])[0, 1]) < 4 / math.sqrt(n)
    assert np.array_equal(normals(7, 1000), x[:1000])
    assert not np.array_equal(normals(8, 1000), x[:1000])


def fly(parameters: dict, steps: int, dt: float, airspeed=1000.0, altitude=1000.0, angles=(0.0, 0.0)):
    """Outputs (steps + 1, 6) of a Wind instance flown at constant inputs."""
    with ModelInstance("fv_wind_class") as wind:
        for name, value in parameters.items():
            assert wind.set(name, value) == OK
        for name, value in zip(("airspeed", "altitude", "flight_path_angle", "heading"),
                               (airspeed, altitude, *angles)):
            wind.set(name, value)
        assert wind.enter_initialization(0.0) == OK and wind.exit_initialization() == OK, wind.messages
        record = np.empty((steps + 1, 6))
        record[0] = [wind.get(name) for name in OUTPUTS]
        for k in range(steps):
            assert wind.do_step(k * dt, dt) == OK
            record[k + 1] = [wind.get(name) for name in OUTPUTS]
    return record


def test_fmu_turbulence_has_the_dryden_spectrum_and_variance():
    """Moderate turbulence at 1000 m seen at 1000 m/s, 1 kHz for 60 s: the Welch PSD of each
    component averaged over each octave from 1 to 64 Hz within three standard errors of the band
    average (3 x 1.5 / sqrt(B T), as tests/test_turbulence.py), the variance within 20 % of
    sigma^2 (113 length scales flown: standard error about 9 %)."""
    from scipy.signal import welch

    dt, n = 1e-3, 60000
    record = fly({"turbulence": 2, "seed": 20}, n, dt)[:, 3:]
    scales = dryden_scales(1000.0, 2)
    frequency, psd = welch(record, fs=1 / dt, nperseg=8192, axis=0)
    duration = n * dt
    for i, component in enumerate("uvw"):
        reference = dryden_psd_hz(component, frequency, scales.sigmas[i], scales.lengths[i], 1000.0)
        for low, high in zip(2.0 ** np.arange(6), 2.0 ** np.arange(1, 7)):
            band = (frequency >= low) & (frequency < high)
            ratio = psd[band, i].mean() / reference[band].mean()
            assert ratio == pytest.approx(1.0, abs=3 * 1.5 / math.sqrt((high - low) * duration)), (component, low)
        assert record[:, i].var() == pytest.approx(scales.sigmas[i] ** 2, rel=0.2)


def test_fmu_field_stationary_from_the_start_same_seed_same_bytes():
    """Over 2000 seeds the components have variance sigma^2 at the start and after a step of half
    a length scale (within 4 standard errors, 4 x sqrt(2 / 2000) = 13 %; a transverse state
    started with a wrong derivative covariance is 18 % off there); a seed repeats bit for bit; an FMU state saved mid-flight and
    restored gives the same continuation."""
    scales = dryden_scales(1000.0, 3)
    half_length_s = 0.5 * scales.length_v_m / 1000.0  # one step of half a length scale at 1000 m/s
    records = np.array([fly({"turbulence": 3, "seed": seed}, 1, half_length_s)[:, 3:] for seed in range(2000)])
    for k in range(2):  # at the start and after the step: the derivative state starts stationary too
        assert records[:, k].var(axis=0) == pytest.approx(np.square(scales.sigmas), rel=0.13), k
    a, b = fly({"turbulence": 2, "seed": 5}, 200, 1e-3), fly({"turbulence": 2, "seed": 5}, 200, 1e-3)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, fly({"turbulence": 2, "seed": 6}, 200, 1e-3))
    with ModelInstance("fv_wind_class") as wind:
        wind.set("turbulence", 2)
        wind.set("seed", 5)
        wind.enter_initialization(0.0)
        wind.exit_initialization()
        for k in range(100):
            wind.do_step(k * 1e-3, 1e-3)
        saved = wind.save_state()
        first = []
        for k in range(100, 150):
            wind.do_step(k * 1e-3, 1e-3)
            first.append(wind.get("wind_down"))
        assert wind.restore_state(saved) == OK
        again = []
        for k in range(100, 150):
            wind.do_step(k * 1e-3, 1e-3)
            again.append(wind.get("wind_down"))
    assert first == again and first == a[101:151, 2].tolist()


def test_gust_without_turbulence_is_the_python_fields_exactly():
    """No randomness: the 1 - cosine gust and the mean wind, turned by the held path angles, bit
    for bit the Python field's (the same wind.c arithmetic)."""
    parameters = {"gust_amplitude": 12.0, "gust_length": 80.0, "gust_start": 30.0, "gust_direction": 2,
                  "mean_wind_north": 3.0, "mean_wind_east": -2.0, "mean_wind_down": 0.5}
    angles = (0.2, -1.1)
    record = fly(parameters, 300, 1e-3, airspeed=650.0, altitude=800.0, angles=angles)
    field = WindField(wind_settings({**{p[0]: p[1] for p in REAL_PARAMETERS}, **{p[0]: p[1] for p in INTEGER_PARAMETERS},
                                     **parameters}), 800.0)
    for k in range(301):
        assert record[k].tolist() == [*field.ned(*angles), *field.path_components()], k
        field.advance(650.0 * 1e-3, 800.0)
    assert record[:, 4].max() == pytest.approx(12.0, rel=1e-3)


def python_message(parameters: dict) -> str:
    values = {**{p[0]: p[1] for p in REAL_PARAMETERS}, **{p[0]: p[1] for p in INTEGER_PARAMETERS}, **parameters}
    try:
        wind_settings(values)
    except ValueError as error:
        return f"invalid parameter: {error}"
    raise AssertionError("the Python FMU accepted it")


@pytest.mark.parametrize("parameters", [
    {"turbulence": 5}, {"seed": -1}, {"sigma_u": -1.0}, {"length_w": -3.5}, {"mean_wind_east": math.nan},
    {"gust_amplitude": 5.0}, {"gust_length": -2.0}, {"gust_direction": 4}, {"gust_start": math.inf},
])
def test_bad_parameter_is_the_python_fmus_message(parameters):
    with ModelInstance("fv_wind_class") as wind:
        for name, value in parameters.items():
            wind.set(name, value)
        wind.enter_initialization(0.0)
        assert wind.exit_initialization() == ERROR
        assert wind.last_message() == python_message(parameters)
        assert math.isnan(wind.get("wind_north"))
        assert wind.do_step(0.0, 1e-3) == ERROR


def test_bad_inputs_discard_the_step_and_leave_the_field():
    with ModelInstance("fv_wind_class") as wind:
        wind.set("turbulence", 2)
        wind.enter_initialization(0.0)
        assert wind.exit_initialization() == OK
        before = wind.save_state()
        wind.set("airspeed", -1.0)
        assert wind.do_step(0.0, 1e-3) == DISCARD
        assert wind.last_message() == "doStep at t = 0.0 s rejected: input airspeed = -1.0 m/s must be >= 0"
        wind.set("airspeed", 1000.0)
        wind.set("heading", math.nan)
        assert wind.do_step(0.0, 1e-3) == DISCARD
        assert wind.last_message() == "doStep at t = 0.0 s rejected: input heading = nan is not finite"
        wind.set("heading", 0.0)
        assert wind.save_state() == before  # the inputs as before: nothing else changed
        assert wind.do_step(0.0, 1e-3) == OK
        # a fixed parameter after initialization: ignored with a warning
        assert wind.set("seed", 3) == 1 and wind.get("seed") == 0
