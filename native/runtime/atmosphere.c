/*
 * atmosphere.c -- U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), 0 to 86 km, ISA + dT.
 *
 * Written line for line after flexvehicle.atmosphere.us1976_scalar (see its module docstring
 * for the model): geopotential altitude H = r0 Z / (r0 + Z), seven layers of linear molecular
 * temperature T_M = T_b + L_b (H - H_b), hydrostatic pressure, the molar-mass ratio of Table 8
 * above 80 km, ideal gas. The layer base values T_b, P_b are derived from T_0, P_0 and the lapse
 * rates with the same operations as the Python, so both give the same doubles.
 */
#include "atmosphere.h"
#include "pyrepr.h"

#include <math.h>
#include <stdio.h>

/* The same doubles as the Python: no fused multiply-add (GCC does not contract in ISO C mode;
   clang would, within an expression, unless told not to). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define GAS_CONSTANT_J_MOL_K 8.31432
#define MOLAR_MASS_SEA_LEVEL_KG_MOL 28.9644e-3
#define GRAVITY_SEA_LEVEL_M_S2 9.80665
#define EARTH_RADIUS_M 6356766.0
#define HEAT_CAPACITY_RATIO 1.4
#define SEA_LEVEL_TEMPERATURE_K 288.15
#define SEA_LEVEL_PRESSURE_PA 101325.0

#define N_LAYERS 7
static const double LAYER_BASE_GEOPOTENTIAL_M[N_LAYERS] = {
    0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0};
static const double LAYER_LAPSE_RATE_K_M[N_LAYERS] = {
    -6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3};

/* Table 8: molar-mass ratio M/M0 at 80000 + 500 i m, i = 0..12. */
#define N_RATIO 13
#define RATIO_BASE_ALTITUDE_M 80000.0
#define RATIO_STEP_M 500.0
static const double MOLAR_MASS_RATIO[N_RATIO] = {
    1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
    0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579};

/* Python's float floor division a // b (Objects/floatobject.c, float_floor_div). */
static double python_floor_div(double vx, double wx)
{
    double mod = fmod(vx, wx);
    double div = (vx - mod) / wx;
    double floordiv;
    if (mod != 0.0) {
        if ((wx < 0.0) != (mod < 0.0)) {
            div -= 1.0;
        }
    }
    if (div != 0.0) {
        floordiv = floor(div);
        if (div - floordiv > 0.5) {
            floordiv += 1.0;
        }
    } else {
        floordiv = copysign(0.0, vx / wx);
    }
    return floordiv;
}

int fv_us1976(double altitude_m, double temperature_offset_k, fv_atmosphere *air,
              char *message, size_t message_size)
{
    const double hydrostatic = GRAVITY_SEA_LEVEL_M_S2 * MOLAR_MASS_SEA_LEVEL_KG_MOL / GAS_CONSTANT_J_MOL_K;
    const double z = altitude_m;
    double offset = 0.0, h, h_base, lapse, t_base, p_base, t_molecular, pressure, ratio;
    double temperature, molar_mass;
    int layer, index;
    char text[FV_REPR_SIZE];

    if (!(z >= FV_ATMOSPHERE_MIN_ALTITUDE_M && z <= FV_ATMOSPHERE_MAX_ALTITUDE_M)) { /* also NaN */
        if (message != NULL && message_size > 0) {
            fv_repr_double(z, text, sizeof text);
            (void)snprintf(message, message_size,
                           "altitude_m = %s m is outside the U.S. Standard Atmosphere 1976 range [0, 86000] m", text);
        }
        return -1;
    }
    if (temperature_offset_k != 0.0) {
        offset = temperature_offset_k;
        if (!isfinite(offset) || fabs(offset) > FV_ATMOSPHERE_MAX_TEMPERATURE_OFFSET_K) {
            if (message != NULL && message_size > 0) {
                fv_repr_double(offset, text, sizeof text);
                (void)snprintf(message, message_size,
                               "temperature_offset_k = %s K must be finite and within +-100 K", text);
            }
            return -1;
        }
    }
    h = EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z);
    /* bisect_right(LAYER_BASE_GEOPOTENTIAL_M, h) - 1 */
    layer = 0;
    while (layer + 1 < N_LAYERS && LAYER_BASE_GEOPOTENTIAL_M[layer + 1] <= h) {
        ++layer;
    }
    /* base values of the layer, accumulated from sea level as the Python derives them */
    t_base = SEA_LEVEL_TEMPERATURE_K;
    p_base = SEA_LEVEL_PRESSURE_PA;
    for (index = 0; index < layer; ++index) {
        const double thickness = LAYER_BASE_GEOPOTENTIAL_M[index + 1] - LAYER_BASE_GEOPOTENTIAL_M[index];
        const double rate = LAYER_LAPSE_RATE_K_M[index];
        const double t_top = t_base + rate * thickness;
        if (rate == 0.0) {
            p_base = p_base * exp(-hydrostatic * thickness / t_base);
        } else {
            p_base = p_base * pow(t_base / t_top, hydrostatic / rate);
        }
        t_base = t_top;
    }
    h_base = LAYER_BASE_GEOPOTENTIAL_M[layer];
    lapse = LAYER_LAPSE_RATE_K_M[layer];
    t_molecular = t_base + lapse * (h - h_base);
    if (lapse == 0.0) {
        pressure = p_base * exp(-hydrostatic * (h - h_base) / t_base);
    } else {
        pressure = p_base * pow(t_base / t_molecular, hydrostatic / lapse);
    }
    if (z > RATIO_BASE_ALTITUDE_M) {
        double fraction, floor_index = python_floor_div(z - RATIO_BASE_ALTITUDE_M, RATIO_STEP_M);
        index = floor_index > (double)(N_RATIO - 2) ? N_RATIO - 2 : (int)floor_index;
        fraction = (z - (RATIO_BASE_ALTITUDE_M + RATIO_STEP_M * (double)index)) / RATIO_STEP_M;
        ratio = MOLAR_MASS_RATIO[index] + fraction * (MOLAR_MASS_RATIO[index + 1] - MOLAR_MASS_RATIO[index]);
    } else {
        ratio = 1.0;
    }
    temperature = t_molecular * ratio + offset;
    molar_mass = MOLAR_MASS_SEA_LEVEL_KG_MOL * ratio;
    air->temperature_k = temperature;
    air->pressure_pa = pressure;
    air->density_kg_m3 = pressure * molar_mass / (GAS_CONSTANT_J_MOL_K * temperature);
    air->speed_of_sound_m_s = sqrt(HEAT_CAPACITY_RATIO * GAS_CONSTANT_J_MOL_K * temperature / molar_mass);
    return 0;
}
