#!/usr/bin/env python3
"""Write the SYNTHETIC vehicle A aerodynamic database, examples/vehicle_a_synthetic_aero.csv.

9 alpha x 9 beta x 18 Mach points (m = 1458, as in the paper), alpha and beta from -6 to +6 deg,
Mach 1.5 to 4.9: the paper's models eqs. (77)-(83) plus a documented nonlinear residual and
seeded noise (see flexvehicle/ganam/synthetic.py for the formulas). It is NOT CFD data; the
first line of the file says so (a '#' comment: read it with pandas.read_csv(path, comment="#")).

Usage: python scripts/make_synthetic_aero_database.py [--seed N] [--out PATH]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from flexvehicle.ganam.synthetic import DEFAULT_SEED, HEADER_COMMENT, vehicle_a_synthetic_database

COLUMNS = ("alpha_deg", "beta_deg", "mach", "CA_motor_on", "CA_motor_off", "CA", "CY", "CN", "Cl", "Cm", "Cn")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"noise seed (default {DEFAULT_SEED})")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).resolve().parent.parent / "examples" / "vehicle_a_synthetic_aero.csv")
    args = parser.parse_args(argv)
    data = vehicle_a_synthetic_database(seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="", encoding="utf-8") as handle:
        handle.write(f"# {HEADER_COMMENT}; seed {args.seed}; CA = CA_motor_off\n")
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in zip(*(data[name] for name in COLUMNS)):
            writer.writerow([f"{value:.10g}" for value in row])
    print(f"wrote {args.out} ({len(data['mach'])} rows, SYNTHETIC)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
