/*
 * thrustatmosphere_fmu.h -- the ThrustAtmosphere model class (fv_model.h) of the standalone FMU:
 * thrust and motor state against time, U.S. Standard Atmosphere 1976 (ISA + dT) at the input
 * altitude. Same variables (names, value references, types, causalities) and the same behaviour
 * as the Python FMU fmu/thrustatmosphere_fmu.py.
 */
#ifndef FV_THRUSTATMOSPHERE_FMU_H
#define FV_THRUSTATMOSPHERE_FMU_H

#include "fv_model.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const fv_model_class fv_thrust_atmosphere_class;

#ifdef __cplusplus
}
#endif

#endif /* FV_THRUSTATMOSPHERE_FMU_H */
