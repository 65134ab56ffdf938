/*
 * wind.c -- Dryden turbulence and the discrete gust (wind.h): flexvehicle.turbulence in C.
 *
 * Every expression is written in the order of its Python twin (named beside it) so that the
 * doubles are the same: x ** y is pow, math.exp / expm1 / sqrt / cos are the libm functions.
 */
#include "wind.h"

#include <math.h>

#define FT_M 0.3048
#define KNOT_M_S (1852.0 / 3600.0)
#define LOW_ALTITUDE_FT 1000.0
#define HIGH_ALTITUDE_FT 2000.0
#define MIN_ALTITUDE_FT 10.0
#define HIGH_ALTITUDE_LENGTH_FT 1750.0
#define N_POE 12
#define FV_PI 3.141592653589793 /* math.pi */

/* turbulence._POE_ALTITUDES_FT and _POE_SIGMA_FT_S (MIL-F-8785C Fig. 7) */
static const double poe_altitudes_ft[N_POE] = {500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0,
                                               45000.0, 55000.0, 65000.0, 75000.0, 80000.0};
static const double poe_sigma_ft_s[3][N_POE] = {
    {6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0},
    {8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0},
    {15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1},
};

/* turbulence._interpolate (bisect.bisect_right) */
static double interpolate(double x, const double *xs, const double *ys)
{
    int i = 0;
    if (x <= xs[0]) return ys[0];
    if (x >= xs[N_POE - 1]) return ys[N_POE - 1];
    while (i + 1 < N_POE && xs[i + 1] <= x) ++i; /* bisect_right(xs, x) - 1 */
    return ys[i] + (x - xs[i]) * (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]);
}

/* turbulence._low_altitude: sigma_u, sigma_w [ft/s], L_u, L_w [ft] */
static void low_altitude(double h_ft, int severity, double *out)
{
    static const double wind_20ft_kt[4] = {0.0, 15.0, 30.0, 45.0};
    const double factor = 0.177 + 0.000823 * h_ft;
    const double sigma_w = 0.1 * wind_20ft_kt[severity >= 1 && severity <= 3 ? severity : 0] * KNOT_M_S / FT_M;
    out[0] = sigma_w / pow(factor, 0.4);
    out[1] = sigma_w;
    out[2] = h_ft / pow(factor, 1.2);
    out[3] = h_ft;
}

/* turbulence._high_altitude: sigma [ft/s], L [ft] */
static void high_altitude(double h_ft, int severity, double *sigma, double *length)
{
    *sigma = (severity >= 1 && severity <= 3) ? interpolate(h_ft, poe_altitudes_ft, poe_sigma_ft_s[severity - 1]) : 0.0;
    *length = HIGH_ALTITUDE_LENGTH_FT;
}

/* turbulence._scales_tuple */
static void base_scales(double altitude, int severity, double *scales)
{
    double h_ft = altitude / FT_M, values[6], low[4], sigma, length;
    int i;
    if (h_ft < MIN_ALTITUDE_FT) h_ft = MIN_ALTITUDE_FT; /* max(altitude / FT_M, 10) */
    if (h_ft <= LOW_ALTITUDE_FT) {
        low_altitude(h_ft, severity, low);
        values[0] = values[1] = low[0];
        values[2] = low[1];
        values[3] = values[4] = low[2];
        values[5] = low[3];
    } else if (h_ft >= HIGH_ALTITUDE_FT) {
        high_altitude(h_ft, severity, &sigma, &length);
        values[0] = values[1] = values[2] = sigma;
        values[3] = values[4] = values[5] = length;
    } else {
        double lows[6], highs[6];
        const double fraction = (h_ft - LOW_ALTITUDE_FT) / (HIGH_ALTITUDE_FT - LOW_ALTITUDE_FT);
        low_altitude(LOW_ALTITUDE_FT, severity, low);
        high_altitude(HIGH_ALTITUDE_FT, severity, &sigma, &length);
        lows[0] = lows[1] = low[0];
        lows[2] = low[1];
        lows[3] = lows[4] = low[2];
        lows[5] = low[3];
        for (i = 0; i < 6; ++i) highs[i] = i < 3 ? sigma : length;
        for (i = 0; i < 6; ++i) values[i] = lows[i] + fraction * (highs[i] - lows[i]);
    }
    for (i = 0; i < 6; ++i) scales[i] = values[i] * FT_M;
}

void fv_wind_scales(const fv_wind_settings *settings, double altitude, double *scales)
{
    /* WindSettings._scales_tuple: the positive overrides replace the altitude's values */
    double base[6];
    const double *overrides[2] = {settings->sigma, settings->length};
    int i, all_positive = 1;
    for (i = 0; i < 6; ++i) all_positive = all_positive && overrides[i / 3][i % 3] > 0.0;
    if (!all_positive) base_scales(altitude, settings->turbulence, base);
    for (i = 0; i < 6; ++i) {
        const double o = overrides[i / 3][i % 3];
        scales[i] = o > 0.0 ? o : base[i];
    }
}

int fv_wind_advance(fv_wind_field *field, double distance, double altitude, const double *n)
{
    if (!(isfinite(distance) && distance >= 0.0) || !isfinite(altitude)) return -1;
    if (altitude != field->altitude) {
        fv_wind_scales(&field->settings, altitude, field->scales);
        field->altitude = altitude;
    }
    if (distance > 0.0) {
        /* _first_order_gain */
        double s = distance / field->scales[3];
        double e = exp(-s), root = sqrt(-expm1(-2.0 * s));
        int c;
        field->x_u = e * field->x_u + root * n[0];
        for (c = 0; c < 2; ++c) {
            double *state = c == 0 ? field->x_v : field->x_w;
            const double n1 = n[1 + 2 * c], n2 = n[2 + 2 * c];
            double e2, g, q11, q12, q22, l11, l21, l22, x1, x2, rest;
            s = distance / field->scales[4 + c];
            /* _second_order_factors */
            e = exp(-s);
            e2 = e * e;
            g = -expm1(-2.0 * s);
            q11 = g + e2 * (s - s * s);
            q12 = -0.5 * g - e2 * s;
            q22 = g;
            l11 = sqrt(q11);
            l21 = q12 / l11;
            rest = q22 - l21 * l21;
            l22 = sqrt(rest > 0.0 ? rest : 0.0); /* max(q22 - l21 * l21, 0.0) */
            x1 = state[0];
            x2 = state[1];
            state[0] = e * (x1 + s * x2) + l11 * n1;
            state[1] = e * x2 + l21 * n1 + l22 * n2;
        }
    }
    field->distance += distance;
    return distance > 0.0 ? 5 : 0;
}

void fv_wind_path_components(const fv_wind_field *field, double *uvw)
{
    const fv_wind_settings *s = &field->settings;
    uvw[0] = field->scales[0] * field->x_u;
    uvw[1] = field->scales[1] * field->x_v[0];
    uvw[2] = field->scales[2] * field->x_w[0];
    if (s->gust_amplitude != 0.0 && s->gust_direction >= 1 && s->gust_direction <= 3) {
        /* one_minus_cosine(distance, v_m, d_m, start) */
        const double x = field->distance - s->gust_start;
        double gust = 0.0;
        if (s->gust_length > 0.0 && x >= 0.0 && x <= 2.0 * s->gust_length) {
            gust = 0.5 * s->gust_amplitude * (1.0 - cos(FV_PI * x / s->gust_length));
        }
        uvw[s->gust_direction - 1] += gust;
    }
}

void fv_wind_ned(const fv_wind_field *field, double flight_path_angle, double heading, double *ned)
{
    /* WindField.ned and path_to_ned */
    double uvw[3];
    const double cg = cos(flight_path_angle), sg = sin(flight_path_angle);
    const double cc = cos(heading), sc = sin(heading);
    double north, east, down;
    fv_wind_path_components(field, uvw);
    north = cg * cc * uvw[0] - sc * uvw[1] + sg * cc * uvw[2];
    east = cg * sc * uvw[0] + cc * uvw[1] + sg * sc * uvw[2];
    down = -sg * uvw[0] + cg * uvw[2];
    ned[0] = field->settings.mean[0] + north;
    ned[1] = field->settings.mean[1] + east;
    ned[2] = field->settings.mean[2] + down;
}
