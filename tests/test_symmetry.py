"""Aerodynamic symmetry (flexvehicle.symmetry): the parity rules against the equations of motion's
own force and moment conventions, vehicle A's printed models (what breaks the body-plane symmetry,
and the diagonal symmetry they have instead), the shipped symmetric variant, fits restricted to
symmetric candidates, the command lines, and the stability figures of the symmetric variant.

``flexvehicle fit`` runs in this process (tests/cli_support.py's :func:`run_cli`, the same exit
code and output as a subprocess); ``python -m flexvehicle.symmetry`` in a subprocess (its own
module entry), and the FMU in a snippet (tests/fmu_support.py).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from flexvehicle.aero import AeroModel, vehicle_a_model, vehicle_a_model_path
from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.ganam import fit
from flexvehicle.ganam.dataio import CsvTable, fit_columns
from flexvehicle.symmetry import (broken_planes, check_model_set, symmetric_fit, symmetric_variant,
                                  vehicle_a_symmetric_model, vehicle_a_symmetric_model_path)

from cli_support import run_cli
from fmu_support import ROOT

INPUTS = ["alpha", "beta", "mach"]
AIR = FlightInputs(0.0, False, 1.1117, 336.43)
PRINTED_BREAKING = {"CY": ["alpha"], "CN": ["beta"], "Cl": ["alpha^2", "beta^2"], "Cm": ["beta"], "Cn": ["alpha"]}


def test_parity_rules_of_single_terms():
    assert broken_planes("CN", (1, 0, 1), INPUTS) == ()
    assert broken_planes("CN", (1, 2, 0), INPUTS) == ()                    # alpha*beta^2
    assert broken_planes("CN", (2, 0, 0), INPUTS) == ("x-y plane",)        # even in alpha
    assert broken_planes("CN", (0, 1, 0), INPUTS) == ("x-z plane", "x-y plane")
    assert broken_planes("CY", (0, 1, 2), INPUTS) == () and broken_planes("Cn", (2, 1, 0), INPUTS) == ()
    assert broken_planes("CA", (0, 2, 1), INPUTS) == () and broken_planes("CA", (1, 0, 0), INPUTS) == ("x-y plane",)
    assert broken_planes("Cl", (1, 1, 1), INPUTS) == ()                    # alpha*beta*mach
    assert broken_planes("Cl", (0, 0, 0), INPUTS) == ("x-z plane", "x-y plane")
    assert broken_planes("Cm", (0, 1, 0), INPUTS, "none") == ()
    with pytest.raises(InputError, match="no known parity for the coefficient 'CL'"):
        broken_planes("CL", (1, 0, 0), INPUTS)
    with pytest.raises(InputError, match="no known parity for the variable 'flap'"):
        broken_planes("Cm", (1, 1), ["alpha", "flap"])
    assert broken_planes("Cm", (0, 1), ["alpha", "elevator"]) == ()          # like fin_pitch


def aero_loads(aero, alpha_deg, beta_deg, mach=3.0):
    """Global aerodynamic forces and moments of the rigid vehicle at (alpha, beta) [N, N m]."""
    model = build_model(None, aero, ModelOptions(elastic=False))
    state = model.initial_state(InitialConditions(mach=mach, alpha_rad=np.radians(alpha_deg),
                                                  beta_rad=np.radians(beta_deg)), AIR.speed_of_sound_m_s)
    outputs = model.outputs(state, AIR)
    return np.array([outputs[f"aero_{kind}_{axis}"] for kind in ("force", "moment") for axis in "xyz"])


#: Signs of (Fx, Fy, Fz, Mx, My, Mz) under the reflections in the x-z plane (y -> -y) and the
#: x-y plane (z -> -z): forces are vectors, moments pseudo-vectors.
MIRROR_XZ = np.array([1, -1, 1, -1, 1, -1])
MIRROR_XY = np.array([1, 1, -1, -1, -1, 1])


@pytest.mark.parametrize("alpha_deg, beta_deg", [(2.0, 3.0), (-4.0, 1.5)])
def test_the_symmetric_variant_gives_mirror_image_loads_and_the_printed_set_does_not(alpha_deg, beta_deg):
    """The parity table agrees with the force and moment conventions of the equations of motion."""
    for aero, symmetric in ((vehicle_a_symmetric_model(), True), (vehicle_a_model(), False)):
        loads = aero_loads(aero, alpha_deg, beta_deg)
        scale = np.max(np.abs(loads))
        for mirrored, signs in ((aero_loads(aero, alpha_deg, -beta_deg), MIRROR_XZ),
                                (aero_loads(aero, -alpha_deg, beta_deg), MIRROR_XY)):
            error = np.max(np.abs(mirrored - signs * loads)) / scale
            assert (error < 1e-12) == symmetric, (symmetric, error)


def test_what_breaks_the_symmetry_of_the_printed_models():
    violations = check_model_set(vehicle_a_model_path(), "cruciform")
    found = {key: [v.term for v in items] for key, items in violations.items() if items}
    assert found == PRINTED_BREAKING
    cm_beta = violations["Cm"][0]
    assert cm_beta.coefficient == 13.2895 and cm_beta.planes == ("x-z plane", "x-y plane")
    assert cm_beta.max_contribution == pytest.approx(13.2895 * np.radians(6.0), rel=1e-12)


def test_the_printed_models_are_symmetric_about_the_diagonal_planes():
    """CY(a, b) = -CN(b, a), Cm(a, b) = -Cn(b, a), Cl(a, b) = -Cl(b, a), CA(a, b) = CA(b, a),
    and CN(a, b) = CY(-b, -a), Cm(a, b) = Cn(-b, -a), Cl(a, b) = -Cl(-b, -a)."""
    aero = vehicle_a_model()
    rng = np.random.default_rng(7)
    a, b, m = rng.uniform(-0.1, 0.1, 40), rng.uniform(-0.1, 0.1, 40), rng.uniform(1.5, 4.9, 40)

    def c(key, alpha, beta):
        return aero.models[key].predict({"alpha": alpha, "beta": beta, "mach": m})

    for left, right in ((c("CY", a, b), -c("CN", b, a)), (c("Cm", a, b), -c("Cn", b, a)),
                        (c("Cl", a, b), -c("Cl", b, a)), (c("CA_motor_on", a, b), c("CA_motor_on", b, a)),
                        (c("CN", a, b), c("CY", -b, -a)), (c("Cm", a, b), c("Cn", -b, -a)),
                        (c("Cl", a, b), -c("Cl", -b, -a))):
        np.testing.assert_allclose(left, right, rtol=0, atol=1e-14)
    assert np.max(np.abs(c("Cl", a, b) + c("Cl", a, -b))) > 1e-3      # but not about the body planes


def test_the_shipped_symmetric_variant():
    shipped = vehicle_a_symmetric_model()
    made = symmetric_variant(vehicle_a_model(), "cruciform")
    assert shipped.to_dict()["models"] == made.to_dict()["models"]
    assert not any(check_model_set(vehicle_a_symmetric_model_path()).values())
    printed = vehicle_a_model()
    for key, model in shipped.models.items():
        kept = dict(zip(model.terms, model.coefficients))
        original = dict(zip(printed.models[key].terms, printed.models[key].coefficients))
        assert set(original) - set(kept) == set(PRINTED_BREAKING.get(key, []))
        assert all(original[term] == value for term, value in kept.items())      # not refitted
    assert shipped.coefficients(0.03, 0.02, 3.0, True)[3] == 0.0                # Cl = 0


@pytest.fixture(scope="module")
def synthetic():
    table = CsvTable(ROOT / "examples" / "vehicle_a_synthetic_aero.csv")
    data, inputs, units = fit_columns(table, ["alpha_deg", "beta_deg", "mach"], ["CA", "CY", "CN", "Cl", "Cm", "Cn"])
    return data, inputs


#: Terms of degree <= 3 in (alpha, beta, mach) with the parity of each coefficient, counted by
#: hand: CN, Cm: alpha, alpha*mach, alpha^3, alpha*beta^2, alpha*mach^2; CA: 1, mach, mach^2,
#: mach^3, alpha^2, beta^2, alpha^2*mach, beta^2*mach; Cl: alpha*beta, alpha*beta*mach.
SYMMETRIC_CANDIDATES = {"CA": 8, "CY": 5, "CN": 5, "Cl": 2, "Cm": 5, "Cn": 5}


def test_a_symmetric_fit_has_only_conforming_candidates(synthetic):
    data, inputs = synthetic
    for response, count in SYMMETRIC_CANDIDATES.items():
        free = fit(data, response, inputs)
        model = symmetric_fit(data, response, inputs, "cruciform")
        assert model.settings["n_candidates"] == count and model.settings["symmetry"] == "cruciform"
        assert len(model.table) == count
        assert all(not broken_planes(response, e, inputs) for e in model.exponents)
        assert model.settings["exclude"] == [] and len(model.settings["symmetry_excluded"]) == 20 - count
        # the database has the printed cross terms: dropping them costs fit error where they exist
        worse = model.statistics["residual_rms"] / free.statistics["residual_rms"]
        assert (worse > 5.0) == (response in PRINTED_BREAKING), (response, worse)


def test_symmetry_options_are_checked(synthetic):
    data, inputs = synthetic
    with pytest.raises(InputError, match="include: term 'beta' breaks the cruciform symmetry of Cm"):
        symmetric_fit(data, "Cm", inputs, "cruciform", include=["beta"])
    with pytest.raises(InputError, match="symmetry 'planar' must be one of none, cruciform"):
        symmetric_fit(data, "Cm", inputs, "planar")
    with pytest.raises(InputError, match="no candidate term of Cl conforms"):
        symmetric_fit(data, "Cl", inputs, "cruciform", max_order=1)


def run(*args):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=300)


def flexvehicle(*args):
    return run_cli("flexvehicle", *args, cwd=ROOT)


def test_fit_command_restricts_and_reports(tmp_path):
    data = ROOT / "examples" / "vehicle_a_synthetic_aero.csv"
    # in this process (tests/cli_support.py: the subprocess's exit code and output); the fit
    # command's own subprocess runs are in test_cli_hardening.py and test_docs.py
    common = ["fit", data, "--inputs", "alpha_deg,beta_deg,mach", "--responses", "Cm,Cl"]
    checked = flexvehicle(*common, "--check-symmetry", "cruciform", "--out", tmp_path / "check")
    assert checked.returncode == 0, checked.stderr
    assert "cruciform symmetry: broken by beta (x-z plane and x-y plane)" in checked.stdout
    assert "broken by alpha^2 (x-z plane and x-y plane), beta^2 (x-z plane and x-y plane)" in checked.stdout
    restricted = flexvehicle(*common, "--symmetry", "cruciform", "--json", "--out", tmp_path / "sym")
    assert restricted.returncode == 0, restricted.stderr
    report = json.loads(restricted.stdout)["responses"]
    assert report["Cm"]["terms"] == ["alpha", "alpha*mach"]
    assert report["Cm"]["symmetry"] == {"checked": "cruciform", "breaking_terms": []}
    saved = json.loads((tmp_path / "sym" / "Cm_model.json").read_text())
    assert saved["settings"]["symmetry"] == "cruciform" and saved["settings"]["n_candidates"] == 5
    held_out = flexvehicle(*common, "--symmetry", "cruciform", "--holdout", "0.2", "--out", tmp_path / "held")
    assert held_out.returncode == 0, held_out.stderr
    assert "full candidate model (5 terms)" in held_out.stdout           # Cm's conforming candidates
    assert "full candidate model (2 terms)" in held_out.stdout           # Cl's
    bad = flexvehicle(*common, "--symmetry", "cruciform", "--include", "beta", "--out", tmp_path / "bad")
    assert bad.returncode == 2 and not (tmp_path / "bad").exists()
    assert "breaks the cruciform symmetry of Cm" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_check_command_on_model_files(tmp_path):
    printed = run("-m", "flexvehicle.symmetry", vehicle_a_model_path())
    assert printed.returncode == 1 and len(printed.stdout.splitlines()) == 6
    assert "Cm: +13.2895 beta breaks the symmetry about the x-z plane and the x-y plane" in printed.stdout
    shipped = run("-m", "flexvehicle.symmetry", vehicle_a_symmetric_model_path(), "--json")
    assert shipped.returncode == 0 and not any(json.loads(shipped.stdout).values())
    single = tmp_path / "cm.json"
    single.write_text(json.dumps(vehicle_a_model().models["Cm"].to_dict()))
    one = run("-m", "flexvehicle.symmetry", single)
    assert one.returncode == 1 and one.stdout.startswith("Cm: +13.2895 beta")
    missing = run("-m", "flexvehicle.symmetry", tmp_path / "none.json")
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1


def test_table9_of_the_symmetric_variant():
    """Without cross-derivatives the coupled and single-plane quasi-static figures coincide, and
    the rigid vehicle loses static stability where Cm_alpha = -105.8426 + 23.52 M vanishes."""
    from flexvehicle.stability.table9 import table9

    symmetric = table9(aero=vehicle_a_symmetric_model(), methods=("quasi_static",))
    printed = table9(methods=("quasi_static",))
    assert symmetric.q_div["quasi_static"] == pytest.approx(symmetric.q_div["single_plane"], rel=1e-9)
    assert symmetric.q_div["quasi_static"] == pytest.approx(printed.q_div["single_plane"], rel=1e-9)
    assert symmetric.q_div["quasi_static"] == pytest.approx(2.02e6, rel=0.01)          # SPEC section 6
    assert symmetric.q_div["quasi_static"] > 1.9 * printed.q_div["quasi_static"]
    assert symmetric.rigid_coupled_stability_lost_mach == pytest.approx(105.8426 / 23.52, rel=1e-4)
    assert printed.rigid_coupled_stability_lost_mach == pytest.approx(3.935, abs=1e-3)
    assert symmetric.rigid_static_margin == printed.rigid_static_margin          # 2.115 D either way


def test_the_vehicle_fmu_flies_the_symmetric_variant_through_aero_model_file(fmu_provider):
    import textwrap

    from fmu_support import run_snippet

    code = textwrap.dedent("""
        results = {}
        for label, path in (("printed", ""), ("symmetric", ARGS["symmetric"])):
            driver = FmuDriver(ARGS["fmu"], instance_name=label)
            status = driver.initialize(parameters={"aero_model_file": path})
            results[label] = {"status": status, **driver.get_many(
                ["dynamic_pressure", "mach", "alpha", "beta", "aero_force_y", "aero_force_z", "aero_moment_y",
                 "aero_moment_z"])}
            driver.close()
        emit(results)
    """)
    results = run_snippet(code, {"fmu": str(fmu_provider.path("FlexibleVehicle")),
                                 "symmetric": str(vehicle_a_symmetric_model_path())}, timeout=300)
    for label, aero in (("printed", vehicle_a_model()), ("symmetric", vehicle_a_symmetric_model())):
        out = results[label]
        assert out["status"] == 0
        ca, cy, cn, cl, cm, cn_yaw = aero.coefficients(out["alpha"], out["beta"], out["mach"], False)
        qs = out["dynamic_pressure"] * np.pi * 0.5 ** 2 / 4
        assert out["aero_force_y"] == pytest.approx(qs * cy, rel=1e-12)
        assert out["aero_force_z"] == pytest.approx(-qs * cn, rel=1e-12)
        assert out["aero_moment_y"] == pytest.approx(qs * 0.5 * cm, rel=1e-12)
        assert out["aero_moment_z"] == pytest.approx(qs * 0.5 * cn_yaw, rel=1e-12)
    # scenario A's beta0 = 0.5 deg gives the printed model's Cm_beta moment; the variant has none
    difference = results["printed"]["aero_moment_y"] - results["symmetric"]["aero_moment_y"]
    qs = results["printed"]["dynamic_pressure"] * np.pi * 0.5 ** 2 / 4
    assert difference == pytest.approx(qs * 0.5 * 13.2895 * np.radians(0.5), rel=1e-9)
