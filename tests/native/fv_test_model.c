/*
 * fv_test_model.c -- a tiny fv_model_class for the tests of the FMI entry layers (not shipped).
 *
 * "FvTestModel": a first-order lag y' = (gain u - y) / tau, integrated with RK4 sub-steps of
 * `internal_step`, so a step is not exact and rollback bit-exactness means something.
 *   vr 1 gain           Real     fixed parameter   (finite, > 0: else Error at exitInitializationMode)
 *   vr 2 tau            Real     tunable parameter (finite, > 0: else Error at the setter)
 *   vr 3 u              Real     input             (NaN/inf: Discard at doStep)
 *   vr 4 y              Real     output
 *   vr 5 steps          Integer  output            (doSteps taken)
 *   vr 6 enabled        Boolean  input             (false: y holds)
 *   vr 7 label          String   fixed parameter   (any bytes; "resource:" reads the resource dir)
 *   vr 8 n_sub          Integer  fixed parameter   (1..1000)
 *   vr 9 resource_dir   String   output            (the folder the layer gave)
 *   vr 10 y0            Real     fixed parameter
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fv_model.h"

typedef struct {
    double gain, tau, u, y, y0, time;
    int steps, enabled, n_sub, initialized;
    char label[FV_MAX_STRING];
} TestState;

typedef struct {
    TestState s;
    fv_log_sink sink;
    char resource_dir[FV_MAX_STRING];
} TestModel;

static const fv_variable test_variables[] = {
    {1, "gain", FV_REAL, FV_PARAMETER},
    {2, "tau", FV_REAL, FV_TUNABLE_PARAMETER},
    {3, "u", FV_REAL, FV_INPUT},
    {4, "y", FV_REAL, FV_OUTPUT},
    {5, "steps", FV_INTEGER, FV_OUTPUT},
    {6, "enabled", FV_BOOLEAN, FV_INPUT},
    {7, "label", FV_STRING, FV_PARAMETER},
    {8, "n_sub", FV_INTEGER, FV_PARAMETER},
    {9, "resource_dir", FV_STRING, FV_OUTPUT},
    {10, "y0", FV_REAL, FV_PARAMETER},
};

static void defaults(TestState *s)
{
    memset(s, 0, sizeof *s);
    s->gain = 2.0;
    s->tau = 0.05;
    s->u = 1.0;
    s->enabled = 1;
    s->n_sub = 4;
    s->label[0] = '\0';
}

static void *test_instantiate(const char *resource_dir, const fv_log_sink *sink)
{
    TestModel *m = (TestModel *)calloc(1, sizeof *m);
    if (m == NULL) return NULL;
    m->sink = *sink;
    defaults(&m->s);
    if (resource_dir != NULL) {
        size_t n = strlen(resource_dir);
        if (n >= sizeof m->resource_dir) n = sizeof m->resource_dir - 1;
        memcpy(m->resource_dir, resource_dir, n);
        m->resource_dir[n] = '\0';
    }
    return m;
}

static void test_free(void *instance) { free(instance); }

static fv_status test_reset(void *instance)
{
    defaults(&((TestModel *)instance)->s);
    return FV_OK;
}

static fv_status test_set_real(void *instance, unsigned int vr, double value)
{
    TestModel *m = (TestModel *)instance;
    switch (vr) {
    case 1: m->s.gain = value; return FV_OK;
    case 2:
        if (!(isfinite(value) && value > 0.0)) {
            fv_log(&m->sink, FV_ERROR, FV_LOG_ERROR, "tau = %g s is not a time > 0", value);
            return FV_ERROR;
        }
        m->s.tau = value;
        return FV_OK;
    case 3: m->s.u = value; return FV_OK;
    case 10: m->s.y0 = value; return FV_OK;
    default: return FV_ERROR;
    }
}

static fv_status test_get_real(void *instance, unsigned int vr, double *value)
{
    TestModel *m = (TestModel *)instance;
    switch (vr) {
    case 1: *value = m->s.gain; return FV_OK;
    case 2: *value = m->s.tau; return FV_OK;
    case 3: *value = m->s.u; return FV_OK;
    case 4: *value = m->s.y; return FV_OK;
    case 10: *value = m->s.y0; return FV_OK;
    default: return FV_ERROR;
    }
}

static fv_status test_set_integer(void *instance, unsigned int vr, int value)
{
    TestModel *m = (TestModel *)instance;
    if (vr != 8) return FV_ERROR;
    m->s.n_sub = value;
    return FV_OK;
}

static fv_status test_get_integer(void *instance, unsigned int vr, int *value)
{
    TestModel *m = (TestModel *)instance;
    if (vr == 5) *value = m->s.steps;
    else if (vr == 8) *value = m->s.n_sub;
    else return FV_ERROR;
    return FV_OK;
}

static fv_status test_set_boolean(void *instance, unsigned int vr, int value)
{
    TestModel *m = (TestModel *)instance;
    if (vr != 6) return FV_ERROR;
    m->s.enabled = value != 0;
    return FV_OK;
}

static fv_status test_get_boolean(void *instance, unsigned int vr, int *value)
{
    TestModel *m = (TestModel *)instance;
    if (vr != 6) return FV_ERROR;
    *value = m->s.enabled;
    return FV_OK;
}

static fv_status test_set_string(void *instance, unsigned int vr, const char *value)
{
    TestModel *m = (TestModel *)instance;
    size_t n = strlen(value);
    if (vr != 7 || n >= FV_MAX_STRING) return FV_ERROR;
    memcpy(m->s.label, value, n + 1);
    return FV_OK;
}

static fv_status test_get_string(void *instance, unsigned int vr, const char **value)
{
    TestModel *m = (TestModel *)instance;
    if (vr == 7) *value = m->s.label;
    else if (vr == 9) *value = m->resource_dir;
    else return FV_ERROR;
    return FV_OK;
}

static fv_status test_enter(void *instance, double start_time)
{
    TestModel *m = (TestModel *)instance;
    m->s.time = start_time;
    m->s.y = m->s.y0;
    return FV_OK;
}

static fv_status test_exit(void *instance)
{
    TestModel *m = (TestModel *)instance;
    if (!(isfinite(m->s.gain) && m->s.gain > 0.0)) {
        fv_log(&m->sink, FV_ERROR, FV_LOG_ERROR, "invalid parameter: gain = %g is not a finite number > 0", m->s.gain);
        return FV_ERROR;
    }
    if (m->s.n_sub < 1 || m->s.n_sub > 1000) {
        fv_log(&m->sink, FV_ERROR, FV_LOG_ERROR, "invalid parameter: n_sub = %d is not in 1..1000", m->s.n_sub);
        return FV_ERROR;
    }
    m->s.y = m->s.y0;
    m->s.initialized = 1;
    fv_log(&m->sink, FV_OK, FV_LOG_INFO, "initialized: gain = %g, tau = %g s", m->s.gain, m->s.tau);
    return FV_OK;
}

static double rate(const TestState *s, double y) { return (s->gain * s->u - y) / s->tau; }

static fv_status test_do_step(void *instance, double current_time, double step_size)
{
    TestModel *m = (TestModel *)instance;
    TestState *s = &m->s;
    int k;
    double h = step_size / s->n_sub;
    s->y += 1e-3;   /* changed before the refusal: the layer must roll it back */
    if (!isfinite(s->u)) {
        fv_log(&m->sink, FV_DISCARD, FV_LOG_DISCARD, "u = %g is not finite: step refused", s->u);
        return FV_DISCARD;
    }
    s->y -= 1e-3;
    if (s->enabled)
        for (k = 0; k < s->n_sub; k++) {
            double k1 = rate(s, s->y), k2 = rate(s, s->y + 0.5 * h * k1), k3 = rate(s, s->y + 0.5 * h * k2),
                   k4 = rate(s, s->y + h * k3);
            s->y += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
    s->steps++;
    s->time = current_time + step_size;
    return FV_OK;
}

static void *test_state(void *instance) { return &((TestModel *)instance)->s; }

static fv_status test_state_restored(void *instance)
{
    TestModel *m = (TestModel *)instance;
    if (memchr(m->s.label, '\0', sizeof m->s.label) == NULL || m->s.n_sub < 1 || m->s.n_sub > 1000) {
        fv_log(&m->sink, FV_ERROR, FV_LOG_ERROR, "restored state is malformed");
        return FV_ERROR;
    }
    return FV_OK;
}

const fv_model_class fv_test_model_class = {
    "FvTestModel",
    "{8c4e1a90-0000-4000-8000-fv0test0model}",
    test_variables,
    sizeof test_variables / sizeof test_variables[0],
    sizeof(TestState),
    test_instantiate,
    test_free,
    test_reset,
    test_set_real,
    test_get_real,
    test_set_integer,
    test_get_integer,
    test_set_boolean,
    test_get_boolean,
    test_set_string,
    test_get_string,
    test_enter,
    test_exit,
    test_do_step,
    test_state,
    test_state_restored,
};
