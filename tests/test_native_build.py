"""build.py's native layer: compiled in front of pythonfmu's library, or a fallback with a notice;
and the layer's choice of interpreter (recorded at build time, then python3 on PATH).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_support import FMI_OK, ROOT, load_build_module
from native_support import (clean_environment, compile_host, extract_fmu, file_uri, library_of,
                            load_lines, run_host)

PYTHONFMU_LIBRARY = (Path(__import__("pythonfmu").__file__).parent / "resources" / "binaries" / "linux64"
                     / "libpythonfmu-export.so")


def test_the_native_layer_is_in_front_of_pythonfmu_and_exports_fmi_only(thrust_atmosphere_fmu, tmp_path):
    with zipfile.ZipFile(thrust_atmosphere_fmu) as archive:
        names = archive.namelist()
        if "resources/linux64/ThrustAtmosphere.pythonfmu" not in names:
            pytest.skip("built without a C compiler")
        inner = archive.read("resources/linux64/ThrustAtmosphere.pythonfmu")
        shim = archive.read("binaries/linux64/ThrustAtmosphere.so")
    assert inner == PYTHONFMU_LIBRARY.read_bytes()
    assert "binaries/win64/ThrustAtmosphere.dll" in names          # win64 stays pythonfmu's
    # binaries/linux64 holds the layer alone: pythonfmu's library cannot be loaded by itself
    assert [n for n in names if n.startswith("binaries/linux64/")] == ["binaries/linux64/ThrustAtmosphere.so"]
    if shutil.which("nm") is None:
        return
    (tmp_path / "shim.so").write_bytes(shim)
    completed = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "shim.so")],
                               capture_output=True, timeout=60)
    exported = sorted(line.split()[-1] for line in completed.stdout.decode().splitlines()
                      if " T " in line)
    assert exported and all(name.startswith("fmi2") for name in exported), exported
    assert len(exported) == 34                  # the FMI 2.0 common + co-simulation functions
    assert b"undefined symbol" not in shim and b"_Py_NoneStruct" not in shim


DLOPEN_SOURCE = r"""
#include <dlfcn.h>
#include <stdio.h>
int main(int argc, char **argv)
{
    int i, failed = 0;
    for (i = 1; i < argc; i++) {
        if (dlopen(argv[i], RTLD_NOW | RTLD_LOCAL) == NULL) { printf("fail %s\n", dlerror()); failed++; }
        else printf("ok %s\n", argv[i]);
    }
    return failed;
}
"""


@pytest.mark.parametrize("name", ["FlexibleVehicle", "ThrustAtmosphere", "Autopilot"])
def test_every_linux64_binary_opens_in_a_native_process_without_python(fmu_provider, name, tmp_path):
    """What a native host (or a checker) does first: dlopen every shared library of
    binaries/linux64 in a process with no libpython; pythonfmu's library, which needs one, is
    not among them."""
    unzipped = extract_fmu(Path(fmu_provider.path(name)), tmp_path / name)
    libraries = sorted(str(p) for p in (unzipped / "binaries" / "linux64").iterdir())
    assert libraries == [str(unzipped / "binaries" / "linux64" / f"{name}.so")]
    source = tmp_path / "dlopen_all.c"
    source.write_text(DLOPEN_SOURCE, encoding="utf-8")
    program = compile_host(tmp_path / "dlopen_all", source, libraries=("-ldl",))
    completed = subprocess.run([str(program), *libraries], capture_output=True, text=True,
                               env=clean_environment(), timeout=120)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    # the library the layer forwards to still needs the layer's Python: it does not open alone
    inner = subprocess.run([str(program), str(unzipped / "resources" / "linux64" / f"{name}.pythonfmu")],
                           capture_output=True, text=True, env=clean_environment(), timeout=120)
    assert inner.returncode == 1 and "undefined symbol" in inner.stdout


def test_without_a_compiler_the_build_keeps_pythonfmus_binary_and_says_so(tmp_path):
    environment = dict(os.environ, CC=str(tmp_path / "no-such-cc"))
    completed = subprocess.run([sys.executable, str(ROOT / "build.py"), "--out", str(tmp_path / "out"),
                                "--only", "ThrustAtmosphere", "--skip-validate"],
                               capture_output=True, text=True, env=environment, cwd=ROOT, timeout=600)
    assert completed.returncode == 0, completed.stderr
    assert "notice: no C compiler" in completed.stdout and "loads only in Python hosts" in completed.stdout
    with zipfile.ZipFile(tmp_path / "out" / "ThrustAtmosphere.fmu") as archive:
        assert archive.read("binaries/linux64/ThrustAtmosphere.so") == PYTHONFMU_LIBRARY.read_bytes()
        assert not any(name.endswith(".pythonfmu") for name in archive.namelist())
    # the GUID records the difference: the same sources with a compiler give another FMU
    build = load_build_module()
    definition = next(d for d in build.FMU_DEFINITIONS if d.name == "ThrustAtmosphere")
    with zipfile.ZipFile(tmp_path / "out" / "ThrustAtmosphere.fmu") as archive:
        text = archive.read("modelDescription.xml").decode()
    if shutil.which("cc"):
        assert build.guid_for(definition) not in text


def _python3_wrapper(bin_dir: Path, *options: str) -> Path:
    r"""``bin_dir/python3``: a shell script that runs this test's interpreter (with ``options``).

    A symlink to a virtual environment's ``python3`` is not that environment any more (Python
    looks for ``pyvenv.cfg`` beside the link, finds none and falls back to the base
    interpreter, which may lack numpy); a script that ``exec``\ s the interpreter is, on any
    machine.
    """
    bin_dir.mkdir(parents=True, exist_ok=True)
    wrapper = bin_dir / "python3"
    quoted = " ".join(["'" + sys.executable.replace("'", "'\\''") + "'", *options])
    wrapper.write_text(f'#!/bin/sh\nexec {quoted} "$@"\n', encoding="utf-8")
    wrapper.chmod(0o755)
    return wrapper


def test_without_the_recorded_interpreter_python3_on_path_is_used(thrust_atmosphere_fmu, tmp_path):
    """A shim whose recorded interpreter is gone: python3 on PATH is tried next (a python3 with
    numpy and scipy first on PATH: runs; one without them (``-S``: no site-packages): a clear
    NULL naming both candidates). Both python3 are this test's interpreter behind a wrapper
    script, so the test does not depend on the machine's other Pythons."""
    unzipped = extract_fmu(Path(thrust_atmosphere_fmu), tmp_path / "fmu")
    library = library_of(unzipped, "ThrustAtmosphere")
    compile_host(library, ROOT / "native" / "fmi2_python_shim.c",
                 libraries=("-ldl", "-lpthread"),
                 extra_flags=("-shared", "-fPIC", "-fvisibility=hidden", "-Wno-format-truncation",
                              '-DSHIM_BUILD_PYTHON="/nonexistent/recorded/python3"'))
    host = compile_host(tmp_path / "fmi2_host")
    plan = load_lines(0, library, file_uri(unzipped / "resources"), "air") + [
        "setup 0 0", "enter 0", "exit 0", "step 0 0 0.1", "free 0"]

    bin_dir = tmp_path / "bin"
    _python3_wrapper(bin_dir)
    found = run_host(host, plan, tmp_path / "found",
                     environment=clean_environment(PATH=f"{bin_dir}:/usr/bin:/bin"))
    assert found.returncode == 0, found.describe()
    assert found.instantiated[0] and found.status("step", 0) == FMI_OK
    started = [m for _, _, _, m in found.logs if m.startswith("started Python")]
    assert started == [f"started Python {sys.version.split()[0]} at {bin_dir}/python3 (python3 on PATH)"]

    bare_dir = tmp_path / "bare"
    _python3_wrapper(bare_dir, "-S", "-s")       # no site-packages: neither numpy nor scipy
    missing = run_host(host, plan[:4], tmp_path / "missing",
                       environment=clean_environment(PATH=f"{bare_dir}:/usr/bin:/bin"))
    assert missing.returncode == 0 and missing.instantiated[0] is False, missing.describe()
    (_, status, category, message), = missing.logs
    assert category == "logStatusError"
    assert "FLEXVEHICLE_PYTHON is not set" in message
    assert "/nonexistent/recorded/python3 (recorded at build time) cannot be run" in message
    assert f"{bare_dir}/python3 (python3 on PATH) is Python 3." in message and "numpy (" in message
