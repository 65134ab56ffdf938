"""Closed-loop aeroservoelastic analysis (issue 11): speed of the linear analysis and the station sweep.

- One condition (Mach 3.0, 1000 m, thrust 0, gyro at 2.5 m, K = 0.05 s, T = 1 ms): model build,
  linearization with the fin inputs and gyro outputs, loop at the co-simulation's delay, margins,
  labelled closed-loop roots and the critical gain. Target: under 0.5 s.
- A sweep of 50 gyro stations along the body (one linearization, mode-1 margins and K_crit at
  each station), serial. Target: under 10 s.
- The closed-loop co-simulation of scenario A against the open-loop one (ratio, target under
  1.3): :func:`cosimulation_ratio` (``build/VehicleA_autopilot.ssp`` run ``nominal`` against
  ``build/VehicleA.ssp`` run ``elastic``, 10 s each; needs ``python build.py``; ``--cosim-stop``
  shortens them, ``--cosim-stop 0`` skips them).

Usage: ``python benchmarks/bench_ase.py [--json] [--repeat N] [--cosim-stop S]``.
"""

from __future__ import annotations

import argparse
import json
import time


def linear_analysis_once():
    """Wall and CPU times [s] of the model build and of the analysis at one condition, K_crit, mode."""
    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.dynamics import ModelOptions, build_model
    from flexvehicle.stability import analysis_options, servo

    wall, cpu = time.perf_counter(), time.process_time()
    point = servo.reference_point(3.0, 1000.0, 0.0)
    model = build_model(None, None, analysis_options(ModelOptions(), 0.0))
    build = (time.perf_counter() - wall, time.process_time() - cpu)
    wall, cpu = time.perf_counter(), time.process_time()
    analysis = servo.servo_analysis(model, point, AutopilotParameters(rate_gain_s=0.05))
    analyse = (time.perf_counter() - wall, time.process_time() - cpu)
    return build, analyse, analysis.critical.rate_gain_s, analysis.critical.mode


def station_sweep_once(n_stations: int = 50):
    """Wall time [s] of the station sweep (linearization included) and the peak station [m]."""
    import numpy as np

    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.dynamics import ModelOptions, build_model
    from flexvehicle.stability import analysis_options, servo

    model = build_model(None, None, analysis_options(ModelOptions(), 0.0))
    wall, cpu = time.perf_counter(), time.process_time()
    plant = servo.vehicle_plant(model, servo.reference_point(3.0, 1000.0, 0.0))
    stations = np.linspace(0.0, float(model.vehicle.length_m), n_stations)
    sweep = servo.station_sweep(plant, AutopilotParameters(rate_gain_s=0.05), stations)
    elapsed = (time.perf_counter() - wall, time.process_time() - cpu)
    peak = float(stations[int(np.nanargmax(sweep["critical_rate_gain_s"]))])
    return elapsed, peak


def _timed_cosim(ssp: str, run: str, stop_s: float) -> tuple[float, float, str]:
    """Wall and CPU time [s] of one flexcosim run of an SSP (read, instantiate, run, close)."""
    from flexcosim.runner import run_system
    from flexcosim.ssp import read_system

    wall, cpu = time.perf_counter(), time.process_time()
    with read_system(ssp) as system:
        result = run_system(system, run, stop_s=stop_s, step_s=1e-3, alpha_limit_deg=90.0, output_interval_s=0.01)
    return time.perf_counter() - wall, time.process_time() - cpu, result.reason


def cosimulation_ratio(stop_s: float = 10.0, build_dir: str = "build"):
    """Closed-loop (three FMUs) against open-loop (two FMUs) co-simulation of scenario A.

    ``build/VehicleA_autopilot.ssp`` run ``nominal`` (vehicle, atmosphere and Autopilot; gyro at
    5.2 m, K = 0.1 s) against ``build/VehicleA.ssp`` run ``elastic``, both through flexcosim,
    Gauss-Seidel at 1 ms with rollback states, recording every output every 10 ms, the divergence
    limit lifted to 90 deg so that both cover ``stop_s``; measured one after the other in this
    run. Returns ``{"open_loop_s", "closed_loop_s", "open_loop_cpu_s", "closed_loop_cpu_s",
    "ratio", "ratio_cpu", "stop_s"}``, or None when the SSPs are not built (``python build.py``).
    """
    from pathlib import Path

    open_ssp, closed_ssp = Path(build_dir) / "VehicleA.ssp", Path(build_dir) / "VehicleA_autopilot.ssp"
    if not (open_ssp.is_file() and closed_ssp.is_file()):
        return None
    open_wall, open_cpu, _ = _timed_cosim(str(open_ssp), "elastic", stop_s)
    closed_wall, closed_cpu, _ = _timed_cosim(str(closed_ssp), "nominal", stop_s)
    return {"open_loop_s": open_wall, "closed_loop_s": closed_wall, "open_loop_cpu_s": open_cpu,
            "closed_loop_cpu_s": closed_cpu, "ratio": closed_wall / open_wall, "ratio_cpu": closed_cpu / open_cpu,
            "stop_s": stop_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of the single analysis (best kept)")
    parser.add_argument("--stations", type=int, default=50, help="stations of the sweep")
    parser.add_argument("--cosim-stop", type=float, default=10.0, metavar="S",
                        help="simulated time of each co-simulation of the ratio [s] (default 10; 0 skips)")
    args = parser.parse_args()

    runs = [linear_analysis_once() for _ in range(max(1, args.repeat))]
    build_wall, build_cpu = min(run[0][0] for run in runs), min(run[0][1] for run in runs)
    wall, cpu = min(run[1][0] for run in runs), min(run[1][1] for run in runs)
    k_crit, mode = runs[0][2], runs[0][3]
    (sweep_wall, sweep_cpu), peak = station_sweep_once(args.stations)
    cosim = cosimulation_ratio(args.cosim_stop) if args.cosim_stop > 0 else None
    figures = {
        "model_build_s": build_wall, "model_build_cpu_s": build_cpu,
        "single_analysis_s": wall, "single_analysis_cpu_s": cpu,
        "single_total_s": build_wall + wall,
        "single_analysis_target_s": 0.5,
        "critical_rate_gain_s_at_2_5m": k_crit,
        "critical_mode": mode,
        "station_sweep_s": sweep_wall, "station_sweep_cpu_s": sweep_cpu,
        "station_sweep_stations": args.stations,
        "station_sweep_target_s": 10.0,
        "station_of_largest_k_crit_m": peak,
        "cosimulation": cosim,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print("closed-loop aeroservoelastic analysis, Mach 3.0, 1000 m, thrust 0, T = 1 ms, fin hold 1 ms")
    print(f"  (best of {len(runs)}; wall time, CPU time of this process in brackets)")
    print(f"  model build (modal analysis, 200 elements)               {build_wall:7.3f} s  ({build_cpu:.3f} s)")
    print(f"  analysis at one condition (linearize, margins, K_crit)   {wall:7.3f} s  ({cpu:.3f} s)   target < 0.5 s")
    print(f"    K_crit at the gyro station 2.5 m: {k_crit:.4f} s ({mode})")
    print(f"  sweep of {args.stations} gyro stations, serial                {sweep_wall:7.3f} s  ({sweep_cpu:.3f} s)   "
          "target < 10 s")
    print(f"    largest K_crit at {peak:.2f} m (mode-1 slope node near 5.2 m)")
    if cosim is None:
        print("  closed-loop / open-loop co-simulation: not measured here (see cosimulation_ratio)")
    else:
        print(f"  co-simulation of scenario A, {cosim['stop_s']:g} s: open loop {cosim['open_loop_s']:.2f} s "
              f"({cosim['open_loop_cpu_s']:.2f} s), closed loop {cosim['closed_loop_s']:.2f} s "
              f"({cosim['closed_loop_cpu_s']:.2f} s)")
        print(f"  closed-loop / open-loop co-simulation ratio              {cosim['ratio']:7.2f}     "
              f"(CPU {cosim['ratio_cpu']:.2f})   target < 1.3")


if __name__ == "__main__":
    main()
