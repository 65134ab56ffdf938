"""The standalone C runtime of the vehicle (issue 17) against the Python model, measured in one run.

- Right-hand side: one call of :meth:`FlexibleVehicleModel.rhs` (Python) against
  ``fv_vehicle_rhs`` timed inside C (many calls in one C loop, no ctypes per call) and through
  ctypes (:class:`flexvehicle.runtime.vehicle.CVehicleModel`).
- Vehicle doStep at 1 ms (3 + 3 bending modes, 1 torsion mode, 4 RK4 sub-steps of 0.25 ms):
  ``fv_flexible_vehicle_class.do_step`` timed in a tiny C host compiled by this script (the model
  class without an FMI layer: what an FMI 2.0/3.0 entry layer adds is a few calls), against the
  Python FMU's work per doStep (4 :meth:`FlexibleVehicleModel.step`). Target: <= 25 us.
  The same host runs two instances in two threads against one instance (target: wall time
  within 1.3x).
- Scenario A elastic, monolithic, to its divergence: the simulation loop with ``runtime="c"``
  against ``runtime="python"`` (model build excluded; target: well under 0.3 s against 2.7 s).

Usage: ``python benchmarks/bench_runtime.py [--json] [--steps N]``. Prints ratios of numbers
measured in this run (the machine's load changes the absolute figures, not much the ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

HOST_SOURCE = r"""
#define _POSIX_C_SOURCE 199309L
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "vehicle.h"

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
static double cpu(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
static void quiet(void *env, fv_status s, const char *c, const char *m) { (void)env; (void)s; (void)c; (void)m; }
typedef struct { const char *resources; int steps; double seconds, cpu_seconds; int status; } job;

static void *run(void *argument) {
    job *j = (job *)argument;
    const fv_model_class *cls = &fv_flexible_vehicle_class;
    fv_log_sink sink = {quiet, NULL};
    void *instance = cls->instantiate(j->resources, &sink);
    int k;
    double start, start_cpu;
    if (!instance) { j->status = -1; return NULL; }
    cls->set_real(instance, 23, 90000.0);   /* thrust */
    cls->set_boolean(instance, 32, 1);      /* motor_on */
    cls->enter_initialization(instance, 0.0);
    j->status = cls->exit_initialization(instance);
    start = now();
    start_cpu = cpu();
    for (k = 0; k < j->steps && j->status == 0; ++k) {
        j->status = cls->do_step(instance, k * 1e-3, 1e-3);
    }
    j->seconds = now() - start;
    j->cpu_seconds = cpu() - start_cpu;
    cls->free_instance(instance);
    return NULL;
}

int main(int argc, char **argv) {
    job one = {argv[1], atoi(argv[2]), 0.0, 0.0, 0};
    job two[2] = {{argv[1], atoi(argv[2]), 0.0, 0.0, 0}, {argv[1], atoi(argv[2]), 0.0, 0.0, 0}};
    pthread_t threads[2];
    double start, both;
    int i, repeat;
    (void)argc;
    /* rhs in one C loop */
    {
        char error[512];
        FILE *f;
        long size;
        unsigned char *bytes;
        char path[4096];
        fv_vehicle_options options = {3, 1, 0.02, 0.02, 1.0, 2.5, 1, 1};
        fv_vehicle_model *model;
        fv_vehicle_inputs in = {90000.0, 1, 1.1, 336.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        double state[FV_VEHICLE_MAX_STATE] = {0}, derivative[FV_VEHICLE_MAX_STATE], sum = 0.0, t0;
        snprintf(path, sizeof path, "%s/vehicle.fvd", argv[1]);
        f = fopen(path, "rb");
        fseek(f, 0, SEEK_END); size = ftell(f); fseek(f, 0, SEEK_SET);
        bytes = malloc(size); if (fread(bytes, 1, size, f) != (size_t)size) return 2; fclose(f);
        model = fv_vehicle_model_new(bytes, size, &options, error, sizeof error);
        if (!model) { fprintf(stderr, "%s\n", error); return 2; }
        state[2] = -1000.0; state[3] = 1000.0; state[6] = 0.9999; state[8] = 0.0087; state[11] = 0.01;
        for (i = 13; i < model->size; ++i) state[i] = 1e-4 * (i - 12);
        t0 = now();
        for (repeat = 0; repeat < 200000; ++repeat) {
            state[0] = repeat * 1e-9;
            fv_vehicle_rhs(model, state, &in, derivative);
            sum += derivative[16];
        }
        printf("rhs_s %.9g %g\n", (now() - t0) / 200000, sum);
        fv_vehicle_model_free(model);
        free(bytes);
    }
    run(&one);
    start = now();
    for (i = 0; i < 2; ++i) pthread_create(&threads[i], NULL, run, &two[i]);
    for (i = 0; i < 2; ++i) pthread_join(threads[i], NULL);
    both = now() - start;
    printf("do_step_s %.9g %.9g\nthreads_s %.9g %.9g\nstatus %d %d %d\n", one.seconds / one.steps,
           one.cpu_seconds / one.steps, one.seconds, both, one.status, two[0].status, two[1].status);
    return 0;
}
"""


def c_host(resources: Path, steps: int) -> dict:
    """Compile the timing host against native/runtime and run it."""
    from flexvehicle.runtime import source_dir

    sources = sorted(str(p) for p in source_dir().glob("*.c"))
    with tempfile.TemporaryDirectory() as folder:
        host_c = Path(folder) / "host.c"
        host_c.write_text(HOST_SOURCE)
        binary = Path(folder) / "host"
        subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic",
                        f"-I{source_dir()}", "-o", str(binary), str(host_c), *sources, "-lm", "-lpthread"],
                       check=True)
        output = subprocess.run([str(binary), str(resources), str(steps)], check=True, capture_output=True,
                                text=True).stdout
    values = {}
    for line in output.splitlines():
        key, *numbers = line.split()
        values[key] = [float(n) for n in numbers]
    assert values["status"] == [0.0, 0.0, 0.0], values
    return {"rhs_s": values["rhs_s"][0], "do_step_s": values["do_step_s"][0], "do_step_cpu_s": values["do_step_s"][1],
            "one_instance_s": values["threads_s"][0], "two_threads_s": values["threads_s"][1]}


def python_timings(number: int = 2000) -> dict:
    from flexvehicle import dynamics
    from flexvehicle.runtime.vehicle import CVehicleModel

    model = dynamics.build_model()
    c_model = CVehicleModel()
    state = model.initial_state(dynamics.InitialConditions(alpha_rad=0.0175, beta_rad=0.0087), 336.4)
    state[13:] = 1e-4 * np.arange(1, len(state) - 12)
    inputs = dynamics.FlightInputs(9e4, True, 1.1, 336.4)
    rhs_python = min(timeit.repeat(lambda: model.rhs(0.0, state, inputs), number=number, repeat=3)) / number
    rhs_ctypes = min(timeit.repeat(lambda: c_model.rhs(0.0, state, inputs), number=number, repeat=3)) / number

    def python_do_step():  # what the Python FMU's doStep computes at H = 1 ms
        x = state
        for k in range(4):
            x = model.step(k * 2.5e-4, x, 2.5e-4, inputs)

    do_step_python = min(timeit.repeat(python_do_step, number=number // 8, repeat=3)) / (number // 8)
    return {"rhs_python_s": rhs_python, "rhs_ctypes_s": rhs_ctypes, "do_step_python_s": do_step_python}


def scenario_loop_times() -> dict:
    """Elastic scenario A to divergence: the simulation loop (model built beforehand) per runtime."""
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.runtime.vehicle import c_model_for
    from flexvehicle.simulate import scenario_a, scenario_model, simulate

    model = scenario_model(scenario_a(), ModelOptions())
    c_model_for(model)  # the export and the library, once
    times = {}
    for runtime in ("c", "python"):
        start = time.perf_counter()
        run = simulate(scenario_a(), model=model, runtime=runtime)
        times[f"loop_{runtime}_s"] = time.perf_counter() - start
        times[f"t_divergence_{runtime}_s"] = run.t_end_s
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--steps", type=int, default=20000, help="doSteps of the C host (default 20000)")
    args = parser.parse_args(argv)
    from flexvehicle.runtime.vehicle import vehicle_resources

    results = c_host(vehicle_resources(), args.steps)
    results.update(python_timings())
    results.update(scenario_loop_times())
    results["rhs_ratio_python_over_c"] = results["rhs_python_s"] / results["rhs_s"]
    results["do_step_ratio_python_over_c"] = results["do_step_python_s"] / results["do_step_s"]
    results["two_threads_over_one"] = results["two_threads_s"] / results["one_instance_s"]
    results["loop_ratio_python_over_c"] = results["loop_python_s"] / results["loop_c_s"]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"RHS (3+3 bending, 1 torsion): Python {results['rhs_python_s'] * 1e6:.2f} us, "
          f"C {results['rhs_s'] * 1e6:.3f} us in C ({results['rhs_ctypes_s'] * 1e6:.2f} us through ctypes): "
          f"{results['rhs_ratio_python_over_c']:.0f}x")
    print(f"doStep at 1 ms (4 RK4 sub-steps): C host {results['do_step_s'] * 1e6:.2f} us wall, "
          f"{results['do_step_cpu_s'] * 1e6:.2f} us CPU (target <= 25 us), "
          f"Python model {results['do_step_python_s'] * 1e6:.0f} us: {results['do_step_ratio_python_over_c']:.0f}x")
    print(f"two instances in two threads: {results['two_threads_s']:.3f} s against one alone "
          f"{results['one_instance_s']:.3f} s ({results['two_threads_over_one']:.2f}x, target <= 1.3x)")
    print(f"scenario A elastic to divergence (t = {results['t_divergence_c_s']:.5g} s, Python "
          f"{results['t_divergence_python_s']:.5g} s), simulation loop: C {results['loop_c_s']:.3f} s, "
          f"Python {results['loop_python_s']:.3f} s: {results['loop_ratio_python_over_c']:.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
