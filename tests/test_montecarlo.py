"""flexvehicle.montecarlo and `flexvehicle montecarlo` (SPEC section 13): seeds, reproducibility
across worker counts, resume, statistics against exact values, bad input.

The flights are tiny (a coarse 40-element rigid or 2-mode elastic vehicle, 0.2-0.3 s, 1 ms
steps): the tests check the machinery, the physics has its own tests.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from cli_support import run_cli
from flexvehicle import montecarlo
from flexvehicle.errors import InputError
from flexvehicle.montecarlo import (QUANTITIES, clopper_pearson, config_from_data, draw_inputs, load_config,
                                    run_montecarlo, run_seed_sequence, scaled_aero, scaled_modal, summarize)

OMP_BEFORE = os.environ.get("OMP_NUM_THREADS")

TINY = {
    "description": "tiny",
    "scenario": {"duration_s": 0.2, "turbulence": "moderate"},
    "model": {"elastic": True, "n_bending_modes": 2, "n_torsion_modes": 1, "n_elements": 40},
    "simulation": {"step_s": 1e-3, "output_interval_s": 1e-2},
    "dispersions": {
        "thrust_scale": {"distribution": "normal", "mean": 1.0, "std": 0.03},
        "initial.alpha_deg": {"distribution": "truncated_normal", "mean": 1.0, "std": 3.0, "low": -4.0, "high": 9.8},
        "stiffness_scale": {"distribution": "uniform", "low": 0.9, "high": 1.1},
        "aero.Cm_Cn_scale": {"distribution": "normal", "mean": 1.0, "std": 0.05},
        "turbulence": {"distribution": "choice", "values": [1, 2, 3], "weights": [0.5, 0.3, 0.2]},
    },
}


def tiny_config(tmp_path, **changes):
    data = json.loads(json.dumps(TINY))
    data.update(changes)
    path = tmp_path / "mc.json"
    path.write_text(json.dumps(data))
    return load_config(path)


def test_run_seed_is_the_spawned_child_for_any_n():
    for n in (3, 10):
        children = np.random.SeedSequence(1234).spawn(n)
        for index, child in enumerate(children):
            assert np.array_equal(child.generate_state(8), run_seed_sequence(1234, index).generate_state(8))
    assert not np.array_equal(run_seed_sequence(1234, 0).generate_state(4), run_seed_sequence(1235, 0).generate_state(4))


def test_draws_follow_their_distributions(tmp_path):
    """2000 draws of each distribution: means within 4 standard errors, the truncated normal
    inside its bounds and matching scipy's truncnorm mean, the choice weights within 4 standard
    errors of their proportions."""
    from scipy.stats import truncnorm

    config = tiny_config(tmp_path)
    draws = [draw_inputs(config, 7, i) for i in range(2000)]
    thrust = np.array([d["thrust_scale"] for d in draws])
    assert abs(thrust.mean() - 1.0) < 4 * 0.03 / math.sqrt(2000) and abs(thrust.std() - 0.03) < 0.003
    alpha = np.array([d["initial.alpha_deg"] for d in draws])
    assert alpha.min() >= -4.0 and alpha.max() <= 9.8
    reference = truncnorm((-4.0 - 1.0) / 3.0, (9.8 - 1.0) / 3.0, loc=1.0, scale=3.0)
    assert abs(alpha.mean() - reference.mean()) < 4 * reference.std() / math.sqrt(2000)
    stiffness = np.array([d["stiffness_scale"] for d in draws])
    assert stiffness.min() >= 0.9 and stiffness.max() <= 1.1 and abs(stiffness.mean() - 1.0) < 4 * 0.2 / math.sqrt(12 * 2000)
    levels = np.array([d["turbulence"] for d in draws])
    for level, weight in ((1, 0.5), (2, 0.3), (3, 0.2)):
        assert abs(np.mean(levels == level) - weight) < 4 * math.sqrt(weight * (1 - weight) / 2000)
    seeds = [d["turbulence_seed"] for d in draws]
    assert len(set(seeds)) == len(seeds)
    assert draw_inputs(config, 7, 5) == draws[5]  # a pure function of (config, seed, index)


def test_clopper_pearson_exact_values():
    # k = 0: the upper bound is 1 - (alpha/2)^(1/n); k = n mirrors it; k = 5 of 10: [0.1871, 0.8129]
    assert clopper_pearson(0, 10) == (0.0, pytest.approx(1 - 0.025 ** 0.1, rel=1e-12))
    assert clopper_pearson(10, 10) == (pytest.approx(0.025 ** 0.1, rel=1e-12), 1.0)
    low, high = clopper_pearson(5, 10)
    assert (low, high) == (pytest.approx(0.18709, abs=5e-5), pytest.approx(0.81291, abs=5e-5))
    low, high = clopper_pearson(3, 40)
    from scipy.stats import binom
    assert binom.sf(2, 40, low) == pytest.approx(0.025, rel=1e-9)   # P(X >= 3 | p_low) = 2.5 %
    assert binom.cdf(3, 40, high) == pytest.approx(0.025, rel=1e-9)  # P(X <= 3 | p_high) = 2.5 %


def test_influence_ranks_the_input_that_decides(tmp_path):
    """Synthetic outcomes: divergence when the stiffness scale is below 1 (noise on the others):
    stiffness ranks first with a strong negative rank correlation and a negative logistic
    coefficient; the unrelated inputs stay near zero."""
    config = tiny_config(tmp_path)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(400):
        values = draw_inputs(config, 3, i)
        diverged = float(values["stiffness_scale"] < 1.0)
        rows.append({"run": i, **values, "diverged": diverged, "left_atmosphere": 0.0,
                     "t_divergence": 4.0 if diverged else math.nan,
                     "mach_at_divergence": 3.6 if diverged else math.nan, "max_abs_alpha": 10.0 * diverged + rng.random(),
                     "max_nose_deflection": 0.01, "elapsed_s": 1.0})
    summary = summarize(rows, config, 3)
    first = summary["influence"][0]
    assert first["input"] == "stiffness_scale"
    assert first["rank_correlation_diverged"] < -0.8 and first["logistic_coefficient"] < -1.0
    for entry in summary["influence"][1:]:
        assert abs(entry["rank_correlation_diverged"]) < 0.15, entry
    k = int(sum(row["diverged"] for row in rows))
    assert summary["probability_of_divergence"] == k / 400
    assert summary["ci95_clopper_pearson"] == list(clopper_pearson(k, 400))
    assert summary["convergence"][-1]["n"] == 400 and summary["convergence"][-1]["probability"] == k / 400


def _without_timing(path):
    return (path / "runs.csv").read_bytes()


def test_results_identical_for_one_and_two_workers_and_resume(tmp_path):
    config = tiny_config(tmp_path)
    serial = run_montecarlo(config, 4, tmp_path / "serial", seed=11, workers=1, progress=False, plots=False)
    parallel = run_montecarlo(config, 4, tmp_path / "parallel", seed=11, workers=2, progress=False, plots=True)
    assert _without_timing(tmp_path / "serial") == _without_timing(tmp_path / "parallel")
    assert {"convergence.png", "histograms.png", "influence.png", "summary.json"} <= set(parallel.files)
    assert serial.summary["runs"] == 4 and serial.computed == 4
    # the runs are not all alike: the dispersions and the turbulence seeds act
    alphas = [row["max_abs_alpha"] for row in serial.rows]
    assert len(set(alphas)) == 4
    # resume: 2 runs, then extend to 4: the same file as the 4 runs at once
    first = run_montecarlo(config, 2, tmp_path / "resumed", seed=11, workers=1, progress=False, plots=False)
    assert first.computed == 2
    second = run_montecarlo(config, 4, tmp_path / "resumed", seed=11, workers=2, progress=False, plots=False)
    assert (second.resumed, second.computed) == (2, 2)
    assert _without_timing(tmp_path / "resumed") == _without_timing(tmp_path / "serial")
    # another seed or configuration in the same folder is refused, with one line
    with pytest.raises(InputError, match="another seed"):
        run_montecarlo(config, 4, tmp_path / "resumed", seed=12, workers=1, progress=False)
    other = tiny_config(tmp_path, turbulence_seed=5)
    with pytest.raises(InputError, match="another configuration"):
        run_montecarlo(other, 4, tmp_path / "resumed", seed=11, workers=1, progress=False)


def test_interrupt_keeps_finished_runs_and_rerun_resumes(tmp_path, monkeypatch):
    config = tiny_config(tmp_path, dispersions={"thrust_scale": TINY["dispersions"]["thrust_scale"]},
                         scenario={"duration_s": 0.1})
    calls = []
    real = montecarlo.evaluate_run

    def interrupted_at_third(task):
        calls.append(task[2])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(montecarlo, "evaluate_run", interrupted_at_third)
    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(config, 4, tmp_path / "out", seed=1, workers=1, progress=False, plots=False)
    lines = (tmp_path / "out" / "runs.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["0", "1"]
    # a run killed in the middle of a line leaves a torn last line: it is dropped
    with open(tmp_path / "out" / "runs.csv", "a") as handle:
        handle.write("2,1.01")
    monkeypatch.setattr(montecarlo, "evaluate_run", real)
    result = run_montecarlo(config, 4, tmp_path / "out", seed=1, workers=1, progress=False, plots=False)
    assert (result.resumed, result.computed) == (2, 2)
    fresh = run_montecarlo(config, 4, tmp_path / "fresh", seed=1, workers=1, progress=False, plots=False)
    assert _without_timing(tmp_path / "out") == _without_timing(tmp_path / "fresh")


@pytest.mark.parametrize("change, text", [
    ({"dispersions": {"stiffnes_scale": {"distribution": "uniform", "low": 0.9, "high": 1.1}}},
     "dispersions: unknown quantity 'stiffnes_scale'"),
    ({"dispersions": {"thrust_scale": {"distribution": "gaussian", "mean": 1, "std": 0.1}}},
     "dispersions.thrust_scale: distribution = \"gaussian\" must be one of normal, truncated_normal, uniform, choice"),
    ({"dispersions": {"thrust_scale": {"distribution": "normal", "mean": 1}}},
     "a normal distribution needs mean, std \\(missing std\\)"),
    ({"dispersions": {"thrust_scale": {"distribution": "normal", "mean": 1, "std": -0.1}}}, "std = -0.1 must be > 0"),
    ({"dispersions": {"bending_damping_ratio": {"distribution": "normal", "mean": 0.02, "std": 0.01}}},
     "outside the range of bending_damping_ratio \\[0, 1\\]; use a truncated_normal"),
    ({"dispersions": {"stiffness_scale": {"distribution": "uniform", "low": 1.1, "high": 0.9}}},
     "low = 1.1 must be below high = 0.9"),
    ({"dispersions": {"turbulence": {"distribution": "uniform", "low": 0, "high": 3}}}, "use a choice distribution"),
    ({"dispersions": {"turbulence": {"distribution": "choice", "values": [1, 4]}}}, "lies outside its range"),
    ({"dispersions": {"autopilot.rate_gain_s": {"distribution": "uniform", "low": 0.05, "high": 0.1}}},
     "needs an \"autopilot\" section"),
    ({"dispersions": {"thrust_scale": {"distribution": "uniform", "low": 0.9, "high": 1.1, "mean": 1}}},
     "unknown key 'mean' for a uniform distribution"),
    ({"simulation": {"step_s": 1e-3, "output_interval_s": 1.5e-3}}, "simulation.output_interval_s"),
    ({"simulation": {"runtime": "fortran"}}, "simulation.runtime = \"fortran\" must be one of python, c"),
    ({"turbulence_seed": -1}, "turbulence_seed = -1"),
    ({"model": {"elastic": "yes"}}, "model.elastic = \"yes\" must be true or false"),
    ({"scenario": {"turbulence": "stormy"}}, "scenario: turbulence = 'stormy'"),
    ({"dispersons": {}}, "unknown key 'dispersons'"),
    ({"dispersions": {"thrust_misalignment_pitch_rad": {"distribution": "uniform", "low": -0.3, "high": 0.1}}},
     "outside the range of thrust_misalignment_pitch_rad \\[-0.2, 0.2\\]"),
    ({"dispersions": {"cg_offset_z_m": {"distribution": "normal", "mean": 0.0, "std": 0.05}}},
     "dispersions.cg_offset_z_m: the normal distribution can draw values from -0.4 to 0.4 m, outside the body "
     "radius 0.25 m"),
    ({"scenario": {"cg_offset_y_m": "0.01"}}, "scenario: cg_offset_y_m = a string of 4 characters must be a number, not a string"),
])
def test_bad_configuration_is_one_line(tmp_path, change, text):
    data = json.loads(json.dumps(TINY))
    data.update(change)
    with pytest.raises(InputError, match=text) as error:
        config_from_data(data, "config mc.json", tmp_path)
    assert "\n" not in str(error.value) and str(error.value).startswith("config mc.json")


def assert_same_outcomes(runs_c, runs_python):
    """Row by row, every recorded value of the C runs equals the Python runs' to 1e-9 relative
    (NaN where Python's is NaN; the elapsed time and the reason's wording aside)."""
    for row_python, row_c in zip(runs_python, runs_c):
        for name, value in row_python.items():
            if name in ("elapsed_s", "reason"):
                continue
            if isinstance(value, float) and math.isfinite(value):
                assert row_c[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
            else:
                assert row_c[name] == value or (value != value and row_c[name] != row_c[name]), name


def test_c_runtime_flies_the_same_runs_as_the_python_runtime(tmp_path):
    """The C runtime (SPEC section 11) on the same drawn runs: every outcome as the Python
    simulator's to 1e-9 relative (the C right-hand side agrees to round-off; the C runtime's own
    modal analysis of the export model differs from the shared one by ~1e-9 in the shapes),
    aerodynamic and stiffness factors included."""
    dispersions = {name: TINY["dispersions"][name] for name in TINY["dispersions"]
                   if not name.startswith("turbulence")}
    dispersions.update(MISALIGNMENT)  # the new model inputs: the same terms in C
    common = dict(dispersions=dispersions, scenario={"duration_s": 0.3})
    python = tiny_config(tmp_path, **common)
    c = tiny_config(tmp_path, simulation={**json.loads(json.dumps(TINY.get("simulation", {}))), "runtime": "c"}, **common)
    assert c.runtime == "c"
    runs_python = run_montecarlo(python, 3, tmp_path / "py", seed=5, workers=1, progress=False, plots=False).rows
    runs_c = run_montecarlo(c, 3, tmp_path / "c", seed=5, workers=1, progress=False, plots=False).rows
    assert_same_outcomes(runs_c, runs_python)


#: Thrust misalignment and CG offset (flexvehicle.dynamics): dispersed like the others.
MISALIGNMENT = {
    "thrust_misalignment_pitch_rad": {"distribution": "normal", "mean": 0.0, "std": 0.01},
    "thrust_misalignment_yaw_rad": {"distribution": "uniform", "low": -0.02, "high": 0.02},
    "cg_offset_z_m": {"distribution": "truncated_normal", "mean": 0.0, "std": 0.005, "low": -0.02, "high": 0.02},
}


def test_a_dispersed_misalignment_changes_the_outcome_and_is_recorded(tmp_path):
    """Each run records its drawn misalignment and CG offset, and its outcome is the flight of
    the scenario with those values (flexvehicle simulate), different from the aligned flight."""
    from dataclasses import replace

    from flexvehicle.simulate import simulate

    config = tiny_config(tmp_path, dispersions=MISALIGNMENT, scenario={"duration_s": 0.3},
                         model={"elastic": False, "n_elements": 40})
    rows = run_montecarlo(config, 3, tmp_path / "out", seed=11, workers=1, progress=False, plots=False).rows
    header = (tmp_path / "out" / "runs.csv").read_text().splitlines()[0]
    for name in MISALIGNMENT:
        assert name in header
    kwargs = dict(step_s=config.step_s, output_interval_s=config.output_interval_s, stop_s=config.stop_s)
    aligned = simulate(config.scenario, config.model_options, **kwargs).summary()["max_abs_alpha"]
    for index, row in enumerate(rows):
        drawn = draw_inputs(config, 11, index)
        for name in MISALIGNMENT:
            assert row[name] == drawn[name]
        scenario = replace(config.scenario, **{name: drawn[name] for name in MISALIGNMENT})
        again = simulate(scenario, config.model_options, **kwargs).summary()
        assert row["max_abs_alpha"] == again["max_abs_alpha"]
        assert abs(row["max_abs_alpha"] - aligned) > 1e-3  # degrees: the misalignment matters
    assert len({row["max_abs_alpha"] for row in rows}) == 3



def test_c_runtime_flies_the_same_turbulent_runs(tmp_path):
    """Turbulence and its dispersed severity on the C runtime (the field in C, its normals from the
    run's generator): the same outcomes as the Python simulator's to 1e-9 relative."""
    python = tiny_config(tmp_path)
    c = tiny_config(tmp_path, simulation={**TINY["simulation"], "runtime": "c"})
    runs_python = run_montecarlo(python, 3, tmp_path / "py", seed=5, workers=1, progress=False, plots=False).rows
    runs_c = run_montecarlo(c, 3, tmp_path / "c", seed=5, workers=1, progress=False, plots=False).rows
    assert {row["turbulence"] for row in runs_c} != {0}
    assert_same_outcomes(runs_c, runs_python)


def test_cli_bad_input_exits_2_and_leaves_nothing(tmp_path):
    config = tmp_path / "bad.json"
    config.write_text(json.dumps({"dispersions": {"thrust_scale": {"distribution": "normal", "mean": 1}}}))
    out = tmp_path / "out"
    for arguments, text in (([str(config), "--runs", "3"], "missing std"),
                            ([str(tmp_path / "none.json"), "--runs", "3"], "does not exist"),
                            ([str(config), "--runs", "0"], "--runs 0: must be >= 1")):
        # refusals before any run: in this process (tests/cli_support.py, the subprocess's exit code
        # and output); test_cli_json_summary runs the command in a subprocess
        completed = run_cli("flexvehicle", "montecarlo", *arguments, "--out", str(out), timeout=120)
        assert completed.returncode == 2, completed.stderr
        lines = completed.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("flexvehicle montecarlo: error:") and text in lines[0]
        assert not out.exists()


def test_cli_json_summary(tmp_path):
    path = tmp_path / "mc.json"
    data = json.loads(json.dumps(TINY))
    data["scenario"]["duration_s"] = 0.1
    data["model"] = {"elastic": False, "n_elements": 40}
    path.write_text(json.dumps(data))
    completed = subprocess.run([sys.executable, "-m", "flexvehicle", "montecarlo", str(path), "--runs", "3",
                                "--workers", "1", "--seed", "4", "--out", str(tmp_path / "out"), "--json",
                                "--no-plots"], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    summary = json.loads(completed.stdout)
    assert summary["runs"] == 3 and summary["seed"] == 4 and summary["elastic"] is False
    assert summary["ci95_clopper_pearson"] == list(clopper_pearson(summary["diverged"], 3))
    assert {entry["input"] for entry in summary["influence"]} == set(TINY["dispersions"])
    assert QUANTITIES["thrust_scale"].unit == "1"


def test_parquet_holds_the_csv_rows(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    config = tiny_config(tmp_path, dispersions={"thrust_scale": TINY["dispersions"]["thrust_scale"]},
                         scenario={"duration_s": 0.1})
    result = run_montecarlo(config, 3, tmp_path / "out", seed=2, workers=1, progress=False, plots=False)
    assert "runs.parquet" in result.files
    table = pq.read_table(tmp_path / "out" / "runs.parquet")
    assert table.column("run").to_pylist() == [0, 1, 2]
    assert table.column("thrust_scale").to_pylist() == [row["thrust_scale"] for row in result.rows]
    assert json.loads(table.schema.metadata[b"units"])["t_divergence"] == "s"


def test_ground_impact_is_not_counted_as_divergence(tmp_path):
    config = tiny_config(tmp_path, scenario={"duration_s": 0.2, "initial": {"altitude_m": 20.0,
                                                                            "flight_path_angle_deg": -30.0}},
                         model={"elastic": False, "n_elements": 40},
                         dispersions={"thrust_scale": TINY["dispersions"]["thrust_scale"]})
    result = run_montecarlo(config, 2, tmp_path / "out", seed=0, workers=1, progress=False, plots=False)
    for row in result.rows:
        assert (row["diverged"], row["left_atmosphere"]) == (0.0, 1.0), row["reason"]
        assert "outside the U.S. Standard Atmosphere" in row["reason"] and math.isnan(row["t_divergence"])
    assert result.summary["diverged"] == 0 and result.summary["left_atmosphere"] == 2


@pytest.fixture(scope="module")
def dask_client():
    """One local Dask cluster (2 single-threaded worker processes) and its client for the module's
    Dask tests: starting one (and importing flexvehicle in its workers) costs seconds of CPU.

    The cluster leaves OMP/MKL/OPENBLAS_NUM_THREADS=1 in this process's environment, which would
    give later subprocesses (FMU tests, and this module's other tests while the cluster lives)
    single-threaded BLAS: the environment is restored right after the workers have started (they
    keep theirs) and checked again after the cluster has closed."""
    distributed = pytest.importorskip("dask.distributed")
    saved = dict(os.environ)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        os.environ.clear()
        os.environ.update(saved)
        yield client
    os.environ.clear()
    os.environ.update(saved)
    assert os.environ.get("OMP_NUM_THREADS") == OMP_BEFORE


def test_a_local_dask_cluster_gives_the_same_bytes(tmp_path, dask_client):
    """Dask's workers run single-threaded BLAS, whose modal eigensolution differs from this
    process's in the last bits: the driver's modal analysis is scattered to them, so the runs
    are the same bit for bit."""
    config = tiny_config(tmp_path, scenario={"duration_s": 0.1, "turbulence": "severe"},
                         model={"elastic": True, "n_bending_modes": 2, "n_torsion_modes": 1, "n_elements": 200})
    run_montecarlo(config, 3, tmp_path / "serial", seed=5, workers=1, progress=False, plots=False)
    assert os.environ.get("OMP_NUM_THREADS") == OMP_BEFORE  # the cluster's setting not in this process
    run_montecarlo(config, 3, tmp_path / "dask", seed=5, client=dask_client, progress=False, plots=False)
    assert os.environ.get("OMP_NUM_THREADS") == OMP_BEFORE
    assert _without_timing(tmp_path / "dask") == _without_timing(tmp_path / "serial")


def test_c_runtime_on_a_local_dask_cluster_gives_the_same_bytes_as_two_processes(tmp_path, dask_client):
    """The C runtime's turbulent runs: a local Dask cluster of 2 workers, 2 local processes and
    the serial run write the same runs.csv (timing aside). The C export's modal analysis (6 + 3
    modes of the 200-element mesh) travels with the tasks like the Python one: computed by a
    worker with single-threaded BLAS it differs in the last bits, and the runs by ~1e-8."""
    config = tiny_config(tmp_path, scenario={"duration_s": 0.1, "turbulence": "severe"},
                         model={"elastic": True, "n_bending_modes": 2, "n_torsion_modes": 1, "n_elements": 200},
                         simulation={**TINY["simulation"], "runtime": "c"})
    run_montecarlo(config, 4, tmp_path / "serial", seed=5, workers=1, progress=False, plots=False)
    run_montecarlo(config, 4, tmp_path / "local2", seed=5, workers=2, progress=False, plots=False)
    run_montecarlo(config, 4, tmp_path / "dask", seed=5, client=dask_client, progress=False, plots=False)
    # a second set on the same client (its scattered modal analysis a key of its own: with a
    # shared content-hashed key the first set's release lost the second's dependencies)
    run_montecarlo(config, 4, tmp_path / "dask_again", seed=5, client=dask_client, progress=False, plots=False)
    assert _without_timing(tmp_path / "dask") == _without_timing(tmp_path / "serial")
    assert _without_timing(tmp_path / "dask_again") == _without_timing(tmp_path / "serial")
    assert _without_timing(tmp_path / "local2") == _without_timing(tmp_path / "serial")


def test_stiffness_and_aero_factors_are_exact():
    """A uniform stiffness factor keeps the shapes and scales the frequencies by its square root
    (the modal analysis at that factor gives the same to 1e-9); the aerodynamic factors scale the
    coefficients exactly and move the static margin by the Cm/CN ratio."""
    from flexvehicle import structure, vehicle
    from flexvehicle.aero import vehicle_a_model

    base = structure.modal_analysis(vehicle.vehicle_a(), 3, 1, 60, 1.0)
    direct = structure.modal_analysis(vehicle.vehicle_a(), 3, 1, 60, 1.1)
    scaled = scaled_modal(base, 1.1)
    np.testing.assert_allclose(scaled.bending_omega_rad_s, direct.bending_omega_rad_s, rtol=1e-9)
    np.testing.assert_allclose(scaled.torsion_omega_rad_s, direct.torsion_omega_rad_s, rtol=1e-9)
    np.testing.assert_allclose(np.abs(scaled.phi_q), np.abs(direct.phi_q), atol=1e-9)
    aero = vehicle_a_model()
    factors = {"aero.CA_scale": 0.9, "aero.CN_CY_scale": 1.1, "aero.Cm_Cn_scale": 0.95, "aero.Cl_scale": 1.2}
    dispersed = scaled_aero(aero, factors)
    for motor_on in (True, False):
        before = np.array(aero.coefficients(0.03, -0.02, 3.2, motor_on))
        after = np.array(dispersed.coefficients(0.03, -0.02, 3.2, motor_on))
        np.testing.assert_allclose(after, before * [0.9, 1.1, 1.1, 1.2, 0.95, 0.95], rtol=1e-12)
    cn_alpha, margin = aero.lift_slope_and_margin(3.3)
    assert dispersed.lift_slope_and_margin(3.3) == pytest.approx((1.1 * cn_alpha, margin * 0.95 / 1.1), rel=1e-12)


def test_max_bending_moment_is_the_largest_of_a_separately_simulated_run(tmp_path):
    """The outcome max_bending_moment (SPEC section 12) of run 0 against the same drawn run flown
    again with flexvehicle.simulate and the loads recorded at 11 stations over the body: the
    largest sqrt(M_y^2 + M_z^2) over its rows and stations, and its station. With the scenario's
    load stations they join the outcome's stations; a station off the body is refused at load."""
    from flexvehicle.simulate import simulate

    dispersions = {name: TINY["dispersions"][name] for name in TINY["dispersions"] if not name.startswith("turbulence")}
    config = tiny_config(tmp_path, dispersions=dispersions, scenario={"duration_s": 0.2})
    row = run_montecarlo(config, 1, tmp_path / "mc", seed=2, workers=1, progress=False, plots=False).rows[0]
    scenario, options, autopilot, aero_scales = montecarlo.apply_inputs(config, draw_inputs(config, 2, 0))
    model = montecarlo._model(scenario.vehicle_file, scenario.aero_model_file, options, aero_scales)
    stations = np.linspace(0.0, model.vehicle.length_m, montecarlo.BENDING_STATIONS)
    run = simulate(scenario, options, model=model, step_s=config.step_s, output_interval_s=config.output_interval_s,
                   stop_s=config.stop_s, load_stations_m=stations)
    moments = np.array([np.hypot(run.table[f"bending_y_at_{s:g}m"], run.table[f"bending_z_at_{s:g}m"]).max()
                        for s in stations])
    assert row["max_bending_moment"] == pytest.approx(moments.max(), rel=1e-12)
    assert row["max_bending_moment_station"] == stations[int(np.argmax(moments))]
    assert row["max_bending_moment"] > 1e3  # N m: a real load, not a zero column
    summary = json.loads((tmp_path / "mc" / "summary.json").read_text())
    assert summary["max_bending_moment_n_m"]["max"] == pytest.approx(row["max_bending_moment"], rel=1e-12)
    with_stations = tiny_config(tmp_path, dispersions=dispersions, scenario={"duration_s": 0.2,
                                                                              "load_stations_m": [3.37]})
    extra = run_montecarlo(with_stations, 1, tmp_path / "mc2", seed=2, workers=1, progress=False, plots=False).rows[0]
    at_337 = np.hypot(*(simulate(scenario, options, model=model, step_s=config.step_s,
                                 output_interval_s=config.output_interval_s, stop_s=config.stop_s,
                                 load_stations_m=[3.37]).table[f"bending_{a}_at_3.37m"] for a in "yz")).max()
    assert extra["max_bending_moment"] == pytest.approx(max(moments.max(), at_337), rel=1e-12)
    with pytest.raises(InputError, match=r"load_stations_m: load station 12\.0 m must be within") as error:
        tiny_config(tmp_path, dispersions=dispersions, scenario={"duration_s": 0.2, "load_stations_m": [12.0]})
    assert "\n" not in str(error.value)
