"""Scenario A's elastic vehicle through the FMUs with the rate loop alone and with the outer
attitude loop (gain schedule over dynamic pressure); gyro at 2.5 m, K = 0.05 s. Prints the
largest |alpha| and plots alpha against time. Needs ``python build.py``. Usage::

    python examples/outer_loop_scenario_a.py [OUT.png]
"""

import sys

import numpy as np

from flexcosim.runner import run_system
from flexcosim.ssp import read_system
from flexvehicle.plots import new_figure, save_figure

SCHEDULE = {"Autopilot.schedule_pressure_1": 4e5, "Autopilot.schedule_pressure_2": 6e5,
            "Autopilot.schedule_pressure_3": 8e5, "Autopilot.schedule_pressure_4": 1e6,
            "Autopilot.attitude_gain_1": 0.5, "Autopilot.attitude_gain_2": 1.0,
            "Autopilot.attitude_gain_3": 2.0, "Autopilot.attitude_gain_4": 3.0}
BASE = {"FlexibleVehicle.imu_station": 2.5, "Autopilot.rate_gain": 0.05, "Autopilot.roll_gain": 0.0}
record = ["FlexibleVehicle." + name for name in ("alpha", "beta", "mach", "zeta_1")] + ["Autopilot.fin_pitch"]
fig, axes = new_figure(2, 1, width_in=8.0, height_in=6.0, sharex=True)
with read_system("build/VehicleA_autopilot.ssp") as system:
    for label, overrides, color in (("rate loop alone", BASE, "C3"),
                                    ("with the outer attitude loop", {**BASE, **SCHEDULE}, "C0")):
        # the schedule's dynamic pressure from the vehicle, copied at every communication point
        run = run_system(system, None, stop_s=10.0, step_s=1e-3, output_interval_s=0.01, overrides=overrides,
                         record=record, alpha_limit_deg=30.0,
                         signals={"Autopilot.dynamic_pressure": "FlexibleVehicle.dynamic_pressure"})
        table = run.table
        alpha = np.degrees(table["alpha"])
        print(f"{label}: {run.reason}; max |alpha| {np.max(np.abs(alpha)):.2f} deg, max |beta| "
              f"{np.degrees(np.max(np.abs(table['beta']))):.2f} deg, max |fin_pitch| "
              f"{np.degrees(np.max(np.abs(table['fin_pitch']))):.2f} deg")
        axes[0, 0].plot(table["time"], alpha, color=color, label=label)
        axes[1, 0].plot(table["time"], table["mach"], color=color)
axes[0, 0].set_ylabel("alpha [deg]")
axes[0, 0].set_title("Scenario A, elastic vehicle through the FMUs, gyro at 2.5 m, K = 0.05 s", fontsize=10)
axes[0, 0].legend(fontsize=8)
axes[1, 0].axhline(3.49, color="0.4", linestyle=":", linewidth=0.8)
axes[1, 0].set_ylabel("Mach (open loop unstable above 3.49)")
axes[1, 0].set_xlabel("time [s]")
save_figure(fig, sys.argv[1] if len(sys.argv) > 1 else "outer_loop_scenario_a.png")
