"""Parameter sweeps: serial, local processes and Dask give the same numbers; sweeps over any field."""

from __future__ import annotations

import numpy as np
import pytest

from flexvehicle.errors import InputError
from flexvehicle.results import read_csv
from flexvehicle.stability import StabilityCase, evaluate_case, run_cases, sweep

MACHS = [2.5, 3.0, 3.3, 3.6]


@pytest.fixture(scope="module")
def serial():
    return sweep(StabilityCase(), {"mach": MACHS}, workers=1, progress=False)


def test_a_sweep_in_parallel_gives_the_serial_numbers(serial):
    parallel = sweep(StabilityCase(), {"mach": MACHS}, workers=2, progress=False)
    for name in ("q_div_quasi_static", "q_div_eigen"):
        np.testing.assert_array_equal(parallel.column(name), serial.column(name))
    assert [case.mach for case in parallel.cases] == MACHS


def test_the_mach_sweep_has_the_reference_values_and_falls_with_mach(serial):
    quasi = serial.column("q_div_quasi_static")
    eigen = serial.column("q_div_eigen")
    assert quasi[2] == pytest.approx(1.021e6, rel=0.002)
    assert eigen[2] == pytest.approx(1.083e6, rel=0.002)
    assert np.all(np.diff(quasi) < 0.0) and np.all(np.diff(eigen) < 0.0)
    assert np.all(eigen > quasi)


def test_sweep_over_stiffness_scale_and_thrust_grid():
    result = sweep(StabilityCase(methods=("quasi_static", "single_plane", "one_mode")),
                   {"stiffness_scale": [1.0, 2.0], "thrust_n": [0.0, 9.0e4]}, workers=1, progress=False)
    assert [(c.stiffness_scale, c.thrust_n) for c in result.cases] == [(1.0, 0.0), (1.0, 9.0e4), (2.0, 0.0), (2.0, 9.0e4)]
    quasi = result.column("q_div_quasi_static")
    # without thrust the divergence pressure is proportional to the stiffness
    assert quasi[2] == pytest.approx(2.0 * quasi[0], rel=1e-8)
    assert result.column("q_div_single_plane")[2] == pytest.approx(2.0 * result.column("q_div_single_plane")[0], rel=1e-8)
    # with thrust it is not (the thrust does not scale)
    assert abs(quasi[3] / quasi[1] - 2.0) > 1e-3
    assert result.column("q_div_one_mode")[0] == pytest.approx(1.061e6, rel=0.002)


def test_sweep_table_and_csv(serial, tmp_path):
    table, units = serial.table()
    assert table.dtype.names[:3] == ("mach", "q_div_quasi_static", "q_div_eigen")
    assert units["q_div_eigen"] == "Pa"
    serial.write_csv(tmp_path / "sweep.csv")
    read, read_units = read_csv(tmp_path / "sweep.csv")
    np.testing.assert_allclose(read["q_div_eigen"], serial.column("q_div_eigen"), rtol=1e-12)
    assert read_units["q_div_quasi_static"] == "Pa"


def test_progress_is_shown_on_the_given_stream(capsys):
    sweep(StabilityCase(methods=("quasi_static",)), {"mach": [3.0, 3.3]}, workers=1, progress=True, label="qs")
    assert "qs 100%" in capsys.readouterr().err


def test_evaluate_case_is_a_pure_function_of_the_case():
    case = StabilityCase(mach=3.3, methods=("quasi_static",))
    first, second = evaluate_case(case), evaluate_case(case)
    assert first["q_div_quasi_static"] == second["q_div_quasi_static"]
    assert first["rigid_static_margin"] == pytest.approx(2.1147, abs=1e-4)


def test_sweep_errors():
    with pytest.raises(InputError, match="not a StabilityCase field"):
        sweep(StabilityCase(), {"density": [1.0]}, workers=1, progress=False)
    with pytest.raises(InputError, match="no values"):
        sweep(StabilityCase(), {"mach": []}, workers=1, progress=False)
    with pytest.raises(InputError, match="methods"):
        run_cases([StabilityCase(methods=("magic",))], workers=1, progress=False)
    with pytest.raises(InputError, match="mach"):
        run_cases([StabilityCase(mach=-2.0)], workers=1, progress=False)
    with pytest.raises(InputError, match="workers"):
        run_cases([StabilityCase()], workers=0, progress=False)


def test_a_sweep_on_a_dask_cluster_gives_the_serial_numbers(serial):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        result = sweep(StabilityCase(), {"mach": MACHS}, client=client, progress=False)
    # Dask's nanny starts its workers with single-threaded BLAS (OMP_NUM_THREADS=1), whose
    # rounding in the modal eigensolver differs from the multi-threaded one in the 9th digit.
    for name in ("q_div_quasi_static", "q_div_eigen"):
        np.testing.assert_allclose(result.column(name), serial.column(name), rtol=1e-7)


def test_the_models_built_before_forking_serve_the_cases():
    """run_cases builds each model once before it forks the workers; evaluate_case must find it
    in the cache (the same key, burned fraction included), or every worker builds it again."""
    from flexvehicle.stability import sweeps

    cases = [StabilityCase(mach=mach, methods=("quasi_static",), n_elements=60) for mach in (3.0, 3.3)]
    sweeps.case_model.cache_clear()
    run_cases(cases, workers=2, progress=False)
    if sweeps._local_context().get_start_method() != "fork":
        pytest.skip("no fork here: the models are not prepared in the parent")
    assert sweeps.case_model.cache_info().misses == 1
    sweeps.evaluate_case(cases[0])
    info = sweeps.case_model.cache_info()
    assert (info.misses, info.hits) == (1, 1)
