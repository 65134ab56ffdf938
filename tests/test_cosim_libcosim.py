"""build/VehicleA.ssp in a second SSP host, libcosim (libcosimpy), against flexcosim.

libcosim reads the SSD itself (its own parser: connectors, connections, and the first
parameter binding of each component, i.e. the elastic scenario A), applies the bindings,
and runs its fixed-step algorithm: all components step in parallel from the outputs of the
previous step, with N propagation passes in initialization mode -- what flexcosim's Jacobi mode
does. The two agree to round-off (libcosim counts time in integer nanoseconds, so its step
sizes differ from flexcosim's in the last bits). Gauss-Seidel, which evaluates the atmosphere
at the current altitude, is visibly different, so the comparison can tell them apart.
"""

import textwrap

import pytest

from fmu_support import edited_ssp_dir, run_snippet

OUTPUTS = ["alpha", "beta", "q", "r", "mach", "zeta_1", "eta_1", "gamma_1", "altitude", "dynamic_pressure"]
STOP_S = 0.5
#: Outputs that depend on the FMU's current inputs (the rest are functions of the state).
INPUT_DEPENDENT = ("mach", "dynamic_pressure")

LIBCOSIM = """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ARGS["ssp"], step_size=int(1e6))   # 1 ms in ns
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    vehicle = index["FlexibleVehicle"]
    references = {v.name.decode(): v.reference for v in execution.slave_variables(vehicle)}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    execution.simulate_until(target_time=int(ARGS["stop"] * 1e9))
    values = observer.last_real_values(vehicle, [references[n] for n in ARGS["outputs"]])
    stiffness = observer.last_real_values(vehicle, [references["stiffness_scale"]])[0]
    elastic = observer.last_boolean_values(vehicle, [references["elastic"]])[0]
    modes = observer.last_integer_values(vehicle, [references["n_bending_modes"]])[0]
    emit({"values": dict(zip(ARGS["outputs"], values)), "elastic": elastic, "modes": modes,
          "stiffness_scale": stiffness, "components": sorted(index)})
"""

FLEXCOSIM = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    results = {}
    with read_system(ARGS["ssp"]) as system:
        for algorithm in ("jacobi", "gauss-seidel"):
            run = run_system(system, None, stop_s=ARGS["stop"], step_s=1e-3, algorithm=algorithm,
                             record=["FlexibleVehicle." + n for n in ARGS["outputs"]])
            results[algorithm] = {n: float(run.table[n][-1]) for n in ARGS["outputs"]}
    emit(results)
"""


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=300)


def shared_runs(shared_results, ssp):
    """:data:`LIBCOSIM` and :data:`FLEXCOSIM` of the system file ``ssp`` to :data:`STOP_S`, once per
    session (tests/shared_results.snippet_result): (libcosim's result, flexcosim's)."""
    from shared_results import snippet_result

    args = {"ssp": str(ssp), "stop": STOP_S, "outputs": OUTPUTS}
    return tuple(snippet_result(shared_results, textwrap.dedent(code), args) for code in (LIBCOSIM, FLEXCOSIM))


@pytest.mark.parametrize("variant", ["as built", "stiffness_scale 0.8 in the .ssv"])
def test_the_ssp_runs_in_libcosim_like_flexcosim_jacobi(fmu_provider, tmp_path, variant, shared_results):
    ssp = fmu_provider.ssp_path()
    stiffness = 1.0
    if variant != "as built":   # an SSD directory, which both hosts read too
        stiffness = 0.8
        ssp = edited_ssp_dir(ssp, tmp_path / "system", {"VehicleA_elastic.ssv": [
            ('name="stiffness_scale" description="factor on EI and GJ"><ssv:Real value="1.0"',
             'name="stiffness_scale" description="factor on EI and GJ"><ssv:Real value="0.8"')]})
    if variant == "as built":   # the same two runs test_native_libcosim.py reads (tests/shared_results.py)
        libcosim, flexcosim = shared_runs(shared_results, ssp)
    else:
        libcosim = snippet(LIBCOSIM, ssp=str(ssp), stop=STOP_S, outputs=OUTPUTS)
        flexcosim = snippet(FLEXCOSIM, ssp=str(ssp), stop=STOP_S, outputs=OUTPUTS)
    assert libcosim["components"] == ["FlexibleVehicle", "ThrustAtmosphere"]
    assert libcosim["elastic"] is True and libcosim["modes"] == 3     # the SSD's binding applied
    assert libcosim["stiffness_scale"] == stiffness
    for name in OUTPUTS:
        if name in INPUT_DEPENDENT:
            continue
        assert libcosim["values"][name] == pytest.approx(flexcosim["jacobi"][name], rel=1e-10, abs=1e-15), name
    # mach and dynamic_pressure depend on the inputs set at the communication point (declared in
    # ModelStructure): libcosim's observer reads them before its transfer sets the new speed of
    # sound and density, flexcosim records after its exchange; the difference is the atmosphere's
    # change over one step (measured 5e-8 relative), far below the Jacobi / Gauss-Seidel gap
    for name in INPUT_DEPENDENT:
        difference = abs(libcosim["values"][name] / flexcosim["jacobi"][name] - 1.0)
        assert 0.0 < difference < 1e-6, name
    # the comparison tells the two orderings apart: Gauss-Seidel differs from Jacobi by far more
    # than libcosim differs from Jacobi
    for name in ("alpha", "beta", "q", "zeta_1"):
        jacobi, gauss_seidel = flexcosim["jacobi"][name], flexcosim["gauss-seidel"][name]
        assert abs(jacobi - gauss_seidel) > 1e-8 * abs(gauss_seidel), name
        assert abs(jacobi - gauss_seidel) > 1e3 * abs(libcosim["values"][name] - jacobi), name
    assert libcosim["values"]["zeta_1"] != 0.0 and libcosim["values"]["eta_1"] != 0.0   # elastic
