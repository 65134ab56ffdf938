"""flexcosim (both FMUs, SSP) against the monolithic simulation (issue: co-simulation master).

The 10 s elastic scenario A, measured in one run, end to end in both cases:

- monolithic: ``flexvehicle.simulate.simulate`` (model build included), RK4 at 2.5e-4 s with the
  atmosphere and thrust evaluated at every RK4 stage, recording every 10 ms;
- co-simulation: ``build/VehicleA.ssp`` through flexcosim (read and check the SSP, extract and
  instantiate both FMUs, initialize, run, record every output every 10 ms, close), Gauss-Seidel
  at a 1 ms communication step, the vehicle sub-stepping with the same 2.5e-4 s RK4, the FMU
  states saved before every step for rollback.

The divergence limit is lifted to 90 deg in both (``alpha_limit_deg = 90``), so that both
cover the whole 10 s (the elastic vehicle peaks near 20 deg and recovers after burn-out).
Target: ratio co-simulation / monolithic at most 1.5. Also measured: the per-step cost of the
vehicle FMU's doStep alone, of saving both FMU states (fmi2GetFMUstate + fmi2FreeFMUstate), and
what the master adds per step (the exchange, the stop check, recording), from a second,
instrumented run of 2 s.

Usage: ``python build.py && python benchmarks/bench_cosim.py [--json] [--ssp build/VehicleA.ssp]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_cosim(ssp: str, stop_s: float, step_s: float):
    """Wall time [s] and the run of the elastic scenario A through flexcosim."""
    from flexcosim.runner import run_system
    from flexcosim.ssp import read_system

    start = time.perf_counter()
    with read_system(ssp) as system:
        run = run_system(system, "elastic", stop_s=stop_s, step_s=step_s, alpha_limit_deg=90.0,
                         output_interval_s=0.01)
    return time.perf_counter() - start, run


def step_breakdown(ssp: str, stop_s: float, step_s: float) -> dict:
    """Where a communication step goes: a second, instrumented run of ``stop_s``.

    ``FmuComponent.do_step``, ``get_state`` and ``free_state`` and ``Master.run`` are wrapped
    with timers (about 1 us per call of overhead, which is why the headline figure comes
    from the uninstrumented run). Returns microseconds per communication step and the set-up
    time (read, extract, instantiate, initialize) in seconds.
    """
    from flexcosim.component import FmuComponent
    from flexcosim.master import Master

    spent: dict[str, float] = {}
    originals = {}

    def timed(owner, name, key):
        original = getattr(owner, name)
        originals[(owner, name)] = original

        def wrapper(self, *args, **kwargs):
            start = time.perf_counter()
            try:
                return original(self, *args, **kwargs)
            finally:
                label = key(self)
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - start
        setattr(owner, name, wrapper)

    timed(FmuComponent, "do_step", lambda self: f"dostep {self.name}")
    timed(FmuComponent, "get_state", lambda self: "state")
    timed(FmuComponent, "free_state", lambda self: "state")
    timed(Master, "run", lambda self: "run")
    try:
        total_s, _ = run_cosim(ssp, stop_s, step_s)
    finally:
        for (owner, name), original in originals.items():
            setattr(owner, name, original)
    n_steps = int(round(stop_s / step_s))
    per_step = {key: 1e6 * value / n_steps for key, value in spent.items()}
    vehicle, atmosphere = per_step["dostep FlexibleVehicle"], per_step["dostep ThrustAtmosphere"]
    return {"vehicle_dostep_us": vehicle, "atmosphere_dostep_us": atmosphere,
            "state_save_us_per_step": per_step["state"],
            "master_own_us_per_step": per_step["run"] - vehicle - atmosphere - per_step["state"],
            "instrumented_step_us": per_step["run"],
            "setup_s": total_s - spent["run"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--ssp", default=str(ROOT / "build" / "VehicleA.ssp"))
    parser.add_argument("--stop", type=float, default=10.0, help="simulated time [s]")
    args = parser.parse_args()
    if not Path(args.ssp).is_file():
        sys.exit(f"bench_cosim: {args.ssp} not found; run python build.py first")

    from flexcosim.component import close_all_components
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, simulate

    step_s = 1e-3
    scenario = replace(scenario_a(), alpha_limit_deg=90.0)
    start = time.perf_counter()
    monolithic = simulate(scenario, ModelOptions(elastic=True), stop_s=args.stop, output_interval_s=0.01)
    monolithic_s = time.perf_counter() - start
    cosim_s, cosim = run_cosim(args.ssp, args.stop, step_s)
    costs = step_breakdown(args.ssp, min(args.stop, 2.0), step_s)
    close_all_components()

    n_steps = int(round(args.stop / step_s))
    per_step_us = 1e6 * cosim_s / n_steps
    mono_summary, cosim_summary = monolithic.summary(), cosim.summary()
    figures = {
        "simulated_s": args.stop,
        "communication_step_s": step_s,
        "monolithic_s": monolithic_s,
        "cosim_s": cosim_s,
        "ratio_cosim_to_monolithic": cosim_s / monolithic_s,
        "cosim_per_step_us": per_step_us,
        "vehicle_dostep_us": costs["vehicle_dostep_us"],
        "atmosphere_dostep_us": costs["atmosphere_dostep_us"],
        "state_save_us_per_step": costs["state_save_us_per_step"],
        "master_own_us_per_step": costs["master_own_us_per_step"],
        "instrumented_step_us": costs["instrumented_step_us"],
        "state_save_fraction_of_step": costs["state_save_us_per_step"] / per_step_us,
        "setup_s": costs["setup_s"],
        "t_end_monolithic_s": monolithic.t_end_s,
        "t_end_cosim_s": cosim.t_end_s,
        "max_abs_alpha_monolithic_deg": mono_summary["max_abs_alpha"],
        "max_abs_alpha_cosim_deg": cosim_summary["max_abs_alpha"],
        "final_mach_monolithic": float(monolithic.table["mach"][-1]),
        "final_mach_cosim": float(cosim.table["mach"][-1]),
        "retries": len(cosim.retries),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"elastic scenario A, {args.stop:g} s, divergence limit lifted to 90 deg in both")
    print(f"  monolithic (RK4 2.5e-4 s, environment at every stage)      {monolithic_s:8.2f} s")
    print(f"  flexcosim, both FMUs, Gauss-Seidel, 1 ms steps, rollback on {cosim_s:8.2f} s")
    print(f"  ratio co-simulation / monolithic                           {cosim_s / monolithic_s:8.2f}"
          "   (target <= 1.5)")
    print(f"  per communication step: {per_step_us:6.1f} us; in an instrumented 2 s run "
          f"{costs['instrumented_step_us']:6.1f} us, of which")
    print(f"    vehicle doStep {costs['vehicle_dostep_us']:6.1f} us, atmosphere doStep "
          f"{costs['atmosphere_dostep_us']:4.1f} us, saving both FMU states {costs['state_save_us_per_step']:4.1f} us "
          f"({100 * figures['state_save_fraction_of_step']:.1f} %),")
    print(f"    master's own work (exchange, stop check, recording) {costs['master_own_us_per_step']:5.1f} us; "
          f"set-up {costs['setup_s']:.2f} s")
    print(f"  max |alpha|: monolithic {mono_summary['max_abs_alpha']:.4f} deg, "
          f"co-simulation {cosim_summary['max_abs_alpha']:.4f} deg")
    print(f"  final Mach: monolithic {figures['final_mach_monolithic']:.6f}, "
          f"co-simulation {figures['final_mach_cosim']:.6f}")


if __name__ == "__main__":
    main()
