/*
 * fmi2_threads.c -- one FMI 2.0 co-simulation FMU, N instances stepped in N threads of one process.
 *
 * Usage: fmi2_threads LIBRARY GUID RESOURCE_URI N_STEPS STEP_S N_THREADS OUTPUT_VR [VR=VALUE ...]
 *
 * Runs the FMU alone for N_STEPS doSteps (one instance, this thread), then N_THREADS instances at
 * once, one per thread, each the same run; the VR=VALUE pairs (Real parameters and inputs) are set
 * before initialization. Prints
 *   "single_s <wall s>", "parallel_s <wall s>", "step_us <microseconds per doStep, single>",
 *   "single_cpu_s <CPU s of the single run>", "thread_cpu_s_<i> <CPU s of thread i>" (a machine
 *   busy with other work stretches wall times; equal CPU times show that nothing serializes),
 *   "value <thread> <OUTPUT_VR after the run, %.17g>" (thread -1: the single run)
 * and exits 0, or 1 on a failed call. No Python anywhere: instances share nothing but the code.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String format, ...)
{
    (void)env, (void)name, (void)status, (void)category, (void)format;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
} f;

static const char *guid, *uri;
static int n_steps, n_settings;
static double step;
static fmi2ValueReference output, setting_vr[64];
static double setting_value[64];

typedef struct {
    int index;
    double value;
    int failed;
    double cpu_s;   /* CPU time of the thread's run (CLOCK_THREAD_CPUTIME_ID) */
} Job;

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double thread_cpu(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static void *run(void *argument)
{
    Job *job = (Job *)argument;
    char name[32];
    int k;
    fmi2Component c;
    double cpu0 = thread_cpu();
    snprintf(name, sizeof name, "instance%d", job->index);
    c = f.instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        job->failed = 1;
        return NULL;
    }
    for (k = 0; k < n_settings; k++) f.set_real(c, &setting_vr[k], 1, &setting_value[k]);
    if (f.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning || f.enter(c) > fmi2Warning
        || f.exit(c) > fmi2Warning) {
        job->failed = 1;
        f.free_instance(c);
        return NULL;
    }
    for (k = 0; k < n_steps; k++)
        if (f.do_step(c, k * step, (k + 1) * step - k * step, fmi2True) > fmi2Warning) {
            job->failed = 1;
            break;
        }
    f.get_real(c, &output, 1, &job->value);
    f.free_instance(c);
    job->cpu_s = thread_cpu() - cpu0;
    return NULL;
}

int main(int argc, char **argv)
{
    void *library;
    int n_threads, i, failed = 0;
    Job single = {-1, 0.0, 0}, *jobs;
    pthread_t *threads;
    double t0, single_s, parallel_s;
    if (argc < 8) {
        fprintf(stderr, "usage: fmi2_threads LIBRARY GUID RESOURCE_URI N_STEPS STEP_S N_THREADS OUTPUT_VR [VR=VALUE ...]\n");
        return 2;
    }
    guid = argv[2];
    uri = argv[3];
    n_steps = atoi(argv[4]);
    step = atof(argv[5]);
    n_threads = atoi(argv[6]);
    output = (fmi2ValueReference)strtoul(argv[7], NULL, 10);
    for (i = 8; i < argc && n_settings < 64; i++, n_settings++) {
        char *equals = strchr(argv[i], '=');
        if (equals == NULL) return 2;
        setting_vr[n_settings] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        setting_value[n_settings] = atof(equals + 1);
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL || n_threads < 1 || n_threads > 64) {
        fprintf(stderr, "fmi2_threads: %s\n", library == NULL ? dlerror() : "bad N_THREADS");
        return 2;
    }
    *(void **)&f.instantiate = dlsym(library, "fmi2Instantiate");
    *(void **)&f.free_instance = dlsym(library, "fmi2FreeInstance");
    *(void **)&f.setup = dlsym(library, "fmi2SetupExperiment");
    *(void **)&f.enter = dlsym(library, "fmi2EnterInitializationMode");
    *(void **)&f.exit = dlsym(library, "fmi2ExitInitializationMode");
    *(void **)&f.get_real = dlsym(library, "fmi2GetReal");
    *(void **)&f.set_real = dlsym(library, "fmi2SetReal");
    *(void **)&f.do_step = dlsym(library, "fmi2DoStep");
    t0 = now();
    run(&single);
    single_s = now() - t0;
    jobs = calloc((size_t)n_threads, sizeof *jobs);
    threads = calloc((size_t)n_threads, sizeof *threads);
    t0 = now();
    for (i = 0; i < n_threads; i++) {
        jobs[i].index = i;
        pthread_create(&threads[i], NULL, run, &jobs[i]);
    }
    for (i = 0; i < n_threads; i++) pthread_join(threads[i], NULL);
    parallel_s = now() - t0;
    printf("single_s %.6f\nparallel_s %.6f\nstep_us %.3f\n", single_s, parallel_s, 1e6 * single_s / n_steps);
    printf("single_cpu_s %.6f\n", single.cpu_s);
    for (i = 0; i < n_threads; i++) printf("thread_cpu_s_%d %.6f\n", i, jobs[i].cpu_s);
    printf("value -1 %.17g\n", single.value);
    failed |= single.failed;
    for (i = 0; i < n_threads; i++) {
        printf("value %d %.17g\n", i, jobs[i].value);
        failed |= jobs[i].failed;
    }
    free(jobs);
    free(threads);
    return failed ? 1 : 0;
}
