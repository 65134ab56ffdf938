/*
 * wind.h -- Dryden turbulence and the discrete "1 - cosine" gust (SPEC section 13) in C.
 *
 * The C twin of flexvehicle.turbulence (WindSettings._scales_tuple, WindField.advance,
 * WindField.path_components, WindField.ned, path_to_ned): the same MIL-F-8785C tables, the same
 * Gauss-Markov updates by flown distance, the same operations in the same order, so that the
 * two give the same doubles with the same libm.
 *
 * Randomness is not generated here: every advance takes five standard normals (u, then two for
 * v, two for w) from the caller. flexvehicle.simulate draws them with numpy from the field's own
 * Generator(PCG64(seed)) in blocks (the normals do not depend on the state), so the C run flies
 * the field of flexvehicle.turbulence.WindField bit for bit.
 */
#ifndef FV_WIND_H
#define FV_WIND_H

#ifdef __cplusplus
extern "C" {
#endif

/* flexvehicle.turbulence.WindSettings (validated by Python) */
typedef struct {
    int turbulence;              /* 0 none, 1 light, 2 moderate, 3 severe */
    double sigma[3];             /* sigma_u, sigma_v, sigma_w [m/s]; 0 = from severity and altitude */
    double length[3];            /* L_u, L_v, L_w [m]; 0 = from the altitude */
    double mean[3];              /* mean wind, NED [m/s] */
    double gust_amplitude;       /* v_m [m/s] */
    double gust_length;          /* d_m [m] */
    double gust_start;           /* flown distance where the gust begins [m] */
    int gust_direction;          /* 1 u, 2 v, 3 w */
} fv_wind_settings;

/* flexvehicle.turbulence.WindField without its generator */
typedef struct {
    fv_wind_settings settings;
    double distance;             /* flown distance [m] */
    double x_u, x_v[2], x_w[2];  /* normalized process states */
    double scales[6];            /* sigma_u, sigma_v, sigma_w [m/s], L_u, L_v, L_w [m] at altitude */
    double altitude;             /* altitude of scales [m] */
} fv_wind_field;

/* Dryden intensities and lengths at an altitude [m], overrides applied (WindSettings._scales_tuple). */
void fv_wind_scales(const fv_wind_settings *settings, double altitude, double *scales);
/* WindField.advance: by distance [m] (> 0 consumes normals[0..4]; 0 consumes none) at altitude [m].
   Returns the number of normals consumed (0 or 5), or -1 for a negative or non-finite distance or a
   non-finite altitude (field unchanged). */
int fv_wind_advance(fv_wind_field *field, double distance, double altitude, const double *normals);
/* WindField.path_components: turbulence plus gust, (u, v, w) [m/s] in the path frame. */
void fv_wind_path_components(const fv_wind_field *field, double *uvw);
/* WindField.ned: the total wind in NED [m/s] for a flight path angle and heading [rad]. */
void fv_wind_ned(const fv_wind_field *field, double flight_path_angle, double heading, double *ned);

#ifdef __cplusplus
}
#endif

#endif /* FV_WIND_H */
