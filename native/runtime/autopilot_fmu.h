/*
 * autopilot_fmu.h -- the Autopilot model class (fv_model.h) of the standalone FMU: the
 * rate-damping autopilot of SPEC section 10 with notch and fin actuator. Same variables (names,
 * value references, types, causalities) and the same behaviour as fmu/autopilot_fmu.py.
 */
#ifndef FV_AUTOPILOT_FMU_H
#define FV_AUTOPILOT_FMU_H

#include "fv_model.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const fv_model_class fv_autopilot_class;

#ifdef __cplusplus
}
#endif

#endif /* FV_AUTOPILOT_FMU_H */
