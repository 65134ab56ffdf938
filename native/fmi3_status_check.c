/*
 * fmi3_status_check.c -- the FMI 3.0 status and state-machine cases of a standalone FMU, from C.
 *
 * Usage: fmi3_status_check LIBRARY TOKEN RESOURCE_DIR input=VR output=VR fixed=VR time=VR [step=H]
 *   (Float64 value references: an input, an output, a fixed parameter, the independent time)
 *
 * Prints "PASS <case>" or "FAIL <case>: <why>" per case and every log message as
 * "log <status> <category> <message>"; exit status 0 when every case passed. The FMI 2.0
 * counterpart (more cases: strings, URIs, serialization) is fmi2_status_check.c.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

static int failures, uncategorized;
static char last_message[2048];

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    static const char *const known[] = {"logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                        "logStatusFatal", "logAll"};
    size_t i;
    int ok = 0;
    (void)env;
    for (i = 0; i < sizeof known / sizeof known[0]; i++) ok |= category != NULL && strcmp(category, known[i]) == 0;
    uncategorized += !ok;
    snprintf(last_message, sizeof last_message, "%s", message ? message : "(null)");
    printf("log %d %s %s\n", (int)status, category ? category : "(null)", last_message);
}

static void check(int ok, const char *name, const char *format, ...)
{
    va_list args;
    if (ok) {
        printf("PASS %s\n", name);
        return;
    }
    printf("FAIL %s: ", name);
    va_start(args, format);
    vprintf(format, args);
    va_end(args);
    printf("\n");
    failures++;
}

static void expect_error(fmi3Status status, const char *name)
{
    check(status == fmi3Error, name, "status %d, expected fmi3Error (3)", (int)status);
}

static unsigned key(int argc, char **argv, const char *name, double fallback, double *value)
{
    int i;
    size_t n = strlen(name);
    *value = fallback;
    for (i = 4; i < argc; i++)
        if (strncmp(argv[i], name, n) == 0 && argv[i][n] == '=') *value = atof(argv[i] + n + 1);
    return (unsigned)*value;
}

int main(int argc, char **argv)
{
    void *library;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3GetFloat64TYPE *get;
    fmi3SetFloat64TYPE *set;
    fmi3GetFloat32TYPE *get32;
    fmi3GetInt32TYPE *get_int;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *serialized_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3Instance c;
    fmi3ValueReference input, output, fixed, time_vr, bogus = 0xFFFFFFF0u;
    fmi3Boolean event, terminate_flag, early;
    fmi3Float64 last, v, t, one, again, step, x;
    fmi3FMUState s1 = NULL, s2 = NULL, kept;
    size_t size = 0;
    fmi3Byte *bytes;
    float f32;
    int local = 7;
    if (argc < 8) {
        fprintf(stderr, "usage: fmi3_status_check LIBRARY TOKEN RESOURCE_DIR input=VR output=VR fixed=VR time=VR\n");
        return 2;
    }
    input = key(argc, argv, "input", 0, &x);
    output = key(argc, argv, "output", 0, &x);
    fixed = key(argc, argv, "fixed", 0, &x);
    time_vr = key(argc, argv, "time", 0, &x);
    key(argc, argv, "step", 0.001, &step);
    setvbuf(stdout, NULL, _IOLBF, 0);
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "fmi3_status_check: %s\n", dlerror());
        return 2;
    }
    *(void **)&instantiate = dlsym(library, "fmi3InstantiateCoSimulation");
    *(void **)&free_instance = dlsym(library, "fmi3FreeInstance");
    *(void **)&enter = dlsym(library, "fmi3EnterInitializationMode");
    *(void **)&exit_init = dlsym(library, "fmi3ExitInitializationMode");
    *(void **)&terminate = dlsym(library, "fmi3Terminate");
    *(void **)&reset = dlsym(library, "fmi3Reset");
    *(void **)&get = dlsym(library, "fmi3GetFloat64");
    *(void **)&set = dlsym(library, "fmi3SetFloat64");
    *(void **)&get32 = dlsym(library, "fmi3GetFloat32");
    *(void **)&get_int = dlsym(library, "fmi3GetInt32");
    *(void **)&do_step = dlsym(library, "fmi3DoStep");
    *(void **)&get_state = dlsym(library, "fmi3GetFMUState");
    *(void **)&set_state = dlsym(library, "fmi3SetFMUState");
    *(void **)&free_state = dlsym(library, "fmi3FreeFMUState");
    *(void **)&serialized_size = dlsym(library, "fmi3SerializedFMUStateSize");
    *(void **)&serialize = dlsym(library, "fmi3SerializeFMUState");
    *(void **)&deserialize = dlsym(library, "fmi3DeserializeFMUState");

    c = instantiate("bad", "{not-this-token}", argv[3], fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
                    logger, NULL);
    check(c == NULL && strstr(last_message, "instantiation token") != NULL, "wrong token: NULL with a message",
          "%p %s", (void *)c, last_message);
    c = instantiate(NULL, argv[2], argv[3], fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    check(c == NULL, "NULL instance name: NULL", "%p", (void *)c);
    c = instantiate("main", argv[2], argv[3], fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    check(c != NULL, "instantiate", "NULL: %s", last_message);
    if (c == NULL) return 1;
    expect_error(do_step(NULL, 0.0, step, fmi3True, &event, &terminate_flag, &early, &last), "doStep(NULL)");
    expect_error(do_step(c, 0.0, step, fmi3True, &event, &terminate_flag, &early, &last), "doStep before initialization");
    expect_error(exit_init(c), "exitInitializationMode without enter");
    expect_error(set(c, &output, 1, &step, 1), "setFloat64 of an output");
    expect_error(set(c, &bogus, 1, &step, 1), "setFloat64 of an unknown value reference");
    expect_error(set(c, &input, 1, &step, 2), "setFloat64 with nValues != nValueReferences");
    expect_error(set(c, &input, SIZE_MAX, &step, SIZE_MAX), "setFloat64 with nValueReferences = SIZE_MAX");
    expect_error(set(c, &time_vr, 1, &step, 1), "setFloat64 of the independent variable");
    expect_error(get32(c, &output, 1, &f32, 1), "getFloat32 (no Float32 variables)");
    {
        fmi3Int32 i32;
        expect_error(get_int(c, &output, 1, &i32, 1), "getInt32 of a Float64 variable");
    }
    check(set(c, NULL, 0, NULL, 0) == fmi3OK, "setFloat64 with no references", "not OK");
    check(enter(c, fmi3False, 0.0, 0.0, fmi3True, 3 * step) == fmi3OK, "enterInitializationMode", "%s", last_message);
    expect_error(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), "enterInitializationMode twice");
    check(exit_init(c) == fmi3OK, "exitInitializationMode", "%s", last_message);
    one = 0.5;
    expect_error(set(c, &fixed, 1, &one, 1), "setFloat64 of a fixed parameter after initialization");
    expect_error(do_step(c, step, step, fmi3True, &event, &terminate_flag, &early, &last), "doStep skipping a step");
    expect_error(do_step(c, 0.0, step, fmi3True, NULL, &terminate_flag, &early, &last), "doStep with a NULL output");
    check(get_state(c, &s1) == fmi3OK && s1 != NULL, "getFMUState", "failed");
    check(do_step(c, 0.0, step, fmi3True, &event, &terminate_flag, &early, &last) == fmi3OK && last == step
          && !event && !terminate_flag && !early, "doStep 1 (lastSuccessfulTime, no event)", "%s", last_message);
    get(c, &output, 1, &one, 1);
    get(c, &time_vr, 1, &t, 1);
    check(t == step, "time after a step", "%.17g", t);
    check(set_state(c, s1) == fmi3OK, "setFMUState back to t = 0", "failed");
    get(c, &time_vr, 1, &t, 1);
    check(t == 0.0, "time after the rollback", "%.17g", t);
    do_step(c, 0.0, step, fmi3True, &event, &terminate_flag, &early, &last);
    get(c, &output, 1, &again, 1);
    check(memcmp(&again, &one, sizeof one) == 0, "rollback: bit for bit", "%.17g vs %.17g", again, one);
    kept = s1;
    check(get_state(c, &s1) == fmi3OK && s1 == kept, "getFMUState into an existing state reuses it", "new pointer");
    check(serialized_size(c, s1, &size) == fmi3OK && size > 0, "serializedFMUStateSize", "failed");
    bytes = malloc(size);
    check(serialize(c, s1, bytes, size) == fmi3OK, "serializeFMUState", "failed");
    check(deserialize(c, bytes, size, &s2) == fmi3OK && s2 != NULL, "deserializeFMUState", "failed");
    bytes[3] ^= 0x20;
    {
        fmi3FMUState none = NULL;
        expect_error(deserialize(c, bytes, size, &none), "deserializeFMUState of foreign bytes");
    }
    free(bytes);
    check(free_state(c, &s1) == fmi3OK && s1 == NULL, "freeFMUState sets the pointer to NULL", "%p", s1);
    expect_error(set_state(c, kept), "setFMUState of a freed state");
    expect_error(set_state(c, (fmi3FMUState)&local), "setFMUState of a foreign pointer");
    free_state(c, &s2);
    v = NAN;
    set(c, &input, 1, &v, 1);
    check(do_step(c, step, step, fmi3True, &event, &terminate_flag, &early, &last) == fmi3Discard && last == step,
          "NaN input: fmi3Discard, lastSuccessfulTime the communication point", "%s", last_message);
    check(do_step(c, step, INFINITY, fmi3True, &event, &terminate_flag, &early, &last) == fmi3Error,
          "doStep of infinite size", "not an error");
    check(terminate(c) == fmi3OK, "terminate", "failed");
    expect_error(do_step(c, step, step, fmi3True, &event, &terminate_flag, &early, &last), "doStep after terminate");
    check(reset(c) == fmi3OK, "reset", "failed");
    expect_error(exit_init(c), "exitInitializationMode after reset");
    free_instance(c);
    free_instance(NULL);
    check(uncategorized == 0, "every log message carries a declared category", "%d did not", uncategorized);
    printf("%s: %d failed\n", failures ? "FAILED" : "ALL PASSED", failures);
    dlclose(library);
    return failures ? 1 : 0;
}
