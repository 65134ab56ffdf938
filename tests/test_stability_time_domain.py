"""Time-domain stability: classification of responses, and the bisection against the eigenvalues."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.stability import (
    OperatingPoint,
    analysis_options,
    eigen_boundary,
    linearize,
    time_domain_divergence,
    time_response,
)
from flexvehicle.stability.time_domain import classify, default_step_s

MACH = 3.3


@pytest.fixture(scope="module")
def model_a():
    return build_model(None, None, analysis_options(ModelOptions(n_bending_modes=3)))


def synthetic(rate, omega, times):
    """Two scaled states: a mode e^(rate t) cos(omega t) and a fast decaying one."""
    slow = np.exp(rate * times) * np.cos(omega * times)
    fast = 0.5 * np.exp(-20.0 * times) * np.cos(100.0 * times)
    return np.stack([slow, fast], axis=1)


@pytest.mark.parametrize("rate, omega, expected", [
    (-0.5, 0.0, "decaying"), (-0.5, 20.0, "decaying"), (0.3, 0.0, "diverging"),
    (0.3, 20.0, "oscillatory_growing"), (0.05, 0.0, "diverging"), (-0.05, 0.0, "decaying"),
])
def test_classification_of_synthetic_responses(rate, omega, expected):
    times = np.linspace(0.0, 4.0, 4001)
    classification, ratio, sign_changes = classify(times, synthetic(rate, omega, times), stopped_early=False)
    assert classification == expected
    assert ratio == pytest.approx(math.exp(rate * 1.0), rel=0.05)  # quarters of 4 s are 1 s apart
    assert (sign_changes >= 2) == (omega > 0.0)


def test_a_run_stopped_at_the_angle_limit_counts_as_growing():
    times = np.linspace(0.0, 1.0, 101)
    assert classify(times, synthetic(5.0, 0.0, times), stopped_early=True)[0] == "diverging"


def test_runs_below_and_above_the_eigenvalue_boundary(model_a):
    boundary = eigen_boundary(model_a, OperatingPoint(MACH, 1.0)).value
    below = time_response(model_a, OperatingPoint(MACH, 0.97 * boundary))
    above = time_response(model_a, OperatingPoint(MACH, 1.03 * boundary))
    assert below.classification == "decaying"
    assert above.classification == "diverging"
    # the late growth rate of the run is the crossing eigenvalue
    rate = linearize(model_a, OperatingPoint(MACH, 1.03 * boundary)).eigenvalues[0].real
    t, alpha = above.times_s, above.alpha_rad
    late = t > 2.0
    measured = np.polyfit(t[late], np.log(np.abs(alpha[late])), 1)[0]
    assert measured == pytest.approx(rate, rel=0.02)
    # divergence in the combined alpha = beta direction (SPEC section 6)
    assert above.beta_rad[-1] == pytest.approx(above.alpha_rad[-1], rel=0.02)
    assert above.step_s == pytest.approx(default_step_s(model_a), rel=0.01)


def test_time_domain_bisection_and_jacobian_eigenvalues_of_one_model_agree_and_match_the_spec(model_a):
    """Two methods on the same right-hand side (a consistency check, not an independent one:
    both inherit any error of model.rhs), and the SPEC's independent prototype figure 1.083e6."""
    eigen = eigen_boundary(model_a, OperatingPoint(MACH, 1.0)).value
    boundary = time_domain_divergence(model_a, MACH, guess_pa=1.0e6)
    assert boundary.kind == "divergence"
    low, high = boundary.bracket_pa
    assert high / low - 1.0 <= 0.01
    assert boundary.dynamic_pressure_pa == pytest.approx(eigen, rel=0.02)
    assert boundary.dynamic_pressure_pa == pytest.approx(1.083e6, rel=0.02)
    classes = dict(boundary.runs)
    assert classes[low] == "decaying" and classes[high] == "diverging"


def test_rigidly_unstable_vehicle_grows_at_the_lowest_pressure(model_a):
    boundary = time_domain_divergence(model_a, 4.2, guess_pa=1.0e3, min_dynamic_pressure_pa=1.0e3, duration_s=2.0)
    assert boundary.dynamic_pressure_pa == 0.0


def test_time_domain_argument_errors(model_a):
    with pytest.raises(InputError, match="tolerance"):
        time_domain_divergence(model_a, MACH, tolerance=0.0)
    with pytest.raises(InputError, match="duration_s"):
        time_response(model_a, OperatingPoint(MACH, 1.0e6), duration_s=-1.0)
    with pytest.raises(InputError, match="step_s"):
        time_response(model_a, OperatingPoint(MACH, 1.0e6), duration_s=1.0, step_s=0.5)
