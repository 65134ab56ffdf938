"""Benchmark: vehicle A free-free modal analysis with every modal matrix (target < 0.5 s).

Times, on 200 elements with 6 bending and 3 torsion modes: the modal analysis itself
(assembly, eigensolution, normalization, quadrature values), the part integrals of every lift
part, and the geometric stiffness of the unit axial loads at the nozzle and the axial-force
stations -- everything the equations of motion need. Prints a table, or one JSON object with
``--json``.

Usage: ``python benchmarks/bench_modes.py [--json] [--repeat N] [--elements N]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a

TARGET_MS = 500.0


def full_analysis(vehicle, n_elements: int):
    model = modal_analysis(vehicle, n_bending=6, n_torsion=3, n_elements=n_elements)
    for part in vehicle.lift_parts:
        model.part_integrals(part)
    for station in (vehicle.nozzle_station_m, vehicle.axial_force_station_m):
        model.geometric_stiffness(model.unit_axial_load(station))
    return model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeat", type=int, default=7, help="timed repetitions (default 7)")
    parser.add_argument("--elements", type=int, default=200, help="finite elements (default 200)")
    args = parser.parse_args()

    vehicle = vehicle_a()
    full_analysis(vehicle, args.elements)  # warm-up: imports, caches
    full_ms, eigen_ms = [], []
    for _ in range(args.repeat):
        start = time.perf_counter()
        model = full_analysis(vehicle, args.elements)
        full_ms.append(1e3 * (time.perf_counter() - start))
        start = time.perf_counter()
        modal_analysis(vehicle, n_bending=6, n_torsion=3, n_elements=args.elements)
        eigen_ms.append(1e3 * (time.perf_counter() - start))
    result = {
        "n_elements": args.elements,
        "n_bending": 6,
        "n_torsion": 3,
        "repeat": args.repeat,
        f"modal_analysis_{args.elements}_ms": statistics.median(eigen_ms),
        f"with_all_matrices_{args.elements}_ms": statistics.median(full_ms),
        f"with_all_matrices_{args.elements}_min_ms": min(full_ms),
        "target_ms": TARGET_MS,
        "ratio_to_target": statistics.median(full_ms) / TARGET_MS,
        "bending_hz": [round(value, 4) for value in model.bending_frequency_hz.tolist()],
        "torsion_hz": [round(value, 4) for value in model.torsion_frequency_hz.tolist()],
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"vehicle A modal analysis, {args.elements} elements, 6 bending + 3 torsion modes, median of {args.repeat}")
    print(f"  {'step':40s} {'time [ms]':>10s}")
    print(f"  {'modal analysis (assembly, eigh, modes)':40s} {result[f'modal_analysis_{args.elements}_ms']:10.1f}")
    print(f"  {'+ part integrals, geometric stiffness':40s} {result[f'with_all_matrices_{args.elements}_ms']:10.1f}")
    print(f"  {'fastest full run':40s} {result[f'with_all_matrices_{args.elements}_min_ms']:10.1f}")
    print(f"  {'target':40s} {TARGET_MS:10.1f}   (ratio {result['ratio_to_target']:.3f})")
    print(f"  bending [Hz]: {', '.join(f'{value:.2f}' for value in result['bending_hz'])}")
    print(f"  torsion [Hz]: {', '.join(f'{value:.2f}' for value in result['torsion_hz'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
