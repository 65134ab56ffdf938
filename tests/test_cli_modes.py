"""Tests of ``flexvehicle modes``: JSON output, files, table, and error exits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexvehicle.cli import main
from flexvehicle.results import read_csv
from flexvehicle.vehicle import vehicle_a

FILES = (
    "bending_modes.csv",
    "torsion_modes.csv",
    "mode_shapes.csv",
    "properties.csv",
    "mode_shapes.png",
    "properties.png",
    "summary.json",
)


def test_modes_json_output_and_files(tmp_path, capsys):
    out = tmp_path / "modes"
    code = main(["modes", "--json", "--modes", "3", "--torsion-modes", "1", "--elements", "120", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0
    result = json.loads(captured.out)  # stdout holds only the JSON object
    assert result["mass"] == pytest.approx(1099.0)
    assert result["cg_station"] == pytest.approx(5.373, abs=5e-4)
    assert result["inertia_pitch"] == pytest.approx(8672.0, abs=0.5)
    assert result["inertia_roll"] == pytest.approx(34.34375)
    np.testing.assert_allclose(result["bending_hz"], [25.85, 70.02, 131.14], rtol=3e-4)
    np.testing.assert_allclose(result["torsion_hz"], [178.7], rtol=3e-4)
    assert len(result["bending_generalized_mass"]) == 3 and len(result["torsion_generalized_inertia"]) == 1
    assert all(value > 0 for value in result["bending_generalized_mass"])
    assert result["n_elements"] == 120
    for name in FILES:
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text()) == result
    table, units = read_csv(out / "bending_modes.csv")
    np.testing.assert_allclose(table["frequency"], result["bending_hz"], rtol=1e-12)
    assert units["frequency"] == "Hz" and units["generalized_mass"] == "kg"
    shapes, units = read_csv(out / "mode_shapes.csv")
    assert shapes["station"][0] == 0.0 and shapes["station"][-1] == 10.0
    assert shapes["phi_1"][0] == pytest.approx(1.0) and shapes["theta_1"][0] == pytest.approx(1.0)
    assert units["dphi_ds_1"] == "1/m"
    properties, units = read_csv(out / "properties.csv")
    vehicle = vehicle_a()
    np.testing.assert_allclose(properties["mass_per_length"], vehicle.mass_per_length(properties["station"]))
    assert set(properties.dtype.names) >= {"lift_shape_nose", "lift_shape_fins"}


def test_modes_table_output(tmp_path, capsys):
    vehicle_file = tmp_path / "vehicle.json"
    vehicle_file.write_text(json.dumps(vehicle_a().to_dict()))
    code = main(
        ["modes", "--vehicle", str(vehicle_file), "--modes", "2", "--torsion-modes", "1",
         "--stiffness-scale", "4.0", "--out", str(tmp_path / "m")]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert "1099.000 kg" in text
    assert "51.691" in text  # 2 x 25.8453 Hz: frequencies scale with the square root of the scale
    assert "357.415" in text  # 2 x 178.708 Hz


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--vehicle", "no_such_vehicle.json"], "not found"),
        (["--modes", "-1"], "--modes -1: must be >= 0"),
        (["--elements", "2"], "--elements 2: must be within 10..1000"),
        (["--stiffness-scale", "0"], "--stiffness-scale 0: must be positive"),
    ],
)
def test_modes_bad_input_exits_2_with_one_line(tmp_path, capsys, arguments, message):
    out = tmp_path / "modes"
    code = main(["modes", "--json", "--out", str(out)] + arguments)
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexvehicle modes: error:")
    assert message in lines[0]
    assert not out.exists()


def test_modes_invalid_vehicle_field_names_the_field(tmp_path, capsys):
    data = vehicle_a().to_dict()
    data["properties"]["segments"][2]["bending_stiffness_n_m2"] = -5.0
    vehicle_file = tmp_path / "bad.json"
    vehicle_file.write_text(json.dumps(data))
    code = main(["modes", "--vehicle", str(vehicle_file), "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err
    assert code == 2
    assert "segments[2].bending_stiffness_n_m2" in err and "-5.0" in err
