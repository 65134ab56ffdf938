"""Scenario A co-simulated with fmpy alone: the two FMUs of ``build/``, Gauss-Seidel at 1 ms.

A template for users who script fmpy themselves instead of using ``flexcosim``. It uses only
fmpy's public API (``read_model_description``, ``extract``, ``FMU2Slave``) and reproduces
``flexcosim run --elastic`` bit for bit (divergence at t = 4.307 s). Run ``python build.py``
first, then::

    python examples/fmpy_cosim.py                   # elastic; writes results/fmpy_cosim.csv and .png
    python examples/fmpy_cosim.py --rigid --stop 10 --out results/fmpy_rigid
    python examples/fmpy_cosim.py --autopilot       # closed loop: + build/Autopilot.fmu
    python examples/fmpy_cosim.py --autopilot --imu-station 1.0 --rate-gain 0.2 --stop 2

With ``--autopilot`` a third FMU closes the loop (the system of ``build/VehicleA_autopilot.ssp``):
the vehicle's rate gyro at ``imu_station`` feeds the Autopilot FMU, whose fin positions feed the
vehicle's fin inputs; the defaults are that system's ``nominal`` run (gyro at the mode-1 slope
node, 5.2 m, rate gain 0.1 s) and it reproduces ``flexcosim run build/VehicleA_autopilot.ssp
--run nominal`` bit for bit; ``--imu-station 1.0 --rate-gain 0.2`` is its ``forward_gyro`` run,
where bending mode 1 grows.

What a master has to do with these FMUs (and what fmpy's ``simulate_ssp`` does not do):

1. set the parameters by name before initialization (here scenario A, as in ``ssp/*.ssv``);
2. propagate the initial values: the vehicle's altitude output is valid in initialization
   mode, so the atmosphere is evaluated at the initial altitude (1000 m) and its air data
   and thrust are given to the vehicle *before* the first step (an input left at 0.0 would be
   an air density of zero, which the vehicle rightly refuses with fmi2Discard);
3. per communication step [t_n, t_n+1] (Gauss-Seidel): the atmosphere has direct feedthrough
   (altitude -> air data), the vehicle has none (its outputs depend on its state only), so set
   the atmosphere's altitude from the vehicle's current altitude, read the air data and
   thrust at t_n, set them as the vehicle's inputs, and step both FMUs;
4. stop when |alpha| or |beta| exceeds 10 deg (SPEC section 6's divergence criterion).

The time grid is t_n = n h, the float nearest to the exact decimal product (never accumulated;
n / 1000 for 1 ms), and every step is
``doStep(t_n, t_n+1 - t_n)``, exactly as flexcosim's master does: that is what makes the two
agree bit for bit.
"""

from __future__ import annotations

import argparse
import csv
import math
import shutil
import sys
from fractions import Fraction
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

#: Scenario A (SPEC section 6; the values of ssp/VehicleA_elastic.ssv).
VEHICLE_PARAMETERS = {
    "elastic": True, "n_bending_modes": 3, "n_torsion_modes": 1,
    "altitude0": 1000.0, "mach0": 3.0, "flight_path_angle0": 0.0, "heading0": 0.0,
    "alpha0": math.radians(1.0), "beta0": math.radians(0.5), "roll0": 0.0,
    "p0": 0.0, "q0": 0.0, "r0": 0.0, "internal_step": 2.5e-4,
}
ATMOSPHERE_PARAMETERS = {"thrust_scale": 1.0, "ignition_time": 0.0, "temperature_offset": 0.0}
#: The closed loop's nominal run (ssp/Autopilot_nominal.ssv; the gyro at ssp/VehicleA_imu_slope_node.ssv's 5.2 m).
AUTOPILOT_PARAMETERS = {
    "rate_gain": 0.1, "roll_gain": 0.05, "sample_period": 1e-3, "notch_frequency": 0.0,
    "notch_zero_damping": 0.02, "notch_pole_damping": 0.5, "actuator_frequency": 30.0,
    "actuator_damping": 0.7, "fin_limit": math.radians(20.0), "fin_rate_limit": math.radians(300.0),
}
#: (source FMU, output, target FMU, input) in Gauss-Seidel order: the atmosphere, which has
#: direct feedthrough, gets its input first and is read after it (ssp/SystemStructure.ssd).
CONNECTIONS = (
    ("vehicle", "altitude", "atmosphere", "altitude"),
    ("atmosphere", "thrust", "vehicle", "thrust"),
    ("atmosphere", "motor_on", "vehicle", "motor_on"),
    ("atmosphere", "air_density", "vehicle", "air_density"),
    ("atmosphere", "speed_of_sound", "vehicle", "speed_of_sound"),
)
#: The closed loop's connections (ssp/VehicleA_autopilot.ssd): neither FMU has direct feedthrough.
AUTOPILOT_CONNECTIONS = tuple(("vehicle", f"imu_{axis}", "autopilot", f"imu_{axis}") for axis in "pqr") + tuple(
    ("autopilot", f"fin_{axis}", "vehicle", f"fin_{axis}") for axis in ("pitch", "yaw", "roll"))
#: Recorded vehicle outputs (and, in the closed loop, AUTOPILOT_RECORDED of the autopilot).
RECORDED = ("alpha", "beta", "q", "r", "mach", "dynamic_pressure", "altitude")
AUTOPILOT_RECORDED = ("zeta_1", "imu_q", "fin_pitch", "fin_yaw")


class Fmu:
    """One FMI 2.0 co-simulation instance with get/set by variable name."""

    def __init__(self, path: Path, instance_name: str):
        description = read_model_description(str(path))
        self.unzip_dir = extract(str(path))
        self.variables = {v.name: v for v in description.modelVariables}
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=description.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(loggingOn=True)   # fmpy prints the FMU's messages (errors) to stdout

    def set(self, name: str, value) -> None:
        variable = self.variables[name]
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                  "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[variable.type]
        setter([variable.valueReference], [value])

    def get(self, name: str):
        variable = self.variables[name]
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                  "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[variable.type]
        return getter([variable.valueReference])[0]

    def close(self) -> None:
        """terminate, freeInstance, remove the extracted files."""
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzip_dir, ignore_errors=True)


def release_pythonfmu(paths) -> None:
    """Call pythonfmu's ``finalizePythonInterpreter()`` in each FMU library, once all are freed.

    FMUs with pythonfmu 0.7.0's own binaries (built without a C compiler) can abort a Python
    host at exit (a double free in their library destructor) unless this runs first (README,
    "FMUs"); behind build.py's native layer the FMU library has no such function, owns the
    exit itself, and this does nothing. ``RTLD_NOLOAD``: only libraries that are still loaded;
    it never loads one.
    """
    import ctypes
    import os

    for path in paths:
        try:
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        except OSError:
            continue
        finalize = getattr(library, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize()


def grid_time(n: int, step_s: float) -> float:
    """Communication point t_n = n h as flexcosim's master computes it: never accumulated, and the
    float nearest to the exact decimal product (n / 1000 for 1 ms: 0.007, not 0.007000000000000001)."""
    step = Fraction(repr(step_s))
    return n * step.numerator / step.denominator


def exchange(fmus: dict, connections) -> None:
    """Gauss-Seidel exchange at a communication point, in the order of ``connections``."""
    for source, output, target, input_name in connections:
        fmus[target].set(input_name, fmus[source].get(output))


def record(t: float, fmus: dict) -> list:
    row = [t] + [fmus["vehicle"].get(name) for name in RECORDED]
    if "autopilot" in fmus:
        row += [fmus["vehicle"].get(name) for name in AUTOPILOT_RECORDED[:2]]
        row += [fmus["autopilot"].get(name) for name in AUTOPILOT_RECORDED[2:]]
    return row


def run(build: Path, elastic: bool = True, stop_s: float = 10.0, step_s: float = 1e-3,
        alpha_limit_deg: float = 10.0, autopilot: dict | None = None, imu_station_m: float = 5.2):
    """Co-simulate scenario A; returns (rows, reason). Each row: time and RECORDED [SI units].

    ``autopilot``: parameters of build/Autopilot.fmu to close the loop with (None: open loop);
    the rows then also hold AUTOPILOT_RECORDED.
    """
    parameters = {"vehicle": {**VEHICLE_PARAMETERS, "elastic": elastic}, "atmosphere": ATMOSPHERE_PARAMETERS}
    files = {"vehicle": "FlexibleVehicle", "atmosphere": "ThrustAtmosphere"}
    connections = CONNECTIONS
    if autopilot is not None:
        parameters["vehicle"]["imu_station"] = imu_station_m
        parameters["autopilot"] = autopilot
        files["autopilot"] = "Autopilot"
        connections = CONNECTIONS + AUTOPILOT_CONNECTIONS
    fmus: dict[str, Fmu] = {}
    try:
        for key, name in files.items():
            fmus[key] = Fmu(build / f"{name}.fmu", name)
        for key, fmu in fmus.items():
            for name, value in parameters[key].items():
                fmu.set(name, value)
            fmu.fmu.setupExperiment(startTime=0.0, stopTime=stop_s)
            fmu.fmu.enterInitializationMode()
        exchange(fmus, connections)              # the air at the initial altitude, before step 1
        for fmu in fmus.values():
            fmu.fmu.exitInitializationMode()
        exchange(fmus, connections)              # the same values, now for t = 0

        limit_rad = math.radians(alpha_limit_deg)
        rows = [record(0.0, fmus)]
        reason = f"reached the end time {stop_s:g} s"
        n_steps = int(round(stop_s / step_s))
        for n in range(1, n_steps + 1):
            t_start, t = grid_time(n - 1, step_s), grid_time(n, step_s)
            for fmu in fmus.values():           # any order: the inputs are set already
                fmu.fmu.doStep(currentCommunicationPoint=t_start, communicationStepSize=t - t_start)
            exchange(fmus, connections)
            rows.append(record(t, fmus))
            alpha, beta = rows[-1][1], rows[-1][2]
            worst = max(abs(alpha), abs(beta))
            if worst > limit_rad:
                angle = "alpha" if abs(alpha) >= abs(beta) else "beta"
                reason = (f"|{angle}| = {math.degrees(worst):.3f} deg exceeded the limit "
                          f"{alpha_limit_deg:g} deg at t = {t:.6g} s")
                break
        return rows, reason
    finally:
        libraries = [fmu.fmu.dll._name for fmu in fmus.values()]
        for fmu in fmus.values():
            fmu.close()
        release_pythonfmu(libraries)


def plot(rows, path: Path, title: str, limit_deg: float = 10.0) -> None:
    """alpha and beta against time [deg]; in the closed loop also the pitch fin and zeta_1."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    time = [row[0] for row in rows]
    closed_loop = len(rows[0]) > 1 + len(RECORDED)
    figure, axes = plt.subplots(3 if closed_loop else 2, 1, sharex=True, figsize=(7, 7 if closed_loop else 5))
    for axis, index, name in ((axes[0], 1, "alpha"), (axes[1], 2, "beta")):
        axis.plot(time, [math.degrees(row[index]) for row in rows], label=name)
        axis.axhline(limit_deg, color="k", linestyle="--", linewidth=0.8, label="divergence limit")
        axis.set_ylabel(f"{name} [deg]")
        axis.legend(loc="upper left")
        axis.grid(True)
    if closed_loop:
        fin = 1 + len(RECORDED) + AUTOPILOT_RECORDED.index("fin_pitch")
        zeta = 1 + len(RECORDED) + AUTOPILOT_RECORDED.index("zeta_1")
        axes[2].plot(time, [math.degrees(row[fin]) for row in rows], label="fin_pitch [deg]")
        axes[2].plot(time, [1e3 * row[zeta] for row in rows], label="zeta_1 [mm]")
        axes[2].legend(loc="upper left")
        axes[2].grid(True)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=Path("build"),
                        help="folder with FlexibleVehicle.fmu and ThrustAtmosphere.fmu (build)")
    parser.add_argument("--rigid", action="store_true", help="rigid vehicle (default elastic)")
    parser.add_argument("--stop", type=float, default=10.0, help="stop time [s] (10)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (1e-3)")
    parser.add_argument("--autopilot", action="store_true",
                        help="close the loop with build/Autopilot.fmu (the nominal run of VehicleA_autopilot.ssp)")
    parser.add_argument("--imu-station", type=float, default=5.2, help="gyro station [m from the nose] (5.2)")
    parser.add_argument("--rate-gain", type=float, default=AUTOPILOT_PARAMETERS["rate_gain"],
                        help="autopilot pitch and yaw rate gain [s] (0.1)")
    parser.add_argument("--out", type=Path, default=Path("results") / "fmpy_cosim",
                        help="output path without suffix: writes OUT.csv and OUT.png (default results/fmpy_cosim)")
    args = parser.parse_args(argv)
    n_steps = round(args.stop / args.step) if args.step > 0 else 0
    if not (args.step > 0 and n_steps >= 1 and abs(n_steps * args.step - args.stop) <= 1e-9 * args.stop):
        parser.error(f"--stop {args.stop:g} s must be a whole number (>= 1) of steps --step {args.step:g} s > 0")
    needed = ("FlexibleVehicle.fmu", "ThrustAtmosphere.fmu") + (("Autopilot.fmu",) if args.autopilot else ())
    for name in needed:
        if not (args.build / name).is_file():
            parser.error(f"{args.build / name} not found: run python build.py first")
    autopilot = {**AUTOPILOT_PARAMETERS, "rate_gain": args.rate_gain} if args.autopilot else None
    rows, reason = run(args.build, elastic=not args.rigid, stop_s=args.stop, step_s=args.step,
                       autopilot=autopilot, imu_station_m=args.imu_station)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out.with_suffix(".csv"), "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["time [s]", "alpha [rad]", "beta [rad]", "q [rad/s]", "r [rad/s]", "mach [1]",
                         "dynamic_pressure [Pa]", "altitude [m]"]
                        + (["zeta_1 [m]", "imu_q [rad/s]", "fin_pitch [rad]", "fin_yaw [rad]"] if autopilot else []))
        writer.writerows([[repr(value) for value in row] for row in rows])   # repr: exact floats
    label = ("rigid" if args.rigid else "elastic") + (", closed loop" if args.autopilot else "")
    plot(rows, args.out.with_suffix(".png"), f"Scenario A, {label}, fmpy Gauss-Seidel at {args.step:g} s")
    print(f"{label}: {reason}; wrote {args.out.with_suffix('.csv')} and {args.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
