/*
 * cosim_run.c -- run an SSP system with libcosim's C library (libcosimc), as the OSP `cosim`
 * tool does, and print chosen real outputs of one component at the end.
 *
 * Usage: cosim_run SYSTEM.ssp STOP_S STEP_S COMPONENT VARIABLE...
 * Prints "value <variable> <%.17g>" per variable and exits 0 (COSIM_LOG_LEVEL: libcosim's log
 * level, 0 trace .. 4 error, default 4); on a libcosim error prints it
 * to stderr and exits 1. libcosimc ships no header with libcosimpy: the few declarations
 * below follow its cosim.h (libcosimc 0.10).
 */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SLAVE_NAME_MAX_SIZE 1024
typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_observer_s cosim_observer;
typedef int64_t cosim_time_point;
typedef int64_t cosim_duration;
typedef int cosim_slave_index;
typedef uint32_t cosim_value_reference;
typedef struct { char name[SLAVE_NAME_MAX_SIZE]; cosim_slave_index index; } cosim_slave_info;
typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    cosim_value_reference reference;
    int type, causality, variability;
} cosim_variable_description;

cosim_execution *cosim_ssp_fixed_step_execution_create(const char *ssp, bool start_time_defined,
                                                       cosim_time_point start_time, cosim_duration step);
int cosim_execution_destroy(cosim_execution *);
int cosim_execution_get_num_slaves(cosim_execution *);
int cosim_execution_get_slave_infos(cosim_execution *, cosim_slave_info[], size_t);
int cosim_slave_get_num_variables(cosim_execution *, cosim_slave_index);
int cosim_slave_get_variables(cosim_execution *, cosim_slave_index, cosim_variable_description[], size_t);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_execution_add_observer(cosim_execution *, cosim_observer *);
int cosim_observer_destroy(cosim_observer *);
int cosim_execution_simulate_until(cosim_execution *, cosim_time_point);
int cosim_observer_slave_get_real(cosim_observer *, cosim_slave_index, const cosim_value_reference[], size_t, double[]);
const char *cosim_last_error_message(void);
void cosim_log_set_output_level(int);

static int failed(const char *what)
{
    fprintf(stderr, "cosim_run: %s: %s\n", what, cosim_last_error_message());
    return 1;
}

int main(int argc, char **argv)
{
    cosim_execution *execution;
    cosim_observer *observer;
    cosim_slave_info infos[64];
    cosim_variable_description *variables;
    int n_slaves, n_variables, i, k, slave = -1, n_wanted = argc - 5;
    cosim_value_reference wanted[64];
    double values[64];
    if (argc < 6 || n_wanted > 64) {
        fprintf(stderr, "usage: cosim_run SYSTEM.ssp STOP_S STEP_S COMPONENT VARIABLE...\n");
        return 2;
    }
    cosim_log_set_output_level(getenv("COSIM_LOG_LEVEL") ? atoi(getenv("COSIM_LOG_LEVEL")) : 4);  /* 4: errors */
    execution = cosim_ssp_fixed_step_execution_create(argv[1], false, 0,
                                                      (cosim_duration)(atof(argv[3]) * 1e9 + 0.5));
    if (execution == NULL) return failed("loading the system");
    n_slaves = cosim_execution_get_num_slaves(execution);
    if (n_slaves > 64 || cosim_execution_get_slave_infos(execution, infos, (size_t)n_slaves) != 0)
        return failed("listing the components");
    for (i = 0; i < n_slaves; i++) {
        printf("component %s\n", infos[i].name);
        if (strcmp(infos[i].name, argv[4]) == 0) slave = infos[i].index;
    }
    if (slave < 0) { fprintf(stderr, "cosim_run: no component %s\n", argv[4]); return 2; }
    n_variables = cosim_slave_get_num_variables(execution, slave);
    variables = calloc((size_t)n_variables, sizeof *variables);
    if (variables == NULL || cosim_slave_get_variables(execution, slave, variables, (size_t)n_variables) < 0)
        return failed("listing the variables");
    for (k = 0; k < n_wanted; k++) {
        for (i = 0; i < n_variables && strcmp(variables[i].name, argv[5 + k]) != 0; i++) {}
        if (i == n_variables) { fprintf(stderr, "cosim_run: no variable %s\n", argv[5 + k]); return 2; }
        wanted[k] = variables[i].reference;
    }
    observer = cosim_last_value_observer_create();
    if (observer == NULL || cosim_execution_add_observer(execution, observer) != 0) return failed("observer");
    /* -1 on failure; otherwise whether the target time was reached (1) */
    if (cosim_execution_simulate_until(execution, (cosim_time_point)(atof(argv[2]) * 1e9 + 0.5)) != 1)
        return failed("simulating");
    if (cosim_observer_slave_get_real(observer, slave, wanted, (size_t)n_wanted, values) != 0)
        return failed("reading the outputs");
    for (k = 0; k < n_wanted; k++) printf("value %s %.17g\n", argv[5 + k], values[k]);
    free(variables);
    if (cosim_execution_destroy(execution) != 0) return failed("destroying the execution");
    cosim_observer_destroy(observer);
    return 0;
}
