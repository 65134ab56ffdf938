"""In-process binding of the standalone C runtime (``native/runtime``, SPEC section 11).

The C runtime evaluates the data that :mod:`flexvehicle` exports; this package calls it from
Python through :mod:`ctypes` with no FMI layer in between, so that equality tests can compare
the C right-hand side and stepper with :mod:`flexvehicle.dynamics` and the simulations can run
on it (``flexvehicle simulate --runtime c``).

:mod:`flexvehicle.runtime.library` compiles the C sources once into a cached shared library and
wraps the generic model interface of ``native/runtime/fv_model.h``.
"""

from .library import ModelInstance, RuntimeUnavailable, library, library_path, source_dir

__all__ = ["ModelInstance", "RuntimeUnavailable", "library", "library_path", "source_dir"]
