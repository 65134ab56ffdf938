"""The flexcosim master against the monolithic simulation, Jacobi against Gauss-Seidel, and the
rollback of discarded steps (FMUs run only in subprocesses: tests/fmu_support.py).

Scenario A, elastic, first 1 s. The monolithic reference evaluates the atmosphere and the
thrust at every RK4 stage (RK4 at 2.5e-4 s); the co-simulation holds them over each
communication step h (the vehicle sub-steps h with the same 2.5e-4 s RK4), so its error is of
first order in h. Measured (max over 0..1 s on a 20 ms grid): Gauss-Seidel |d alpha| = 7.5e-9,
3.8e-9, 1.9e-9 rad at h = 4, 2, 1 ms; Jacobi (the air data lag the altitude by one step)
2.2e-8, 1.1e-8, 5.6e-9 rad, 3.0 times Gauss-Seidel's. One second is what these properties of
the master need (the motor burns, the air data change every step, the modes ring): over 0..2 s
(the earlier length, twice the CPU) the largest errors of alpha, q and zeta_1 were the same
numbers (they occur in the first second) and every ratio below the same to 0.01.
"""

import textwrap

import numpy as np
import pytest

from fmu_support import ROOT, run_snippet
from flexvehicle.dynamics import ModelOptions
from flexvehicle.simulate import scenario_a, simulate

STEPS_S = (4e-3, 2e-3, 1e-3)
STOP_S = 1.0
COMPARED = ("alpha", "beta", "q", "r", "zeta_1", "altitude")
#: Tolerance of the Gauss-Seidel co-simulation at h = 1 ms against the reference that evaluates
#: the environment at every RK4 stage (2.5 to 3x the error measured over the first second:
#: 1.9e-9, 9.5e-10 rad, 1.6e-8, 1.2e-8 rad/s): [rad] and [rad/s].
TOLERANCE_1MS = {"alpha": 5e-9, "beta": 2.5e-9, "q": 5e-8, "r": 3e-8}


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=300)


RUNS = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    results = {}
    with read_system(ARGS["ssp"]) as system:
        for algorithm in ("gauss-seidel", "jacobi"):
            for step in ARGS["steps"]:
                run = run_system(system, "elastic", stop_s=ARGS["stop"], step_s=step,
                                 algorithm=algorithm, output_interval_s=0.02,
                                 record=["FlexibleVehicle." + n for n in ARGS["names"]])
                results[f"{algorithm} {step}"] = {
                    "time": run.table["time"].tolist(), "reason": run.reason,
                    "retries": len(run.retries),
                    **{n: run.table[n].tolist() for n in ARGS["names"]}}
    emit(results)
"""


@pytest.fixture(scope="module")
def cosim_runs(fmu_provider):
    return snippet(RUNS, ssp=str(fmu_provider.ssp_path()), steps=list(STEPS_S), stop=STOP_S,
                   names=list(COMPARED))


@pytest.fixture(scope="module")
def stage_reference():
    """Monolithic RK4 at 2.5e-4 s with the environment at every stage, on a 20 ms grid."""
    return simulate(scenario_a(), ModelOptions(elastic=True), stop_s=STOP_S, output_interval_s=0.02).table


def max_error(run: dict, reference: np.ndarray, name: str) -> float:
    np.testing.assert_allclose(run["time"], reference["time"], rtol=0, atol=1e-12)
    return float(np.max(np.abs(np.asarray(run[name]) - reference[name])))


def test_gauss_seidel_is_the_monolithic_input_hold_run(cosim_runs):
    reference = simulate(scenario_a(), ModelOptions(elastic=True), stop_s=STOP_S, input_hold_s=1e-3,
                         output_interval_s=0.02).table
    run = cosim_runs["gauss-seidel 0.001"]
    assert run["reason"] == f"reached the end time {STOP_S:g} s" and run["retries"] == 0
    for name in COMPARED:
        scale = float(np.max(np.abs(reference[name])))
        assert max_error(run, reference, name) <= 1e-9 * scale, name


def test_error_against_the_stage_reference_falls_with_the_step(cosim_runs, stage_reference):
    for name in COMPARED:
        errors = [max_error(cosim_runs[f"gauss-seidel {h}"], stage_reference, name) for h in STEPS_S]
        assert errors[0] > 0.0, name
        for coarse, fine in zip(errors, errors[1:]):   # first order: halving h halves the error
            assert 1.7 < coarse / fine < 2.3, (name, errors)
    for name, tolerance in TOLERANCE_1MS.items():
        assert max_error(cosim_runs["gauss-seidel 0.001"], stage_reference, name) < tolerance, name
    # and the run is not trivially close: the vehicle moved by far more than the tolerance
    assert np.ptp(stage_reference["alpha"]) > 1e-2


def test_jacobi_and_gauss_seidel_converge_to_the_same_answer(cosim_runs, stage_reference):
    for name in COMPARED:
        gaps = [float(np.max(np.abs(np.subtract(cosim_runs[f"jacobi {h}"][name],
                                                cosim_runs[f"gauss-seidel {h}"][name]))))
                for h in STEPS_S]
        errors = [max_error(cosim_runs[f"jacobi {h}"], stage_reference, name) for h in STEPS_S]
        for values in (gaps, errors):
            for coarse, fine in zip(values, values[1:]):
                assert 1.6 < coarse / fine < 2.4, (name, values)
        # Jacobi's lag (the atmosphere one step behind the altitude) makes it the less accurate
        gauss_seidel = [max_error(cosim_runs[f"gauss-seidel {h}"], stage_reference, name) for h in STEPS_S]
        assert all(j > 2 * g for j, g in zip(errors, gauss_seidel)), name   # measured: 3x


# ----------------------------------------------------------------------------- discarded steps
STEP_LIMITED = '''
"""Test FMU: x' = rate; discards a step longer than max_step AFTER changing x (only a rollback
of the FMU state gives the right answer afterwards)."""
import sys
sys.path.insert(0, {fmu_dir!r})
from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real
try:
    from flexvehicle_steplimited_guard import GuardedSlave
except ModuleNotFoundError:
    from fmi_guard import GuardedSlave

UNITS = {{"max_step": "s", "rate": "1/s", "x": "1"}}
OUTPUT_DEPENDENCIES = {{"x": [], "steps": []}}
DEFAULT_EXPERIMENT = {{"startTime": 0.0, "stopTime": 1.0, "stepSize": 0.001}}


class StepLimited(GuardedSlave):
    STATE_FORMAT = "StepLimited/1"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.max_step = 0.0015
        self.rate = 1.0
        self.x = 0.0
        self.steps = 0
        self.register_variable(Real("max_step", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed,
                                    setter=self.fixed_parameter_setter("max_step")))
        self.register_variable(Real("rate", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Integer("steps", causality=Fmi2Causality.output))

    def advance(self, current_time_s, step_s):
        self.x += self.rate * step_s
        if step_s > self.max_step * (1.0 + 1e-12):
            return f"step h = {{step_s!r}} s is longer than max_step = {{self.max_step!r}} s"
        self.steps += 1
        self.time_s = current_time_s + step_s
        return None

    def state_dict(self):
        return {{"x": self.x, "steps": self.steps, "rate": self.rate, "max_step": self.max_step}}

    def load_state_dict(self, state):
        self.x, self.steps = float(state["x"]), int(state["steps"])
        self.rate, self.max_step = float(state["rate"]), float(state["max_step"])
'''


@pytest.fixture(scope="module")
def step_limited_fmu(tmp_path_factory):
    folder = tmp_path_factory.mktemp("steplimited")
    script = folder / "steplimited_fmu.py"
    script.write_text(STEP_LIMITED.format(fmu_dir=str(ROOT / "fmu")), encoding="utf-8")
    result = snippet("""
        import sys
        sys.path.insert(0, ARGS["root"])
        import build
        definition = build.FmuDefinition("StepLimited", ARGS["script"], "flexvehicle_steplimited")
        built = build.build_fmus(ARGS["out"], definitions=[definition], ssps=(), echo=lambda line: None)
        emit(str(built[0].path))
    """, root=str(ROOT), script=str(script), out=str(folder / "out"))
    return result


ROLLBACK = """
    from flexcosim.component import FmuComponent
    from flexcosim.errors import FmuError
    from flexcosim.master import Master
    from flexcosim.recorder import Recorder
    results = {}
    for label, max_step, step, rollback in ARGS["cases"]:
        component = FmuComponent(ARGS["fmu"], "StepLimited")
        master = Master([component], [])
        try:
            master.initialize(0.0, 1.0, {"StepLimited": {"max_step": max_step}})
            component.set_value("rate", 2.0)
            recorder = Recorder(["StepLimited.x", "StepLimited.steps"], step)
            outcome = master.run(10 * step, step, recorder=recorder, rollback=rollback)
            results[label] = {"x": recorder.table()["x"].tolist(), "steps": recorder.table()["steps"].tolist(),
                              "retries": [[r.time_s, r.substeps, r.component, r.message] for r in outcome.retries],
                              "text": [str(r) for r in outcome.retries], "end": outcome.end_time_s}
        except FmuError as error:
            results[label] = {"error": str(error), "component": error.component, "call": error.call,
                              "status": error.status}
        finally:
            master.close()
    emit(results)
"""


def test_a_discarded_step_is_rolled_back_and_retried_with_sub_steps(step_limited_fmu):
    result = snippet(ROLLBACK, fmu=step_limited_fmu, cases=[
        ("retried", 0.0015, 0.004, True), ("fits", 0.0015, 0.001, True),
        ("impossible", 1e-5, 0.004, True), ("no-rollback", 0.0015, 0.004, False)])
    retried = result["retried"]
    # 4 ms steps need 4 sub-steps of 1 ms (2 ms is still too long): x = 2 t exactly as with 1 ms
    np.testing.assert_allclose(retried["x"], 2.0 * 0.004 * np.arange(11), rtol=1e-12, atol=1e-15)
    assert retried["steps"] == [4.0 * n for n in range(11)]
    assert [r[1] for r in retried["retries"]] == [2, 4] * 10
    assert [r[0] for r in retried["retries"][::2]] == pytest.approx([0.004 * n for n in range(10)], abs=1e-15)
    assert all(r[2] == "StepLimited" and "longer than max_step" in r[3] for r in retried["retries"])
    assert "retried as 4 sub-steps of 0.001 s" in retried["text"][1]
    assert retried["end"] == 0.04
    fits = result["fits"]
    assert fits["retries"] == [] and fits["steps"] == [float(n) for n in range(11)]
    np.testing.assert_allclose(fits["x"], 2.0 * 0.001 * np.arange(11), rtol=1e-12, atol=1e-15)
    impossible = result["impossible"]
    assert impossible["component"] == "StepLimited" and impossible["status"] == 2
    assert impossible["call"] == "fmi2DoStep(t = 0 s, h = 0.00025 s)"
    assert "returned fmi2Discard: step h = 0.00025 s is longer than max_step = 1e-05 s" in impossible["error"]
    assert "still failed as 16 sub-steps" in impossible["error"] and "\n" not in impossible["error"]
    assert "no rollback" in result["no-rollback"]["error"]


def test_the_time_grid_is_n_times_h_without_drift(step_limited_fmu):
    result = snippet("""
        from flexcosim.component import FmuComponent
        from flexcosim.master import Master
        from flexcosim.recorder import Recorder
        component = FmuComponent(ARGS["fmu"], "StepLimited")
        with Master([component], []) as master:
            master.initialize(0.0, 10.0, {"StepLimited": {"max_step": 1.0}})
            recorder = Recorder(["StepLimited.steps"], 1.0)
            outcome = master.run(10.0, 0.001, recorder=recorder)
            emit({"time": recorder.table()["time"].tolist(), "end": outcome.end_time_s,
                  "steps": outcome.n_steps})
    """, fmu=step_limited_fmu)
    assert result["steps"] == 10000
    assert result["end"] == 10.0                       # exactly: 10000 * 0.001, not a running sum
    assert result["time"] == [float(n) for n in range(11)]
    accumulated = 0.0
    for _ in range(10000):
        accumulated += 0.001
    assert accumulated != 10.0                         # what a running sum would have given
