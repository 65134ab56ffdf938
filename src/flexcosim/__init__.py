"""flexcosim: the co-simulation master of flexvehicle (fmpy, FMI 2.0 co-simulation, SSP 1.0).

Modules, one concept each:

- :mod:`flexcosim.component` -- one FMU instance over fmpy's ``FMU2Slave`` (:class:`FmuComponent`)
  and its model description (:class:`FmuModel`); the pythonfmu exit-crash workaround;
- :mod:`flexcosim.connection` -- connections by name, unit checks, dependency order;
- :mod:`flexcosim.master` -- fixed communication steps, Gauss-Seidel or Jacobi, rollback and
  retry of discarded steps (:class:`Master`);
- :mod:`flexcosim.recorder` -- chosen outputs at an output interval, structured array and CSV;
- :mod:`flexcosim.stop` -- stop conditions (the divergence criterion of SPEC section 6);
- :mod:`flexcosim.ssp` -- reading ``.ssp`` / SSD directories with their parameter bindings,
  writing ``.ssp`` archives;
- :mod:`flexcosim.runner` -- one run of a system, end to end (:func:`run_system`);
- :mod:`flexcosim.cli` -- the ``flexcosim run`` command.

The names below are importable from the package itself; they load on first use, so that
``import flexcosim`` stays light.
"""

from __future__ import annotations

__version__ = "0.1.0"

_EXPORTS = {
    "FmuComponent": "component", "FmuModel": "component",
    "release_pythonfmu_libraries": "component", "close_all_components": "component",
    "Connection": "connection", "check_connections": "connection",
    "Master": "master", "RunOutcome": "master", "StepRetry": "master",
    "Recorder": "recorder", "AngleLimit": "stop",
    "SystemDescription": "ssp", "read_system": "ssp", "pack_ssp": "ssp",
    "CosimRun": "runner", "run_system": "runner",
    "CosimError": "errors", "FmuError": "errors", "InputError": "errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'flexcosim' has no attribute {name!r}")
