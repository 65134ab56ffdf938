"""Scenario A through ``flexcosim run`` with the standalone FMUs (C runtime) against the pythonfmu
FMUs: rigid and elastic, and the closed loop with the autopilot, every recorded output agrees to
1e-10 relative (to the largest magnitude of its column: pointwise relative errors are meaningless
at the zero crossings), and the elastic vehicle diverges at the same time, 4.307 s (SPEC section
6). Measured here: the rigid run bit for bit, the elastic one within 3e-13.

The Python FMUs are the slow part (they are what the standalone ones replace): both runs of
each system go through one subprocess per kind (the Python FMUs' rigid run to 5 s, past the
burn-out: :data:`PYTHON_RIGID_STOP_S`), except the Python FMUs' elastic scenario A run,
which is ``flexcosim run SSP --elastic`` with the same settings (the system's 1 ms step and 10 s
stop, 0.01 s recording, 10 deg limit): the session's shared run (tests/shared_results.py) that
test_example_fmpy.py and test_native_host.py read, its CSV exact (``repr`` of every float); and
the closed loop's Python side, run "nominal" of the shared closed-loop run (``--stop 1``, the same
defaults) that test_example_fmpy.py, test_cosim_closed_loop.py and test_native_host.py read.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from fmu_support import run_snippet
from shared_results import closed_loop_run, flexcosim_run

RUNS = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    results = {}
    with read_system(ARGS["ssp"]) as system:
        for name in ARGS["runs"]:
            run = run_system(system, name, stop_s=ARGS["stop"], step_s=1e-3, output_interval_s=0.01)
            results[name] = {"reason": run.reason, "end": float(run.table["time"][-1]),
                             "columns": {c: run.table[c].tolist() for c in run.table.dtype.names}}
    emit(results)
"""
RELATIVE = 1e-10


def runs(ssp, names, stop_s):
    return run_snippet(textwrap.dedent(RUNS), {"ssp": str(ssp), "runs": list(names), "stop": stop_s}, timeout=900)


def assert_same(python: dict, standalone: dict) -> float:
    """Every column equal to RELATIVE of its largest magnitude; returns the largest such error."""
    assert python["columns"].keys() == standalone["columns"].keys()
    worst = 0.0
    for name, values in python["columns"].items():
        x, y = np.asarray(values, float), np.asarray(standalone["columns"][name], float)
        assert x.shape == y.shape, name
        scale = np.max(np.abs(x)) if np.any(x) else 1.0
        error = float(np.max(np.abs(x - y)) / scale) if x.size else 0.0
        assert error <= RELATIVE, f"{name}: {error:.3g} relative"
        worst = max(worst, error)
    return worst


def shared_run(completed, out, name: str) -> dict:
    """Run ``name`` of a shared ``flexcosim run`` (tests/shared_results.py) as :func:`runs` gives it:
    the same run_system call when the command has the settings :data:`RUNS` uses (see the module
    docstring), its CSV exact (``repr`` of every float)."""
    import json

    from flexvehicle.results import read_csv

    assert completed.returncode == 0, completed.stderr
    table, _ = read_csv(out / f"{name}.csv")
    summary = json.loads((out / "summary.json").read_text())
    settings = summary["settings"][name]
    assert (settings["step_s"], settings["output_interval_s"], settings["algorithm"]) == (1e-3, 0.01, "gauss-seidel")
    return {"reason": summary["runs"][name]["reason"], "end": float(table["time"][-1]),
            "columns": {c: table[c].tolist() for c in table.dtype.names}}


def shared_elastic(fmu_provider, shared_results) -> dict:
    """The Python FMUs' elastic run of scenario A: the shared ``flexcosim run SSP --elastic``."""
    return shared_run(*flexcosim_run(shared_results, fmu_provider.ssp_path(), "--elastic"), "elastic")


#: The Python FMUs' rigid run stops here, 1 s past the motor's burn-out at 4.0 s (as
#: tests/test_runtime_vehicle.py's rigid run): the same code paths as the whole 10 s (burn,
#: burn-out, coast), at half the cost of the test's slowest part; the standalone one flies the
#: 10 s (the rigid vehicle stays bounded, SPEC section 6: tests/test_simulate.py checks it).
PYTHON_RIGID_STOP_S = 5.0


def first_rows(run: dict, end_s: float) -> dict:
    """``run`` up to ``end_s`` (its rows at t <= end_s)."""
    count = int(np.searchsorted(np.asarray(run["columns"]["time"]), end_s + 1e-9))
    return {"reason": run["reason"], "end": run["columns"]["time"][count - 1],
            "columns": {name: values[:count] for name, values in run["columns"].items()}}


def test_scenario_a_rigid_and_elastic_agree_with_the_python_fmus(fmu_provider, standalone_provider, shared_results):
    standalone = runs(standalone_provider.ssp_path(), ("rigid", "elastic"), 10.0)
    python = runs(fmu_provider.ssp_path(), ("rigid",), PYTHON_RIGID_STOP_S)
    python["elastic"] = shared_elastic(fmu_provider, shared_results)
    assert_same(python["rigid"], first_rows(standalone["rigid"], PYTHON_RIGID_STOP_S))
    assert python["rigid"]["end"] == PYTHON_RIGID_STOP_S and standalone["rigid"]["end"] == 10.0
    assert python["rigid"]["reason"] == "reached the end time 5 s"
    assert standalone["rigid"]["reason"] == "reached the end time 10 s"
    assert_same(python["elastic"], standalone["elastic"])
    assert standalone["elastic"]["reason"] == python["elastic"]["reason"]
    assert python["elastic"]["end"] == pytest.approx(4.307, abs=1e-9)
    assert standalone["elastic"]["end"] == pytest.approx(4.307, abs=1e-9)      # the divergence


def test_closed_loop_agrees_with_the_python_fmus(fmu_provider, standalone_provider, shared_results):
    standalone = runs(standalone_provider.ssp_path("VehicleA_autopilot"), ("nominal",), 1.0)
    # the Python FMUs' side: run "nominal" of the session's shared closed-loop flexcosim run (1 s)
    python = {"nominal": shared_run(*closed_loop_run(shared_results, fmu_provider.ssp_path("VehicleA_autopilot")),
                                    "nominal")}
    assert_same(python["nominal"], standalone["nominal"])
    assert standalone["nominal"]["end"] == python["nominal"]["end"]
