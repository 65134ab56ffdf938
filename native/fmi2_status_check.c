/*
 * fmi2_status_check.c -- the FMI 2.0 status and state-machine cases of a standalone FMU, from C.
 *
 * Usage: fmi2_status_check LIBRARY GUID RESOURCE_DIR [key=value ...]
 *   LIBRARY       binaries/linux64/<id>.so of an unzipped FMU
 *   RESOURCE_DIR  the absolute path of its resources folder (the program makes the URIs)
 *   keys (value references of the model; a case that needs one that is not given is skipped):
 *     input=VR        a Real input           input_value=X  a valid value for it (default 0)
 *     output=VR       a Real output          fixed=VR       a Real fixed parameter
 *     string=VR       a String parameter     resource_vr=VR a String output holding the resource path
 *     step=H          the communication step (default 0.001)
 *     discard=1       a NaN on `input` makes doStep return fmi2Discard (else any non-OK status)
 *
 * It dlopen's the library as a native tool does and prints one line per case,
 * "PASS <case>" or "FAIL <case>: <why>", and every log message as
 * "log <status> <category> <message>". Exit status: 0 when every case passed, 1 otherwise,
 * 2 on bad usage. Every log message must carry one of the FMU's log categories.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

static const char *const categories[] = {"logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                         "logStatusFatal", "logAll"};
static int failures, uncategorized, n_logs;
static char last_message[2048];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String format, ...)
{
    char message[2048];
    va_list args;
    size_t i;
    int known = 0;
    (void)env, (void)name;
    va_start(args, format);
    vsnprintf(message, sizeof message, format ? format : "(null)", args);
    va_end(args);
    for (i = 0; i < sizeof categories / sizeof categories[0]; i++)
        if (category != NULL && strcmp(category, categories[i]) == 0) known = 1;
    if (!known) uncategorized++;
    n_logs++;
    memcpy(last_message, message, sizeof message);
    printf("log %d %s %s\n", (int)status, category ? category : "(null)", message);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetStringTYPE *set_string;
    fmi2GetStringTYPE *get_string;
    fmi2DoStepTYPE *do_step;
    fmi2SetDebugLoggingTYPE *debug_logging;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} f;

static void check(int ok, const char *name, const char *format, ...)
{
    if (ok) {
        printf("PASS %s\n", name);
        return;
    }
    {
        va_list args;
        printf("FAIL %s: ", name);
        va_start(args, format);
        vprintf(format, args);
        va_end(args);
        printf("\n");
        failures++;
    }
}

/* A status call that must be fmi2Error and log a message. */
static void expect_error(fmi2Status status, const char *name)
{
    check(status == fmi2Error, name, "status %d, expected fmi2Error (3)", (int)status);
}

static void *need(void *library, const char *symbol)
{
    void *p = dlsym(library, symbol);
    if (p == NULL) {
        fprintf(stderr, "fmi2_status_check: %s not exported\n", symbol);
        exit(2);
    }
    return p;
}

static int has_key(int argc, char **argv, const char *key, double *value)
{
    int i;
    size_t n = strlen(key);
    for (i = 4; i < argc; i++)
        if (strncmp(argv[i], key, n) == 0 && argv[i][n] == '=') {
            *value = atof(argv[i] + n + 1);
            return 1;
        }
    return 0;
}

int main(int argc, char **argv)
{
    void *library;
    const char *guid, *dir;
    char uri[8192], pct[8192];
    fmi2Component c, other;
    double v, step = 0.001, input_value = 0.0, x = 0.0;
    int have_input, have_output, have_fixed, have_string, have_resource, discard = 0;
    fmi2ValueReference input = 0, output = 0, fixed = 0, string_vr = 0, resource_vr = 0, bogus = 0xFFFFFFF0u;
    fmi2Status status;
    fmi2FMUstate s1 = NULL, s2 = NULL, s3 = NULL, kept;
    double after_one = 0, after_two = 0, again = 0;
    size_t size = 0;
    char *bytes;
    int local_int = 42;
    if (argc < 4) {
        fprintf(stderr, "usage: fmi2_status_check LIBRARY GUID RESOURCE_DIR [key=value ...]\n");
        return 2;
    }
    guid = argv[2];
    dir = argv[3];
    have_input = has_key(argc, argv, "input", &x), input = (fmi2ValueReference)x;
    have_output = has_key(argc, argv, "output", &x), output = (fmi2ValueReference)x;
    have_fixed = has_key(argc, argv, "fixed", &x), fixed = (fmi2ValueReference)x;
    have_string = has_key(argc, argv, "string", &x), string_vr = (fmi2ValueReference)x;
    have_resource = has_key(argc, argv, "resource_vr", &x), resource_vr = (fmi2ValueReference)x;
    if (has_key(argc, argv, "step", &x)) step = x;
    if (has_key(argc, argv, "input_value", &x)) input_value = x;
    if (has_key(argc, argv, "discard", &x)) discard = x != 0.0;
    setvbuf(stdout, NULL, _IOLBF, 0);
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "fmi2_status_check: %s\n", dlerror());
        return 2;
    }
    f.instantiate = (fmi2InstantiateTYPE *)need(library, "fmi2Instantiate");
    f.free_instance = (fmi2FreeInstanceTYPE *)need(library, "fmi2FreeInstance");
    f.setup = (fmi2SetupExperimentTYPE *)need(library, "fmi2SetupExperiment");
    f.enter = (fmi2EnterInitializationModeTYPE *)need(library, "fmi2EnterInitializationMode");
    f.exit = (fmi2ExitInitializationModeTYPE *)need(library, "fmi2ExitInitializationMode");
    f.terminate = (fmi2TerminateTYPE *)need(library, "fmi2Terminate");
    f.reset = (fmi2ResetTYPE *)need(library, "fmi2Reset");
    f.get_real = (fmi2GetRealTYPE *)need(library, "fmi2GetReal");
    f.set_real = (fmi2SetRealTYPE *)need(library, "fmi2SetReal");
    f.set_integer = (fmi2SetIntegerTYPE *)need(library, "fmi2SetInteger");
    f.set_string = (fmi2SetStringTYPE *)need(library, "fmi2SetString");
    f.get_string = (fmi2GetStringTYPE *)need(library, "fmi2GetString");
    f.do_step = (fmi2DoStepTYPE *)need(library, "fmi2DoStep");
    f.debug_logging = (fmi2SetDebugLoggingTYPE *)need(library, "fmi2SetDebugLogging");
    f.get_state = (fmi2GetFMUstateTYPE *)need(library, "fmi2GetFMUstate");
    f.set_state = (fmi2SetFMUstateTYPE *)need(library, "fmi2SetFMUstate");
    f.free_state = (fmi2FreeFMUstateTYPE *)need(library, "fmi2FreeFMUstate");
    f.serialized_size = (fmi2SerializedFMUstateSizeTYPE *)need(library, "fmi2SerializedFMUstateSize");
    f.serialize = (fmi2SerializeFMUstateTYPE *)need(library, "fmi2SerializeFMUstate");
    f.deserialize = (fmi2DeSerializeFMUstateTYPE *)need(library, "fmi2DeSerializeFMUstate");

    /* ---- instantiation */
    snprintf(uri, sizeof uri, "file://%s", dir);
    c = f.instantiate("bad_guid", fmi2CoSimulation, "{not-this-guid}", uri, &callbacks, fmi2False, fmi2True);
    check(c == NULL && strstr(last_message, "GUID") != NULL, "wrong GUID: NULL with a message", "got %p, %s",
          (void *)c, last_message);
    c = f.instantiate("no_callbacks", fmi2CoSimulation, guid, uri, NULL, fmi2False, fmi2True);
    check(c == NULL, "NULL callbacks: NULL", "got %p", (void *)c);
    c = f.instantiate(NULL, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    check(c == NULL, "NULL instance name: NULL", "got %p", (void *)c);
    c = f.instantiate("me", fmi2ModelExchange, guid, uri, &callbacks, fmi2False, fmi2True);
    check(c == NULL, "model exchange requested: NULL", "got %p", (void *)c);
    {
        /* every spelling of a local file URI reaches the same folder */
        const char *forms[] = {"file://%s", "file://localhost%s", "FILE://LocalHost%s", "file:%s", "file://%s/"};
        size_t k;
        for (k = 0; k < sizeof forms / sizeof forms[0]; k++) {
            char name[64];
            snprintf(uri, sizeof uri, forms[k], dir);
            snprintf(name, sizeof name, "resource URI form %lu (%s)", (unsigned long)k, forms[k]);
            c = f.instantiate("uri", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
            if (c != NULL && have_resource) {
                fmi2String path = NULL;
                f.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
                f.enter(c);
                status = f.get_string(c, &resource_vr, 1, &path);
                check(status == fmi2OK && path != NULL && strcmp(path, dir) == 0, name, "path %s for %s",
                      path ? path : "(null)", uri);
            } else {
                check(c != NULL, name, "instantiate returned NULL for %s", uri);
            }
            if (c != NULL) f.free_instance(c);
        }
        /* percent-encoded: every byte after the first '/' as %XX */
        {
            size_t n = 0, i;
            n += (size_t)snprintf(pct, sizeof pct, "file://");
            for (i = 0; dir[i] && n + 4 < sizeof pct; i++)
                n += (size_t)snprintf(pct + n, sizeof pct - n, dir[i] == '/' ? "/" : "%%%02X", (unsigned char)dir[i]);
            c = f.instantiate("pct", fmi2CoSimulation, guid, pct, &callbacks, fmi2False, fmi2True);
            if (c != NULL && have_resource) {
                fmi2String path = NULL;
                f.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
                f.enter(c);
                f.get_string(c, &resource_vr, 1, &path);
                check(path != NULL && strcmp(path, dir) == 0, "percent-encoded resource URI", "path %s",
                      path ? path : "(null)");
            } else {
                check(c != NULL, "percent-encoded resource URI", "NULL for %s", pct);
            }
            if (c != NULL) f.free_instance(c);
        }
    }
    snprintf(uri, sizeof uri, "file://%s", dir);
    c = f.instantiate("main", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    check(c != NULL, "instantiate", "NULL");
    if (c == NULL) return 1;

    /* ---- NULL and out-of-range arguments never crash */
    expect_error(f.do_step(NULL, 0.0, step, fmi2True), "doStep(NULL instance)");
    f.free_instance(NULL);
    check(1, "fmi2FreeInstance(NULL) returns", "");
    expect_error(f.debug_logging(c, fmi2True, 1, (const fmi2String[]){"noSuchCategory"}), "unknown log category");
    check(f.debug_logging(c, fmi2True, 0, NULL) == fmi2OK, "SetDebugLogging(all)", "not OK");

    /* ---- before initialization */
    expect_error(f.do_step(c, 0.0, step, fmi2True), "doStep before initialization");
    expect_error(f.exit(c), "exitInitializationMode without enter");
    if (have_output) expect_error(f.get_real(c, &output, 1, &v), "getReal before initialization mode");
    if (have_output) expect_error(f.set_real(c, &output, 1, &input_value), "setReal of an output");
    expect_error(f.set_real(c, &bogus, 1, &input_value), "setReal of an unknown value reference");
    if (have_fixed) {
        fmi2Integer one = 1;
        expect_error(f.set_integer(c, &fixed, 1, &one), "setInteger of a Real variable");
    }
    check(f.set_real(c, NULL, 0, NULL) == fmi2OK, "setReal with nvr = 0 and NULL arrays", "not OK");
    if (have_input) {
        expect_error(f.set_real(c, &input, SIZE_MAX, &input_value), "setReal with nvr = SIZE_MAX");
        expect_error(f.set_real(c, &input, 1, NULL), "setReal with a NULL value array");
    }
    if (have_string) {
        char *long_string = malloc(10000);
        const char *weird = "\xff\xfe not UTF-8 \xc3\x28 %s %n";
        memset(long_string, 'a', 9999);
        long_string[9999] = '\0';
        status = f.set_string(c, &string_vr, 1, (const fmi2String[]){long_string});
        expect_error(status, "setString longer than the model stores");
        free(long_string);
        status = f.set_string(c, &string_vr, 1, (const fmi2String[]){NULL});
        expect_error(status, "setString with a NULL string");
        status = f.set_string(c, &string_vr, 1, &weird);
        check(status != fmi2Fatal, "setString with non-UTF-8 bytes and format characters returns", "fatal");
        status = f.set_string(c, &string_vr, 1, (const fmi2String[]){""});
        check(status == fmi2OK, "setString back to the default", "status %d", (int)status);
    }

    /* ---- initialization */
    check(f.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setupExperiment", "not OK");
    check(f.enter(c) == fmi2OK, "enterInitializationMode", "not OK: %s", last_message);
    expect_error(f.enter(c), "enterInitializationMode twice");
    expect_error(f.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "setupExperiment in initialization mode");
    check(f.exit(c) == fmi2OK, "exitInitializationMode", "not OK: %s", last_message);
    expect_error(f.exit(c), "exitInitializationMode twice");
    if (have_fixed) {
        double value = 0.5;
        expect_error(f.set_real(c, &fixed, 1, &value), "setReal of a fixed parameter after initialization");
    }
    if (have_input) check(f.set_real(c, &input, 1, &input_value) == fmi2OK, "setReal of an input in step mode", "not OK");

    /* ---- doStep time consistency */
    expect_error(f.do_step(c, step, step, fmi2True), "doStep skipping a step");
    expect_error(f.do_step(c, -step, step, fmi2True), "doStep before the FMU's time");
    expect_error(f.do_step(c, 0.0, 0.0, fmi2True), "doStep of size 0");
    expect_error(f.do_step(c, 0.0, -step, fmi2True), "doStep of negative size");
    expect_error(f.do_step(c, NAN, step, fmi2True), "doStep at NaN");
    expect_error(f.do_step(c, 0.0, INFINITY, fmi2True), "doStep of infinite size");

    /* ---- FMU state: bit-exact rollback */
    check(f.get_state(c, &s1) == fmi2OK && s1 != NULL, "getFMUstate", "failed");
    status = f.do_step(c, 0.0, step, fmi2True);
    check(status == fmi2OK, "doStep 1", "status %d: %s", (int)status, last_message);
    if (have_output) f.get_real(c, &output, 1, &after_one);
    check(f.get_state(c, &s2) == fmi2OK && s2 != NULL && s2 != s1, "getFMUstate after a step", "failed");
    status = f.do_step(c, step, step, fmi2True);
    check(status == fmi2OK, "doStep 2", "status %d", (int)status);
    if (have_output) f.get_real(c, &output, 1, &after_two);
    check(f.set_state(c, s1) == fmi2OK, "setFMUstate back to t = 0", "failed");
    expect_error(f.do_step(c, step, step, fmi2True), "doStep at the old time after the rollback");
    check(f.do_step(c, 0.0, step, fmi2True) == fmi2OK, "doStep again from t = 0", "failed");
    if (have_output) {
        f.get_real(c, &output, 1, &again);
        check(memcmp(&again, &after_one, sizeof again) == 0, "rollback and step: bit for bit", "%.17g vs %.17g",
              again, after_one);
    }
    kept = s1;
    check(f.get_state(c, &s1) == fmi2OK && s1 == kept, "getFMUstate into an existing state reuses it", "new pointer");
    check(f.free_state(c, &s1) == fmi2OK && s1 == NULL, "freeFMUstate sets the pointer to NULL", "%p", s1);
    check(f.free_state(c, &s1) == fmi2OK, "freeFMUstate of NULL", "not OK");
    expect_error(f.set_state(c, NULL), "setFMUstate(NULL)");
    expect_error(f.set_state(c, kept), "setFMUstate of a freed state");
    expect_error(f.set_state(c, (fmi2FMUstate)&local_int), "setFMUstate of a foreign pointer");
    other = f.instantiate("other", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    if (other != NULL) {
        expect_error(f.set_state(other, s2), "setFMUstate of another instance's state");
        f.free_instance(other);
    }

    /* serialize s2 (t = step), deserialize, restore, step: the second step again */
    check(f.serialized_size(c, s2, &size) == fmi2OK && size > 0, "serializedFMUstateSize", "failed");
    bytes = malloc(size);
    check(f.serialize(c, s2, bytes, size) == fmi2OK, "serializeFMUstate", "failed");
    expect_error(f.serialize(c, s2, bytes, size - 1), "serializeFMUstate into a short buffer");
    check(f.deserialize(c, bytes, size, &s3) == fmi2OK && s3 != NULL, "deSerializeFMUstate", "failed");
    check(f.set_state(c, s3) == fmi2OK, "setFMUstate of the deserialized state", "failed");
    check(f.do_step(c, step, step, fmi2True) == fmi2OK, "doStep from the deserialized state", "failed");
    if (have_output) {
        f.get_real(c, &output, 1, &again);
        check(memcmp(&again, &after_two, sizeof again) == 0, "serialized state: bit for bit", "%.17g vs %.17g",
              again, after_two);
    }
    {
        fmi2FMUstate none = NULL;
        expect_error(f.deserialize(c, bytes, size - 1, &none), "deSerializeFMUstate of truncated bytes");
        bytes[0] ^= 0x55;
        expect_error(f.deserialize(c, bytes, size, &none), "deSerializeFMUstate of foreign bytes");
        expect_error(f.deserialize(c, "garbage", 7, &none), "deSerializeFMUstate of garbage");
        check(none == NULL, "a refused deserialization makes no state", "%p", none);
    }
    free(bytes);
    f.free_state(c, &s2);
    f.free_state(c, &s3);

    /* ---- a refused step leaves the instance at the communication point */
    if (have_input) {
        double nan_value = NAN, t = 2 * step;
        double before = 0.0, after = 0.0;
        if (have_output) f.get_real(c, &output, 1, &before);
        f.set_real(c, &input, 1, &nan_value);
        status = f.do_step(c, t, step, fmi2True);
        if (discard) check(status == fmi2Discard, "NaN input: fmi2Discard", "status %d", (int)status);
        else check(status != fmi2OK, "NaN input: not fmi2OK", "status %d", (int)status);
        if (status == fmi2Discard) {
            f.set_real(c, &input, 1, &input_value);
            if (have_output) {   /* the input as before: the outputs as before (direct feedthrough or not) */
                f.get_real(c, &output, 1, &after);
                check(memcmp(&before, &after, sizeof before) == 0, "a refused step leaves the outputs bit for bit",
                      "%.17g vs %.17g", before, after);
            }
            check(f.do_step(c, t, step, fmi2True) == fmi2OK, "after a Discard the same step can be retried",
                  "%s", last_message);
        }
    }

    /* ---- terminate and reset */
    check(f.terminate(c) == fmi2OK, "terminate", "not OK");
    expect_error(f.do_step(c, 3 * step, step, fmi2True), "doStep after terminate");
    expect_error(f.terminate(c), "terminate twice");
    check(f.reset(c) == fmi2OK, "reset", "not OK");
    expect_error(f.do_step(c, 0.0, step, fmi2True), "doStep after reset (not initialized)");
    check(f.setup(c, fmi2False, 0.0, 0.0, fmi2True, 2 * step) == fmi2OK && f.enter(c) == fmi2OK && f.exit(c) == fmi2OK,
          "initialize again after reset (stopTime 2 steps)", "failed");
    check(f.do_step(c, 0.0, step, fmi2True) == fmi2OK && f.do_step(c, step, step, fmi2True) == fmi2OK,
          "two steps after reset", "failed");
    expect_error(f.do_step(c, 2 * step, step, fmi2True), "doStep beyond stopTime");
    f.free_instance(c);

    {
        /* a native host: no Python interpreter was loaded into this process */
        FILE *maps = fopen("/proc/self/maps", "r");
        char line[4096];
        int python = 0;
        while (maps != NULL && fgets(line, sizeof line, maps)) python |= strstr(line, "libpython") != NULL;
        if (maps != NULL) fclose(maps);
        check(!python, "no libpython in the host process", "libpython is mapped");
    }
    check(uncategorized == 0, "every log message carries a declared category", "%d did not", uncategorized);
    check(n_logs > 20, "the error cases logged messages", "only %d messages", n_logs);
    printf("%s: %d failed\n", failures ? "FAILED" : "ALL PASSED", failures);
    dlclose(library);
    return failures ? 1 : 0;
}
