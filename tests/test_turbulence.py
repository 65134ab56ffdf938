"""Dryden turbulence and the discrete gust (SPEC section 13; flexvehicle.turbulence).

Tolerances are statistical: each is about three standard errors of the estimate it bounds
(stated at each test), so a wrong discretization (Euler or Tustin at a coarse step, a wrong
variance factor, the u spectrum used for v) fails them while the fixed seeds keep the tests
deterministic.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from flexvehicle.errors import InputError
from flexvehicle.turbulence import (FT_M, KNOT_M_S, WindField, WindSettings, dryden_psd, dryden_psd_hz,
                                    dryden_scales, one_minus_cosine, path_to_ned, velocity_angles)


def test_scales_follow_mil_f_8785c():
    # medium/high altitude: L = 1750 ft; sigma from the 1e-3 curve of Fig. 7 (moderate)
    high = dryden_scales(1000.0, 2)  # 3281 ft: between the chart's 1750 ft (9.6) and 3750 ft (10.6)
    h_ft = 1000.0 / FT_M
    expected = (9.6 + (h_ft - 1750.0) / 2000.0 * (10.6 - 9.6)) * FT_M
    assert high.lengths == pytest.approx((1750 * FT_M,) * 3)
    assert high.sigmas == pytest.approx((expected,) * 3, rel=1e-12)
    # low altitude: at 1000 ft the formulas give L_u = L_v = L_w = h and sigma_u = sigma_w
    low = dryden_scales(1000.0 * FT_M, 3)
    assert low.lengths == pytest.approx((1000 * FT_M,) * 3, rel=1e-12)
    assert low.sigma_w_m_s == pytest.approx(0.1 * 45 * KNOT_M_S, rel=1e-12)
    assert low.sigma_u_m_s == pytest.approx(low.sigma_w_m_s, rel=1e-12)
    # below: L_w = h, sigma_u / sigma_w = (0.177 + 0.000823 h)^-0.4
    h = 300.0
    at = dryden_scales(h * FT_M, 1)
    assert at.length_w_m == pytest.approx(h * FT_M, rel=1e-12)
    assert at.sigma_u_m_s / at.sigma_w_m_s == pytest.approx((0.177 + 0.000823 * h) ** -0.4, rel=1e-12)
    assert at.length_u_m / at.length_w_m == pytest.approx((0.177 + 0.000823 * h) ** -1.2, rel=1e-12)
    # continuous through the interpolation band (1000-2000 ft), severity increases sigma
    for edge_ft in (1000.0, 2000.0):
        below, above = dryden_scales(edge_ft * FT_M * (1 - 1e-9), 2), dryden_scales(edge_ft * FT_M * (1 + 1e-9), 2)
        assert np.allclose(below.sigmas + below.lengths, above.sigmas + above.lengths, rtol=1e-6)
    assert dryden_scales(5000.0, 1).sigma_u_m_s < dryden_scales(5000.0, 2).sigma_u_m_s < dryden_scales(5000.0, 3).sigma_u_m_s
    assert dryden_scales(5000.0, 0).sigmas == (0.0, 0.0, 0.0)


def test_spectra_integrate_to_sigma_squared():
    for component in "uvw":
        value = quad(lambda w: float(dryden_psd(component, w, 2.0, 300.0)), 0.0, math.inf, limit=200)[0]
        assert value == pytest.approx(4.0, rel=1e-8)


def _ensemble(step_over_length, steps, members=4000, length=200.0):
    settings = dict(turbulence=0, sigma_m_s=(2.0, 2.0, 2.0), length_m=(length,) * 3)
    samples = np.empty((steps + 1, members, 3))
    for seed in range(members):
        field = WindField(WindSettings(seed=seed, **settings), 1000.0)
        samples[0, seed] = field.turbulence()
        for k in range(steps):
            field.advance(step_over_length * length, 1000.0)
            samples[k + 1, seed] = field.turbulence()
    return samples


@pytest.mark.parametrize("step_over_length", [0.01, 0.5])
def test_variance_and_correlation_exact_at_any_step(step_over_length):
    """Over an ensemble of 4000 seeds: the variance is sigma^2 at the start and after each of 4
    steps, and the correlation after k steps is the Dryden one, R_u = exp(-x/L),
    R_v = (1 - x/(2L)) exp(-x/L) at x = k dx, even at a step of half a length scale (where an
    Euler or Tustin discretization is off by tens of per cent). Standard error of a variance:
    2.2 %; of a correlation coefficient: < 1.6 %; tolerances 8 % and 0.05."""
    samples = _ensemble(step_over_length, 4)
    sigma2 = 4.0
    for k in range(5):
        assert np.allclose(samples[k].var(axis=0), sigma2, rtol=0.08)
        x = k * step_over_length
        expected = (math.exp(-x), (1 - x / 2) * math.exp(-x), (1 - x / 2) * math.exp(-x))
        measured = [np.corrcoef(samples[0, :, i], samples[k, :, i])[0, 1] for i in range(3)]
        assert measured == pytest.approx(expected, abs=0.05)


def test_welch_psd_matches_dryden_over_the_vehicle_band():
    """Moderate turbulence at 1000 m (sigma 3.16 m/s, L = 533 m) seen at 1000 m/s, sampled at the
    2 kHz of a 5e-4 s step for 120 s: the Welch PSD (16384-point Hann segments, 50 % overlap)
    averaged over each octave band from 1 to 128 Hz (the band the vehicle responds to: the
    rigid-body modes, then bending modes 1 and 2 at 26 and 70 Hz) matches the Dryden spectrum
    within three standard errors of the band average, 3 x 1.5 / sqrt(B T) for a band B Hz wide
    in a record T s long (1.5 / sqrt(B T) measured over seeds: 41 % for 1-2 Hz down to 3.6 % for
    64-128 Hz; the Welch bias from the 0.12 Hz resolution is under 1 % from 1 Hz up), and the
    record's variance lies within 15 % of sigma^2 (225 length scales flown: standard error
    about 6 %). Below 1 Hz the exact correlation test above covers the spectrum."""
    airspeed, dt, n = 1000.0, 5e-4, 240000
    field = WindField(WindSettings(turbulence=2, seed=20), 1000.0)
    record = np.empty((n, 3))
    for k in range(n):
        record[k] = field.turbulence()
        field.advance(airspeed * dt, 1000.0)
    scales = dryden_scales(1000.0, 2)
    frequency, psd = welch(record, fs=1 / dt, nperseg=16384, axis=0)
    edges = 2.0 ** np.arange(8)  # 1 .. 128 Hz
    duration = n * dt
    for i, component in enumerate("uvw"):
        reference = dryden_psd_hz(component, frequency, scales.sigmas[i], scales.lengths[i], airspeed)
        for low, high in zip(edges[:-1], edges[1:]):
            band = (frequency >= low) & (frequency < high)
            ratio = psd[band, i].mean() / reference[band].mean()
            tolerance = 3 * 1.5 / math.sqrt((high - low) * duration)
            assert ratio == pytest.approx(1.0, abs=tolerance), (component, low, high, ratio)
        assert record[:, i].var() == pytest.approx(scales.sigmas[i] ** 2, rel=0.15)


def test_transverse_spectrum_is_not_the_longitudinal_one():
    # guard of the test above: the two shapes differ by more than its tolerance in that band
    f = np.array([1.0, 4.0])
    ratio = dryden_psd_hz("v", f, 1.0, 533.4, 1000.0) / dryden_psd_hz("u", f, 1.0, 533.4, 1000.0)
    assert np.all(ratio > 1.4)


def test_discrete_gust_shape_exact():
    vm, dm, start = 8.0, 120.0, 500.0
    x = start + np.array([-1.0, 0.0, dm / 2, dm, 1.5 * dm, 2 * dm, 2 * dm + 1.0])
    values = one_minus_cosine(x, vm, dm, start)
    assert values.tolist() == pytest.approx([0.0, 0.0, vm / 2, vm, vm / 2, 0.0, 0.0], abs=1e-12)
    # through the field, no turbulence: the gust on the chosen component only, at the flown distance
    for direction in (1, 2, 3):
        field = WindField(WindSettings(gust_amplitude_m_s=vm, gust_length_m=dm, gust_start_m=start,
                                       gust_direction=direction), 1000.0)
        for step in range(40):
            field.advance(17.0, 1000.0)
            components = field.path_components()
            expected = 0.5 * vm * (1 - math.cos(math.pi * (field.distance_m - start) / dm)) \
                if 0 <= field.distance_m - start <= 2 * dm else 0.0
            assert components[direction - 1] == expected
            assert [c for i, c in enumerate(components) if i != direction - 1] == [0.0, 0.0]
    # level flight north: the w gust is wind_down, the v gust wind_east
    assert path_to_ned(0.0, 0.0, 0.0, 0.0, 3.0) == pytest.approx((0.0, 0.0, 3.0))
    assert path_to_ned(0.0, 0.0, 0.0, 2.0, 0.0) == pytest.approx((0.0, 2.0, 0.0))


def test_path_frame_is_orthonormal_and_follows_the_velocity():
    rng = np.random.default_rng(3)
    for _ in range(20):
        gamma, chi = rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1)
        axes = np.array([path_to_ned(gamma, chi, *e) for e in np.eye(3)]).T
        assert np.allclose(axes.T @ axes, np.eye(3), atol=1e-14)
        assert np.linalg.det(axes) == pytest.approx(1.0)
        velocity = 700.0 * axes[:, 0]
        assert velocity_angles(*velocity) == pytest.approx((gamma, chi), abs=1e-12)


def test_same_seed_same_field_bit_for_bit_and_state_restores():
    def record(seed, restore_at=None):
        field = WindField(WindSettings(turbulence=3, seed=seed, mean_wind_ned_m_s=(5.0, -2.0, 0.0),
                                       gust_amplitude_m_s=4.0, gust_length_m=50.0), 300.0)
        values, saved = [], None
        for k in range(500):
            if k == restore_at:
                saved = field.state_dict()
            field.advance(0.3 + 0.001 * k, 300.0 - 0.1 * k)
            values.append(field.ned(0.01 * k, -0.02 * k))
        if saved is not None:
            field.load_state_dict(saved)
            for k in range(restore_at, 500):
                field.advance(0.3 + 0.001 * k, 300.0 - 0.1 * k)
                assert field.ned(0.01 * k, -0.02 * k) == values[k]
        return np.array(values)

    a, b = record(11), record(11, restore_at=250)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, record(12))


def test_bad_settings_are_one_line_errors():
    for kwargs, text in ((dict(turbulence=4), "turbulence = 4"), (dict(seed=-1), "seed = -1"),
                         (dict(sigma_m_s=(1.0, -1.0, 0.0)), "sigma_m_s"),
                         (dict(gust_amplitude_m_s=3.0), "gust_length_m = 0.0 must be > 0"),
                         (dict(gust_direction=4), "gust_direction = 4"),
                         (dict(mean_wind_ned_m_s=(0.0, math.nan, 0.0)), "mean_wind_ned_m_s")):
        with pytest.raises(InputError, match=text.replace("(", r"\(")) as error:
            WindSettings(**kwargs).validated()
        assert "\n" not in str(error.value)
    assert WindSettings(turbulence="moderate").turbulence == 2
    field = WindField(WindSettings(turbulence=1), 1000.0)
    with pytest.raises(InputError, match="flown distance"):
        field.advance(-1.0, 1000.0)
