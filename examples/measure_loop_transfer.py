"""Measure the loop transfer of the closed loop through the FMUs and plot it over the computed one.

A multisine (1 to 40 Hz, 1 Hz apart, 0.05 deg per tone, Schroeder phases) is written to the
Autopilot's ``fin_pitch_injection`` input at every communication point of a flexcosim run of
``build/VehicleA_autopilot.ssp`` (gyro at 1 m, K = 0.05 s, thrust about the drag, alpha0 = 0); the
loop transfer ``L = -C / (C + D)`` over the second period is plotted over the linear analysis
(:class:`flexvehicle.stability.servo.ServoLoop`, pitch and yaw loops closed as in the FMU) at the
run's mean flight condition. Needs ``python build.py``. Usage::

    python examples/measure_loop_transfer.py [OUT.png]
"""

import math
import sys

import numpy as np

from flexcosim.runner import run_system
from flexcosim.ssp import read_system
from flexvehicle import autopilot, loop_measurement
from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.plots import new_figure, save_figure
from flexvehicle.stability import analysis_options, servo
from flexvehicle.stability.operating_point import OperatingPoint

frequencies = np.arange(1.0, 41.0)
injection = loop_measurement.multisine(frequencies, math.radians(0.05))
overrides = {"FlexibleVehicle.imu_station": 1.0, "Autopilot.rate_gain": 0.05, "Autopilot.roll_gain": 0.0,
             "FlexibleVehicle.alpha0": 0.0, "FlexibleVehicle.beta0": 0.0, "ThrustAtmosphere.thrust_scale": 0.27}
with read_system("build/VehicleA_autopilot.ssp") as system:
    run = run_system(system, None, stop_s=2.0, step_s=1e-3, output_interval_s=1e-3, overrides=overrides,
                     signals={"Autopilot.fin_pitch_injection": injection}, alpha_limit_deg=None,
                     record=["Autopilot.fin_pitch_command", "FlexibleVehicle.mach", "FlexibleVehicle.dynamic_pressure",
                             "FlexibleVehicle.altitude", "ThrustAtmosphere.thrust"])
table = run.table
t = table["time"]
measured = loop_measurement.estimate_loop_transfer(t, table["fin_pitch_command"], injection(t - 1e-3),
                                                   frequencies, 1.0, 1.0)
window = t >= 1.0
point = OperatingPoint(*(float(table[name][window].mean()) for name in ("mach", "dynamic_pressure", "thrust",
                                                                         "altitude")))
model = build_model(None, None, analysis_options(ModelOptions(), point.thrust_n))
loop = servo.ServoLoop(servo.vehicle_plant(model, point, 1.0), autopilot.AutopilotParameters(rate_gain_s=0.05),
                       "pitch-yaw")
fine = np.linspace(0.8, 42.0, 2000)
computed = loop.loop_response(fine, 0.05)
at = loop.loop_response(frequencies, 0.05)
gain_error = 20 * np.log10(np.abs(measured) / np.abs(at))
phase_error = np.degrees(np.angle(measured / at))
print(f"{point}\nlargest differences 1-40 Hz: {np.max(np.abs(gain_error)):.3f} dB, {np.max(np.abs(phase_error)):.2f} deg")
fig, axes = new_figure(2, 1, width_in=8.0, height_in=6.5, sharex=True)
top, bottom = axes[0, 0], axes[1, 0]
top.plot(fine, 20 * np.log10(np.abs(computed)), color="C0", label="computed (linear analysis, pitch + yaw loops)")
top.plot(frequencies, 20 * np.log10(np.abs(measured)), "o", color="C3", markersize=4,
         label="measured through the FMUs (multisine)")
top.axhline(0.0, color="0.3", linewidth=0.8)
top.set_ylabel("|L| [dB]")
top.set_title(f"Loop transfer at the pitch actuator input, gyro at 1 m, K = 0.05 s, Mach {point.mach:.3f}\n"
              f"largest difference {np.max(np.abs(gain_error)):.2f} dB, {np.max(np.abs(phase_error)):.2f} deg",
              fontsize=10)
top.legend(fontsize=8)
bottom.plot(fine, np.degrees(np.unwrap(np.angle(computed))), color="C0")
bottom.plot(frequencies, np.degrees(np.unwrap(np.angle(measured))), "o", color="C3", markersize=4)
bottom.set_ylabel("phase of L [deg]")
bottom.set_xlabel("frequency [Hz]")
save_figure(fig, sys.argv[1] if len(sys.argv) > 1 else "loop_transfer_measured.png")
