"""Memory of instantiate/free cycles of the Python FMUs (issue 22, 4.6), from a plain C host.

pythonfmu 0.7.0's ``findClass`` executes the slave module's source again at every
fmi2Instantiate; each run built a new slave class that pythonfmu never releases (the list it
makes of the class's ``__mro__`` keeps it): 33 kB per cycle for ThrustAtmosphere, 47 kB for
FlexibleVehicle. ``fmu/fmi_guard.py`` (``SlaveClassMeta``) hands back the class the import made.
The host (native/fmi2_host.c) gives the allocator's free memory back (``malloc_trim``) before it
reads the resident size, so what is measured is memory still in use. Bounds are generous (8 kB
per cycle, measured after the fix: 0-1.3 kB) and need no timing. Later, with more variables
(misalignment, load station and loads), FlexibleVehicle grew 9-30 kB per cycle again: every
instance was a reference cycle through its variables' accessors, freed only by a full run of
the cyclic collector; ``GuardedSlave.register_variable`` binds the accessors weakly (measured
then: 2.3-3.2 kB per cycle, the same as ThrustAtmosphere, Autopilot and Wind, 1.8-3.3 kB).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from fmu_support import run_snippet
from native_support import compile_host, extract_fmu, file_uri, library_of, load_lines, run_host

BOUND_KB_PER_CYCLE = 8.0


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("native-memory")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return compile_host(work / "fmi2_host")


def growth_kb(host: Path, unzipped: Path, identifier: str, work_dir: Path, warm: int, measured: int,
              mode: str) -> tuple[int, list[int]]:
    """Resident growth (kB, after malloc_trim) over ``measured`` cycles that follow ``warm`` ones."""
    plan = load_lines(0, library_of(unzipped, identifier), file_uri(unzipped / "resources"), "first")
    plan += ["free 0", "quiet 0",
             f"cycles 0 {warm} {mode}", "trim 0", "rss 0",
             f"cycles 0 {measured} {mode}", "trim 0", "rss 0"]
    run = run_host(host, plan, work_dir)
    assert run.returncode == 0, run.describe()
    assert [line for line in run.stdout.splitlines() if line.startswith("cycles ")] == ["cycles 0 0"] * 2, \
        run.describe()
    rss = [int(line.split()[1]) for line in run.stdout.splitlines() if line.startswith("rss_kb ")]
    return rss[1] - rss[0], rss


def test_thrust_atmosphere_cycles_do_not_grow_the_process(host, fmu_provider, work):
    unzipped = extract_fmu(fmu_provider.path("ThrustAtmosphere"), work / "ThrustAtmosphere")
    measured = 150                                    # whole lifecycles: instantiate .. doStep .. free
    grown, rss = growth_kb(host, unzipped, "ThrustAtmosphere", work / "ta", 20, measured, "run")
    assert grown < BOUND_KB_PER_CYCLE * measured, (grown, rss)     # it grew 33 kB per cycle


def test_flexible_vehicle_cycles_do_not_grow_the_process(host, fmu_provider, work):
    unzipped = extract_fmu(fmu_provider.path("FlexibleVehicle"), work / "FlexibleVehicle")
    measured = 30                                     # instantiate/free (its initialization takes ~1 s)
    grown, rss = growth_kb(host, unzipped, "FlexibleVehicle", work / "fv", 15, measured, "")
    assert grown < BOUND_KB_PER_CYCLE * measured, (grown, rss)     # it grew 47 kB per cycle


FIND_CLASS = """
    import sys
    resources = ARGS["resources"]
    sys.path.insert(0, resources)
    module_name = open(resources + "/slavemodule.txt").read().split()[0]
    module = __import__(module_name)
    source = open(resources + "/" + module_name + ".py").read()
    code = compile(source, module_name, "exec")
    counts, same, classes = [], [], []
    for _ in range(3):              # what pythonfmu 0.7.0's findClass does at every fmi2Instantiate
        scratch = {}
        counts.append(sys.getrefcount(module.__dict__))
        exec(code, module.__dict__, scratch)
        found = {k: v for k, v in scratch.items() if isinstance(v, type)}
        classes.append(sorted(found))
        same.append(all(v is getattr(module, k) for k, v in found.items()))
    del scratch, found              # findClass releases its locals (functions defined there hold the namespace)
    counts.append(sys.getrefcount(module.__dict__))
    emit({"counts": counts, "same": same, "classes": classes, "name": module_name})
"""


@pytest.mark.parametrize("name, slave", [("ThrustAtmosphere", "ThrustAtmosphere"),
                                         ("FlexibleVehicle", "FlexibleVehicle")])
def test_the_module_run_again_gives_the_same_class_and_holds_its_namespace(fmu_provider, work, name, slave):
    """The second run hands back the imported class, leaves only it among the classes of its
    locals, and adds one reference to the module's namespace per run: the one findClass
    releases (it took none), so the namespace is never freed under the module."""
    unzipped = extract_fmu(fmu_provider.path(name), work / name)
    result = run_snippet(textwrap.dedent(FIND_CLASS), {"resources": str(unzipped / "resources")})
    assert result["same"] == [True, True, True], result
    assert result["classes"] == [[slave]] * 3, result
    counts = result["counts"]
    assert [b - a for a, b in zip(counts, counts[1:])] == [1, 1, 1], result



SLAVES = {"thrustatmosphere_fmu": "ThrustAtmosphere", "flexiblevehicle_fmu": "FlexibleVehicle",
          "autopilot_fmu": "Autopilot", "wind_fmu": "Wind"}

REFCOUNT_FREED = """
    import gc, importlib, sys, weakref
    sys.path.insert(0, ARGS["fmu_dir"])
    freed = {}
    for module_name, slave in ARGS["slaves"].items():
        slave_class = getattr(importlib.import_module(module_name), slave)
        gc.collect()
        gc.disable()                # only reference counting may free the instances
        for lifecycle in ("instantiate", "run"):
            instance = slave_class(instance_name="cycle", resources=None)
            if lifecycle == "run":
                instance.setup_experiment(0.0)
                instance.enter_initialization_mode()
                instance.exit_initialization_mode()
                instance.do_step(0.0, 0.001)
                instance.get_real([r for r, v in instance.vars.items() if type(v).__name__ == "Real"])
                instance.terminate()
            reference = weakref.ref(instance)
            gc.collect()            # cycles made before the drop (the run's own) do not count
            del instance
            freed[f"{slave} {lifecycle}"] = [reference() is None, gc.collect()]   # freed, cyclic garbage
        gc.enable()
    emit(freed)
"""


def test_a_dropped_instance_is_freed_without_the_cyclic_collector():
    """fmi2FreeInstance drops pythonfmu's last reference; the instance must go then, not at the
    next full collection of Python's cyclic collector (GuardedSlave.register_variable: the
    accessors hold it weakly, and pythonfmu's default accessors, lambdas closing over their
    variable, are replaced), and leave no cyclic garbage behind. With strong accessors, dead
    FlexibleVehicles stayed resident until a full collection: 9-30 kB per instantiate/free cycle."""
    from fmu_support import ROOT

    result = run_snippet(textwrap.dedent(REFCOUNT_FREED), {"fmu_dir": str(ROOT / "fmu"), "slaves": SLAVES})
    assert result == {f"{slave} {lifecycle}": [True, 0] for slave in SLAVES.values()
                      for lifecycle in ("instantiate", "run")}, result
