"""build/VehicleA.ssp in libcosim's C library (libcosimc) called from a C program, as the OSP
``cosim`` tool runs it: no Python in the host process until the native layer starts one.

The C program is native/cosim_run.c, linked against the libcosimc that libcosimpy ships, run
with a clean environment (PATH=/usr/bin:/bin). Its result must equal, to the last bit, what
the same libcosim computes inside a Python process through libcosimpy (the same algorithm on
the same FMUs), and agree with flexcosim's Jacobi run as libcosimpy does (tests/test_cosim_libcosim.py).
"""

from __future__ import annotations

import importlib.util
import textwrap
from pathlib import Path

import pytest

from fmu_support import ROOT, edited_ssp_dir, has_native_layer, run_snippet
from native_support import clean_environment, compile_host
from test_cosim_libcosim import INPUT_DEPENDENT, OUTPUTS, STOP_S, shared_runs


def libcosimc_library() -> Path:
    spec = importlib.util.find_spec("libcosimpy")
    if spec is None or spec.origin is None:
        pytest.skip("libcosimpy is not installed")
    library = Path(spec.origin).parent / "libcosimc" / "libcosimc.so"
    if not library.is_file():
        pytest.skip(f"libcosimpy ships no libcosimc.so at {library}")
    return library


def test_libcosimc_from_a_c_program_runs_the_ssp(fmu_provider, tmp_path, shared_results):
    import subprocess

    ssp = fmu_provider.ssp_path()
    if not has_native_layer(fmu_provider.path("FlexibleVehicle")):
        pytest.skip("the FMUs carry pythonfmu's own binary (built without a C compiler)")
    library = libcosimc_library()
    program = compile_host(tmp_path / "cosim_run", ROOT / "native" / "cosim_run.c",
                           libraries=(str(library), f"-Wl,-rpath,{library.parent}"))
    completed = subprocess.run([str(program), str(ssp), str(STOP_S), "0.001", "FlexibleVehicle", *OUTPUTS],
                               capture_output=True, text=True, env=clean_environment(), timeout=600,
                               cwd=tmp_path)
    assert completed.returncode == 0, (completed.stdout, completed.stderr)
    lines = completed.stdout.splitlines()
    assert sorted(line.split()[1] for line in lines if line.startswith("component ")) == \
        ["FlexibleVehicle", "ThrustAtmosphere"]
    native = {line.split()[1]: float(line.split()[2]) for line in lines if line.startswith("value ")}

    # libcosim in Python and flexcosim on the same system: the runs test_cosim_libcosim.py
    # compares ("as built"), computed once per session (tests/shared_results.py)
    in_python, flexcosim = shared_runs(shared_results, ssp)
    assert native == in_python["values"]                       # bit for bit
    for name in OUTPUTS:     # as in test_cosim_libcosim (which says why the two differ)
        if name in INPUT_DEPENDENT:
            assert abs(native[name] / flexcosim["jacobi"][name] - 1.0) < 1e-6, name
        else:
            assert native[name] == pytest.approx(flexcosim["jacobi"][name], rel=1e-10, abs=1e-15), name
    assert native["zeta_1"] != 0.0 and 999.0 < native["altitude"] < 1000.0


# ----------------------------------------------------------------------------- issue 22, 4.7
BAD_PARAMETER = """
    import os, sys, tempfile
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log = tempfile.TemporaryFile()
    sys.stdout.flush()
    saved = os.dup(1), os.dup(2)
    os.dup2(log.fileno(), 1)              # libcosim logs to the standard output
    os.dup2(log.fileno(), 2)
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ARGS["ssp"], step_size=int(1e6))
    ok = execution.simulate_until(target_time=int(0.01 * 1e9))
    os.dup2(saved[0], 1)
    os.dup2(saved[1], 2)
    log.seek(0)
    emit({"ok": ok, "log": log.read().decode("utf-8", "replace")})
"""


@pytest.mark.parametrize("ssp_name", ["VehicleA.ssp", "VehicleA_standalone.ssp"])
def test_an_invalid_parameter_is_an_error_in_libcosim_not_an_abort(fmu_provider, standalone_provider, tmp_path,
                                                                   ssp_name):
    """libcosim 0.11.2 aborts the process on an fmi2Error of any call before the first doStep
    (its initialization tasks do not catch); the FMUs report such an error as a warning there
    and fail the first doStep, which libcosim reports: simulate_until returns False."""
    pytest.importorskip("libcosimpy")
    ssp = fmu_provider.ssp_path() if ssp_name == "VehicleA.ssp" else standalone_provider.ssp_path()
    if ssp_name == "VehicleA.ssp" and not has_native_layer(fmu_provider.path("FlexibleVehicle")):
        pytest.skip("the FMUs carry pythonfmu's own binary (built without a C compiler)")
    old = 'name="stiffness_scale" description="factor on EI and GJ"><ssv:Real value="1.0"'
    system = edited_ssp_dir(ssp, tmp_path / "system", {"VehicleA_elastic.ssv": [(old, old.replace("1.0", "-1.0"))]})
    result = run_snippet(textwrap.dedent(BAD_PARAMETER), {"ssp": str(system)}, timeout=300)  # exit 0: no abort
    assert result["ok"] is False, result
    refusals = [line for line in result["log"].splitlines() if "DoStep refused" in line]
    assert any("stiffness_scale = -1.0" in line for line in refusals), result["log"]   # the first doStep names it


@pytest.mark.parametrize("defer", ["1", None])
@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_deferred_errors_from_a_c_host(fmu_provider, standalone_provider, tmp_path, kind, defer):
    """The same deferral in a plain C host, forced by FLEXVEHICLE_DEFER_ERRORS=1: the invalid
    parameter makes fmi2ExitInitializationMode fmi2Warning and the first doStep fmi2Error naming
    it. Without libcosim and without the variable nothing changes: fmi2Error at once."""
    import zipfile

    from native_support import clean_environment, library_of, run_host
    from test_native_host import vehicle_lines

    fmu = fmu_provider.path("FlexibleVehicle") if kind == "python" else standalone_provider.path("FlexibleVehicle")
    if kind == "python" and not has_native_layer(fmu):
        pytest.skip("the FMUs carry pythonfmu's own binary (built without a C compiler)")
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    host = compile_host(tmp_path / "fmi2_host")
    plan = vehicle_lines(0, unzipped, "deferred", {"stiffness_scale": -1.0})
    plan += ["step 0 0 0.001", "step 0 0 0.001", "free 0"]
    environment = clean_environment(**({"FLEXVEHICLE_DEFER_ERRORS": defer} if defer else {}))
    run = run_host(host, plan, tmp_path / "run", environment=environment)
    assert run.returncode == 0, run.describe()
    steps = [status for name, _, status in run.calls if name == "step"]
    exit_status = run.status("exit")
    errors = [message for _, status, _, message in run.logs if status == 3]
    if defer:
        assert exit_status == 1 and steps == [3, 3], run.describe()
        assert any("DoStep refused" in m and "stiffness_scale = -1.0" in m for m in errors), errors
        warnings = [message for _, status, _, message in run.logs if status == 1]
        assert any("stiffness_scale = -1.0" in m and "libcosim" in m for m in warnings), warnings
    else:
        assert exit_status == 3 and steps == [3, 3], run.describe()
        assert not any("libcosim" in m for _, _, _, m in run.logs), run.logs


@pytest.mark.parametrize("defer", ["1", None])
def test_the_layers_own_refusals_are_deferred_too(fmu_provider, tmp_path, defer):
    """A call the native layer refuses itself (a string that is not UTF-8) before the first doStep."""
    from native_support import clean_environment, extract_fmu, run_host
    from test_native_host import references, vehicle_lines

    unzipped = extract_fmu(fmu_provider.path("FlexibleVehicle"), tmp_path / "fmu")
    host = compile_host(tmp_path / "fmi2_host")
    plan = vehicle_lines(0, unzipped, "refused") + [f"sets 0 {references(unzipped)['vehicle_file']} ff",
                                                     "step 0 0 0.001", "free 0"]
    environment = clean_environment(**({"FLEXVEHICLE_DEFER_ERRORS": defer} if defer else {}))
    run = run_host(host, plan, tmp_path / "run", environment=environment)
    assert run.returncode == 0, run.describe()
    assert (run.status("sets"), run.status("step")) == ((1, 3) if defer else (3, 0)), run.describe()
