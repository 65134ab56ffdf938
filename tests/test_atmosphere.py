"""U.S. Standard Atmosphere 1976: published values, ambiance, continuity, physics, errors."""

import math

import numpy as np
import pytest

from flexvehicle import atmosphere
from flexvehicle.atmosphere import Atmosphere, geometric_altitude_m, us1976, us1976_scalar
from flexvehicle.errors import InputError

# Table 4 of the 1976 standard: base geopotential altitude [m'], molecular temperature [K],
# pressure [Pa] of each layer, as printed (7 significant digits).
STANDARD_LAYER_TABLE = [
    (0.0, 288.15, 101325.0),
    (11000.0, 216.65, 22632.06),
    (20000.0, 216.65, 5474.889),
    (32000.0, 228.65, 868.0187),
    (47000.0, 270.65, 110.9063),
    (51000.0, 270.65, 66.93887),
    (71000.0, 214.65, 3.956420),
]

# Tabulated values of the standard at geometric altitudes (5 significant digits):
# Z [m], T [K], P [Pa], rho [kg/m^3], a [m/s].
STANDARD_TABLE = [
    (0.0, 288.150, 1.01325e5, 1.2250, 340.294),
    (20000.0, 216.650, 5.5293e3, 8.8910e-2, 295.07),
    (32000.0, 228.490, 8.8906e2, 1.3555e-2, 303.02),
    (86000.0, 186.87, 3.7338e-1, 6.958e-6, 274.10),
]


def test_layer_base_values_reproduce_the_standards_table_4():
    for (h_b, t_b, p_b), t, p, h in zip(STANDARD_LAYER_TABLE, atmosphere.LAYER_BASE_TEMPERATURE_K,
                                        atmosphere.LAYER_BASE_PRESSURE_PA,
                                        atmosphere.LAYER_BASE_GEOPOTENTIAL_M):
        assert h == h_b
        assert t == pytest.approx(t_b, abs=1e-9)
        assert p == pytest.approx(p_b, rel=1e-6)


@pytest.mark.parametrize("h_b, t_b, p_b", STANDARD_LAYER_TABLE)
def test_values_at_layer_bases_given_in_geopotential_altitude(h_b, t_b, p_b):
    air = us1976(geometric_altitude_m(h_b))
    assert air.temperature == pytest.approx(t_b, rel=1e-12)
    assert air.pressure == pytest.approx(p_b, rel=1e-6)


def test_eleven_km_geopotential_tropopause():
    air = us1976(geometric_altitude_m(11000.0))  # 11019.07 m geometric
    assert air.temperature == pytest.approx(216.65, abs=1e-9)
    assert air.pressure == pytest.approx(22632.0, rel=1e-5)
    assert air.density == pytest.approx(0.36392, rel=1e-4)


def test_forty_seven_km_geopotential_stratopause():
    air = us1976(geometric_altitude_m(47000.0))
    assert air.temperature == pytest.approx(270.65, abs=1e-9)
    assert air.pressure == pytest.approx(110.91, rel=1e-4)


@pytest.mark.parametrize("z, t, p, rho, a", STANDARD_TABLE)
def test_published_1976_table_values(z, t, p, rho, a):
    air = us1976(z)
    assert air.temperature == pytest.approx(t, abs=0.006)
    assert air.pressure == pytest.approx(p, rel=1e-4)
    assert air.density == pytest.approx(rho, rel=2e-4)
    assert air.speed_of_sound == pytest.approx(a, abs=0.006)


def test_sea_level_exact_values():
    air = us1976(0.0)
    assert air.temperature == 288.15
    assert air.pressure == 101325.0
    assert air.density == pytest.approx(1.225, rel=1e-5)
    assert air.speed_of_sound == pytest.approx(340.294, abs=5e-4)


def test_86_km_uses_the_molar_mass_ratio_of_table_8():
    air = us1976(86000.0)
    # Kinetic temperature = molecular-scale temperature 186.946 K times M/M0 = 0.999579.
    assert air.temperature == pytest.approx(186.87, abs=0.005)
    assert air.temperature == pytest.approx(186.946 * 0.999579, abs=0.002)
    assert air.pressure == pytest.approx(0.3734, rel=2e-4)
    # Density and speed of sound use the molecular-scale temperature with M0 (same values).
    t_molecular = air.temperature / 0.999579
    assert air.density == pytest.approx(
        air.pressure * atmosphere.MOLAR_MASS_SEA_LEVEL_KG_MOL
        / (atmosphere.GAS_CONSTANT_J_MOL_K * t_molecular), rel=1e-12)


def test_matches_ambiance_below_80_km():
    ambiance = pytest.importorskip("ambiance")
    z = np.concatenate([np.linspace(0.0, 80000.0, 4001), [11019.07, 20063.1, 32161.9, 47350.1,
                                                           51412.5, 71802.0]])
    ours = us1976(z)
    theirs = ambiance.Atmosphere(z)
    # Same layer table; ambiance tabulates the base pressures to 6 digits (3.95639 Pa against
    # the standard's 3.956420 Pa), and takes M0 = 28.96442 g/mol.
    np.testing.assert_allclose(ours.temperature, theirs.temperature, rtol=1e-12)
    np.testing.assert_allclose(ours.pressure, theirs.pressure, rtol=1e-5)
    np.testing.assert_allclose(ours.density, theirs.density, rtol=1e-5)
    np.testing.assert_allclose(ours.speed_of_sound, theirs.speed_of_sound, rtol=1e-6)


def test_continuity_at_layer_boundaries():
    boundaries = [geometric_altitude_m(h_b) for h_b in atmosphere.LAYER_BASE_GEOPOTENTIAL_M[1:]]
    boundaries += [80000.0, 80500.0, 85500.0]  # nodes of the molar-mass table
    for z in boundaries:
        sides = us1976(np.array([z - 1e-6, z + 1e-6]))
        for name in Atmosphere._fields:
            lower, upper = getattr(sides, name)
            assert abs(upper / lower - 1.0) < 1e-9, (z, name)
            scalar_lower = getattr(us1976_scalar(z - 1e-6), name)
            scalar_upper = getattr(us1976_scalar(z + 1e-6), name)
            assert abs(scalar_upper / scalar_lower - 1.0) < 1e-9, (z, name)


def test_temperature_gradient_is_the_layer_lapse_rate():
    for index, (h_b, lapse) in enumerate(zip(atmosphere.LAYER_BASE_GEOPOTENTIAL_M,
                                             atmosphere.LAYER_LAPSE_RATE_K_M)):
        h = h_b + 500.0
        t1 = us1976(geometric_altitude_m(h)).temperature
        t2 = us1976(geometric_altitude_m(h + 100.0)).temperature
        assert (t2 - t1) / 100.0 == pytest.approx(lapse, abs=1e-9), index


def test_hydrostatic_equilibrium_dp_dz_equals_minus_rho_g():
    # dP/dZ = -rho g(Z), g(Z) = g0 (r0 / (r0 + Z))^2, checked by central differences.
    r0, g0 = atmosphere.EARTH_RADIUS_M, atmosphere.GRAVITY_SEA_LEVEL_M_S2
    z = np.linspace(100.0, 85900.0, 300)
    dz = 0.5
    dp_dz = (us1976(z + dz).pressure - us1976(z - dz).pressure) / (2 * dz)
    gravity = g0 * (r0 / (r0 + z)) ** 2
    expected = -us1976(z).density * gravity
    # The molar-mass ratio above 80 km changes T and M together, leaving rho unchanged.
    np.testing.assert_allclose(dp_dz, expected, rtol=2e-6)


def test_ideal_gas_and_speed_of_sound_relations():
    z = np.linspace(0.0, 86000.0, 777)
    air = us1976(z)
    ratio = np.interp(z, atmosphere.MOLAR_MASS_RATIO_ALTITUDE_M, atmosphere.MOLAR_MASS_RATIO)
    molar_mass = atmosphere.MOLAR_MASS_SEA_LEVEL_KG_MOL * ratio
    np.testing.assert_allclose(air.pressure, air.density * atmosphere.GAS_CONSTANT_J_MOL_K
                               * air.temperature / molar_mass, rtol=1e-13)
    np.testing.assert_allclose(air.speed_of_sound, np.sqrt(1.4 * atmosphere.GAS_CONSTANT_J_MOL_K
                                                           * air.temperature / molar_mass),
                               rtol=1e-13)
    assert np.all(np.diff(air.pressure) < 0) and np.all(np.diff(air.density) < 0)


def test_temperature_offset_keeps_pressure_and_scales_density():
    z = np.array([0.0, 5000.0, 11000.0, 30000.0, 60000.0, 85000.0])
    standard = us1976(z)
    for offset in (-30.0, 15.0, 100.0):
        hot = us1976(z, temperature_offset_k=offset)
        np.testing.assert_array_equal(hot.pressure, standard.pressure)
        np.testing.assert_allclose(hot.temperature, standard.temperature + offset, rtol=1e-14)
        np.testing.assert_allclose(hot.density, standard.density * standard.temperature
                                   / (standard.temperature + offset), rtol=1e-13)
        np.testing.assert_allclose(hot.speed_of_sound, standard.speed_of_sound * np.sqrt(
            (standard.temperature + offset) / standard.temperature), rtol=1e-13)
    # Sea level ISA + 15 K: 303.15 K, 101325 Pa.
    warm = us1976(0.0, 15.0)
    assert (warm.temperature, warm.pressure) == (303.15, 101325.0)
    assert warm.density == pytest.approx(101325.0 * 0.0289644 / (8.31432 * 303.15), rel=1e-14)


def test_scalar_and_vector_paths_agree():
    rng = np.random.default_rng(1976)
    z = np.concatenate([rng.uniform(0.0, 86000.0, 500), [0.0, 86000.0, 80000.0, 80250.0]])
    for offset in (0.0, -12.5):
        vector = us1976(z, offset)
        for name in Atmosphere._fields:
            scalar = np.array([getattr(us1976_scalar(value, offset), name) for value in z])
            np.testing.assert_allclose(getattr(vector, name), scalar, rtol=2e-15, atol=0.0)


def test_float_input_gives_floats_and_arrays_keep_their_shape():
    air = us1976(1000.0)
    assert all(type(value) is float for value in air)
    assert us1976(np.float64(1000.0)) == air == us1976_scalar(1000.0)
    assert us1976(np.array(1000.0)) == air
    grid = us1976(np.full((2, 3), 1000.0))
    assert all(value.shape == (2, 3) for value in grid)
    assert grid.temperature[1, 2] == pytest.approx(air.temperature, rel=1e-15)
    assert us1976(5) == us1976(5.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -0.001, 86000.001, 1e9])
def test_out_of_range_and_nan_altitudes_are_refused(bad):
    with pytest.raises(InputError, match=r"altitude_m = .* outside .*\[0, 86000\] m"):
        us1976(bad)
    with pytest.raises(InputError, match="altitude_m"):
        us1976_scalar(bad)
    with pytest.raises(InputError, match="altitude_m"):
        us1976(np.array([100.0, bad, 200.0]))


def test_error_message_names_the_first_bad_array_value():
    with pytest.raises(InputError) as error:
        us1976(np.array([[0.0, 10.0], [-5.0, np.nan]]))
    assert "-5.0" in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("offset", [math.nan, math.inf, 100.5, -250.0, "warm"])
def test_bad_temperature_offsets_are_refused(offset):
    with pytest.raises(InputError, match="temperature_offset_k"):
        us1976(1000.0, offset)
    with pytest.raises(InputError, match="temperature_offset_k"):
        us1976(np.array([1000.0]), offset)


def test_non_numeric_altitude_is_refused():
    with pytest.raises(InputError, match="altitude_m"):
        us1976("high")
    with pytest.raises(InputError, match="altitude_m"):
        us1976(["low", "high"])
