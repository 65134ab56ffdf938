"""Expensive results that tests in several files read, computed once per test session.

With pytest-xdist (``-n auto --dist loadfile``) a session-scoped fixture runs once per worker, so
a result two files need would be computed once in each worker that runs one of them. A
:class:`SharedResults` keeps each result in a folder of its own under the session's temporary
folder, which all workers of the session share, and computes it under an exclusive file lock
(``fcntl.flock``): the first worker to ask computes it, a worker asking at the same time waits
for it, later ones read it. A result that failed is not kept (the next test to ask computes it
again and fails with its own message).

The key of a result names everything it depends on (the command line, and the hash of the
input files that may differ between workers), so two tests share a result only when they would
have computed the same thing.

:func:`flexcosim_run` is the shared ``flexcosim run`` of a system (scenario A through the Python
FMUs takes 10 s of CPU or more).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path


class SharedResults:
    """Folders of results, one per key, each computed once by whichever process asks first."""

    def __init__(self, root: Path):
        self.root = Path(root)

    @contextlib.contextmanager
    def _locked(self, name: str):
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / f"{name}.lock", "w") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def folder(self, key: str, compute) -> Path:
        """The folder of ``key``, made by ``compute(folder)`` the first time it is asked for.

        ``compute`` writes its results into the (new, empty) folder it is given; if it raises,
        nothing is kept and the exception propagates.
        """
        name = hashlib.sha256(key.encode("utf-8")).hexdigest()[:24]
        done = self.root / name
        with self._locked(name):
            if not done.is_dir():
                partial = self.root / f".{name}.partial-{os.getpid()}"
                shutil.rmtree(partial, ignore_errors=True)
                partial.mkdir(parents=True)
                try:
                    compute(partial)
                except BaseException:
                    shutil.rmtree(partial, ignore_errors=True)
                    raise
                (partial / "key.txt").write_text(key, encoding="utf-8")
                partial.rename(done)
        return done


def file_hash(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def flexcosim_run(shared: SharedResults, system, *arguments: str, timeout: float = 900):
    """``python -m flexcosim.cli run SYSTEM ARGUMENTS --out OUT``, once per session for the same
    system file (by hash) and arguments; returns ``(completed, out)``: the CompletedProcess
    (return code, stdout, stderr) and the output folder. Both are shared: read, never write."""
    command = ["run", "SYSTEM", *map(str, arguments)]
    key = json.dumps({"flexcosim": command, "system": file_hash(system)})

    def compute(folder: Path) -> None:
        completed = subprocess.run([sys.executable, "-m", "flexcosim.cli", "run", str(system), *map(str, arguments),
                                    "--out", str(folder / "out")], capture_output=True, text=True,
                                   cwd=folder, timeout=timeout)
        (folder / "completed.json").write_text(json.dumps(
            {"returncode": completed.returncode, "stdout": completed.stdout, "stderr": completed.stderr}))

    folder = shared.folder(key, compute)
    record = json.loads((folder / "completed.json").read_text())
    completed = subprocess.CompletedProcess(["flexcosim", *command], record["returncode"], record["stdout"],
                                            record["stderr"])
    return completed, folder / "out"


#: The one ``flexcosim run`` of build/VehicleA_autopilot.ssp that test_example_fmpy.py (both
#: runs, against the example), test_cosim_closed_loop.py (the bending-growth report) and
#: test_native_host.py (run "nominal", first 0.5 s, against the C host) read.
CLOSED_LOOP_ARGUMENTS = ("--run", "nominal", "--run", "forward_gyro", "--stop", "1", "--json")


def closed_loop_run(shared: SharedResults, system, timeout: float = 900):
    """``flexcosim run SYSTEM --run nominal --run forward_gyro --stop 1 --json`` of the closed-loop
    system, once per session (:func:`flexcosim_run`); returns ``(completed, out)``."""
    return flexcosim_run(shared, system, *CLOSED_LOOP_ARGUMENTS, timeout=timeout)


def snippet_result(shared: SharedResults, code: str, args: dict, files: tuple[str, ...] = ("ssp",),
                   timeout: float = 300):
    """``fmu_support.run_snippet(code, args)``, once per session for the same code and arguments.

    ``files`` names the arguments that are paths of input files (the workers' copies differ in
    path, not in content): the key holds their hash instead of the path, so two workers with the
    same bytes share the result. Returns what the snippet emitted (JSON: floats exact); a snippet
    that fails is not kept (the caller gets its AssertionError). Read, never write."""
    from fmu_support import run_snippet

    keyed = {name: (f"file sha256 {file_hash(value)}" if name in files else value) for name, value in args.items()}
    key = json.dumps({"snippet": code, "args": keyed}, sort_keys=True)

    def compute(folder: Path) -> None:
        (folder / "result.json").write_text(json.dumps(run_snippet(code, args, timeout=timeout)))

    return json.loads((shared.folder(key, compute) / "result.json").read_text())


# Models built once per process (not per session: a model does not pickle cheaply), for the
# files that one worker runs.
@functools.lru_cache(maxsize=None)
def _vehicle_a_model(options):
    from flexvehicle.dynamics import build_model
    from flexvehicle.vehicle import vehicle_a

    return build_model(vehicle_a(), None, options)


def scenario_model(scenario=None, options=None):
    """The model ``simulate(scenario, options)`` builds for itself (flexvehicle.simulate.scenario_model
    of the scenario's effective options), built once per process for equal options: pass it as
    ``simulate(..., model=...)`` to skip a modal analysis (0.2-0.6 s of CPU at 200 elements) that an
    earlier run of the same file already made. Only for the embedded vehicle A without an
    aerodynamic model file (what the cache key covers); the model is not changed by a run."""
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, scenario_options

    scenario = (scenario or scenario_a()).validated()
    if scenario.vehicle_file or scenario.aero_model_file:
        raise ValueError("scenario_model caches vehicle A without an aerodynamic model file only")
    return _vehicle_a_model(scenario_options(scenario, options or ModelOptions()))


@functools.lru_cache(maxsize=1)
def scenario_a_variable_model():
    """``variable_mass_model(scenario_a(), ModelOptions())`` (flexvehicle.simulate: the default
    burned fractions), the VariableMassModel ``simulate(scenario_a(), variable_mass=True)`` builds,
    built once per process (five 200-element modal analyses) for test_fmu_variable_mass.py and
    test_runtime_variable_mass.py; pass it as ``variable_model=``."""
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, variable_mass_model

    return variable_mass_model(scenario_a(), ModelOptions(), None)
