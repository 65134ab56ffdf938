/*
 * atmosphere.h -- U.S. Standard Atmosphere 1976, 0 to 86 km geometric altitude, ISA + dT.
 *
 * The C twin of flexvehicle.atmosphere.us1976_scalar (same layer table, same constants, the
 * same operations in the same order, so both give the same doubles with the same libm).
 */
#ifndef FV_ATMOSPHERE_H
#define FV_ATMOSPHERE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Valid geometric altitude range [m] and largest |temperature offset| [K]. */
#define FV_ATMOSPHERE_MIN_ALTITUDE_M 0.0
#define FV_ATMOSPHERE_MAX_ALTITUDE_M 86000.0
#define FV_ATMOSPHERE_MAX_TEMPERATURE_OFFSET_K 100.0

typedef struct {
    double temperature_k;       /* kinetic temperature, standard + dT [K] */
    double pressure_pa;         /* static pressure [Pa] */
    double density_kg_m3;       /* density [kg/m^3] */
    double speed_of_sound_m_s;  /* speed of sound [m/s] */
} fv_atmosphere;

/*
 * Air at geometric altitude altitude_m [m] (0..86000) on an ISA + dT day (temperature_offset_k
 * [K], |dT| <= 100; pressure kept, temperature + dT, density and speed of sound from them).
 *
 * Returns 0 and fills *air; or -1 for a NaN, infinite or out-of-range altitude or a bad offset,
 * with *air untouched and, if message is not NULL, Python's one-line error text in it
 * ("altitude_m = 90000.0 m is outside the U.S. Standard Atmosphere 1976 range [0, 86000] m").
 */
int fv_us1976(double altitude_m, double temperature_offset_k, fv_atmosphere *air,
              char *message, size_t message_size);

#ifdef __cplusplus
}
#endif

#endif /* FV_ATMOSPHERE_H */
