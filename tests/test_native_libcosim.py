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

from fmu_support import ROOT, has_native_layer, run_snippet
from native_support import clean_environment, compile_host
from test_cosim_libcosim import FLEXCOSIM, INPUT_DEPENDENT, LIBCOSIM, OUTPUTS, STOP_S


def libcosimc_library() -> Path:
    spec = importlib.util.find_spec("libcosimpy")
    if spec is None or spec.origin is None:
        pytest.skip("libcosimpy is not installed")
    library = Path(spec.origin).parent / "libcosimc" / "libcosimc.so"
    if not library.is_file():
        pytest.skip(f"libcosimpy ships no libcosimc.so at {library}")
    return library


def test_libcosimc_from_a_c_program_runs_the_ssp(fmu_provider, tmp_path):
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

    in_python = run_snippet(textwrap.dedent(LIBCOSIM), {"ssp": str(ssp), "stop": STOP_S, "outputs": OUTPUTS},
                            timeout=300)
    flexcosim = run_snippet(textwrap.dedent(FLEXCOSIM), {"ssp": str(ssp), "stop": STOP_S, "outputs": OUTPUTS},
                            timeout=300)
    assert native == in_python["values"]                       # bit for bit
    for name in OUTPUTS:     # as in test_cosim_libcosim (which says why the two differ)
        if name in INPUT_DEPENDENT:
            assert abs(native[name] / flexcosim["jacobi"][name] - 1.0) < 1e-6, name
        else:
            assert native[name] == pytest.approx(flexcosim["jacobi"][name], rel=1e-10, abs=1e-15), name
    assert native["zeta_1"] != 0.0 and 999.0 < native["altitude"] < 1000.0
