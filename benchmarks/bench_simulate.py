"""Speed of the equations of motion and of the monolithic simulator (issue: equations of motion).

Prints, measured in one run:

* microseconds per right-hand-side call (3 + 3 bending modes, 1 torsion mode; target < 25 us);
* wall time of the 10 s elastic scenario A at the RK4 step 2.5e-4 s (target < 5 s), both with
  the default divergence stop (the run ends near 4.3 s) and with the limit lifted (all 10 s);
* the ratio of that RK4 run's time to scipy ``solve_ivp`` (DOP853) reaching the same
  final-state accuracy on the same right-hand side (target: RK4 faster, ratio < 1).

Usage: ``python benchmarks/bench_simulate.py [--json] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.integrate import solve_ivp

from flexvehicle import atmosphere
from flexvehicle.dynamics import ModelOptions
from flexvehicle.integrate import integrate_fixed_step
from flexvehicle.simulate import scenario_a, scenario_environment, scenario_model, simulate


def block_error(state, reference):
    """Largest relative error of the velocity, rate and elastic blocks of a final state."""
    blocks = (slice(3, 6), slice(10, 13), slice(13, None))
    return max(float(np.linalg.norm(state[b] - reference[b]) / np.linalg.norm(reference[b])) for b in blocks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="shorter DOP853 span (2 s) for a fast check")
    args = parser.parse_args()

    scenario = scenario_a()
    model = scenario_model(scenario, ModelOptions())
    environment = scenario_environment(scenario, model.vehicle)
    state0 = model.initial_state(scenario.initial, atmosphere.us1976_scalar(1000.0).speed_of_sound)
    inputs = environment.inputs(0.0, 1000.0)
    state = state0.copy()
    state[13:] = 1e-4 * np.arange(1, model.layout.size - 12)

    calls = 20000
    start = time.perf_counter()
    for _ in range(calls):
        model.rhs(0.0, state, inputs)
    rhs_us = (time.perf_counter() - start) / calls * 1e6

    start = time.perf_counter()
    stopped = simulate(scenario, model=model, output_interval_s=0.01)
    stopped_s = time.perf_counter() - start

    lifted = scenario.__class__(**{**scenario.__dict__, "alpha_limit_deg": 90.0})
    start = time.perf_counter()
    simulate(lifted, model=model, output_interval_s=0.01)
    full_s = time.perf_counter() - start

    # RK4 against DOP853 at equal final-state accuracy, same right-hand side, same span.
    span_s = 2.0 if args.quick else 10.0

    def fun(t, y):
        return model.rhs(t, y, environment.inputs(t, -y[2]))

    reference = solve_ivp(fun, (0.0, span_s), state0, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    n_steps = int(round(span_s / 2.5e-4))
    start = time.perf_counter()
    rk4 = integrate_fixed_step(fun, 0.0, state0, 2.5e-4, n_steps)
    rk4_s = time.perf_counter() - start
    rk4_error = block_error(rk4.y, reference)
    dop_s, dop_rtol, dop_error, dop_nfev = None, None, None, None
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        start = time.perf_counter()
        solution = solve_ivp(fun, (0.0, span_s), state0, method="DOP853", rtol=rtol, atol=rtol * 1e-3)
        elapsed = time.perf_counter() - start
        error = block_error(solution.y[:, -1], reference)
        if error <= rk4_error:
            dop_s, dop_rtol, dop_error, dop_nfev = elapsed, rtol, error, solution.nfev
            break

    figures = {
        "rhs_call_us": rhs_us,
        "elastic_10s_run_with_divergence_stop_s": stopped_s,
        "elastic_run_stopped_at_s": stopped.t_end_s,
        "elastic_10s_run_full_s": full_s,
        "dop853_comparison_span_s": span_s,
        "rk4_time_s": rk4_s,
        "rk4_final_state_error": rk4_error,
        "rk4_rhs_calls": 4 * n_steps,
        "dop853_rtol_for_equal_accuracy": dop_rtol,
        "dop853_time_s": dop_s,
        "dop853_final_state_error": dop_error,
        "dop853_rhs_calls": dop_nfev,
        "ratio_rk4_to_dop853": (rk4_s / dop_s) if dop_s else None,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print("flexvehicle equations of motion and monolithic simulation (3 + 3 bending, 1 torsion mode)")
    print(f"  right-hand side call                      {rhs_us:10.2f} us   (target < 25 us)")
    print(f"  10 s elastic scenario A, stop at divergence {stopped_s:8.2f} s    (stopped at {stopped.t_end_s:.3f} s)")
    print(f"  10 s elastic scenario A, limit lifted     {full_s:10.2f} s    (target < 5 s)")
    print(f"  RK4 2.5e-4 s over {span_s:g} s                  {rk4_s:10.2f} s    error {rk4_error:.2e}, {4 * n_steps} calls")
    if dop_s:
        print(f"  DOP853 at equal accuracy (rtol {dop_rtol:.0e})     {dop_s:10.2f} s    error {dop_error:.2e}, {dop_nfev} calls")
        print(f"  ratio RK4 / DOP853                        {rk4_s / dop_s:10.2f}      (target < 1)")
    else:
        print("  DOP853 did not reach the RK4 accuracy at rtol >= 1e-12")


if __name__ == "__main__":
    main()
