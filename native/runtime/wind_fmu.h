/*
 * wind_fmu.h -- the Wind model class (fv_model.h) of the standalone FMU: mean wind, Dryden
 * turbulence and the 1-cosine gust of SPEC section 13 (wind.c). Same variables (names, value
 * references, types, causalities) and the same behaviour as fmu/wind_fmu.py, except the random
 * numbers: its own portable generator (wind_fmu.c), so the same seed gives the same field bit
 * for bit from this FMU, with the statistics of the Python field, not its sample path.
 */
#ifndef FV_WIND_FMU_H
#define FV_WIND_FMU_H

#include "fv_model.h"

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

extern const fv_model_class fv_wind_class;

/* The generator (for the tests): xoshiro256** seeded by splitmix64 of the seed, normals by
   Marsaglia's polar method (the second of each pair kept for the next draw). */
typedef struct {
    uint64_t s[4];
    int has_spare;
    double spare;
} fv_wind_rng;
void fv_wind_rng_seed(fv_wind_rng *rng, uint64_t seed);
double fv_wind_rng_normal(fv_wind_rng *rng);
void fv_wind_rng_normals(uint64_t seed, int count, double *out);

#ifdef __cplusplus
}
#endif

#endif /* FV_WIND_FMU_H */
