"""Vehicle: defaults, dict (nested and flat) / TOML / file round trips, validation messages."""

import copy
import pickle
import subprocess

import pytest

import brakeblend as bb
from conftest import run_cli


def test_default_matches_the_cli_default_file(cli, tmp_path):
    v = bb.Vehicle.default()
    assert v == bb.Vehicle() and v.mass_kg == 1928.0 and v["body.mass_kg"] == 1928.0
    # The CLI's printed default file, loaded by the package, is the same car.
    text = run_cli(cli, "vehicle", "--print-default").stdout
    assert text == bb.Vehicle.default_toml()
    f = tmp_path / "default.toml"
    f.write_text(text)
    assert bb.Vehicle.from_file(f) == v
    # `vehicle --check` prints every resolved value: to_toml gives the same text.
    assert run_cli(cli, "vehicle", "--check", f).stdout == v.to_toml()


def test_nested_and_flat_dicts_round_trip():
    v = bb.Vehicle.from_dict({"body.mass_kg": 1500.0, "motor": {"regen_peak_torque_nm": 120}})
    assert v.mass_kg == 1500.0 and v.regen_peak_torque_nm == 120.0
    nested = v.to_dict()
    flat = v.to_dict(flat=True)
    assert nested["body"]["mass_kg"] == 1500.0 and flat["body.mass_kg"] == 1500.0
    assert all("." in k for k in flat) and len(flat) > 50
    assert bb.Vehicle.from_dict(nested) == v
    assert bb.Vehicle.from_dict(flat) == v
    assert bb.flatten(nested) == flat
    # Partial dicts are over the defaults, as a partial TOML file is.
    assert bb.Vehicle.from_dict({}) == bb.Vehicle.default()
    assert bb.Vehicle.from_dict({"roads.wet.d": 0.7})["roads.wet.d"] == 0.7
    assert bb.Vehicle.from_dict({"roads.wet.d": 0.7})["roads.wet.b"] == bb.Vehicle()["roads.wet.b"]
    # with_values keeps the rest of this vehicle.
    w = v.with_values({"body.grade_pct": 2.0})
    assert w.mass_kg == 1500.0 and w["body.grade_pct"] == 2.0 and v["body.grade_pct"] == 0.0


def test_file_and_toml_round_trip(tmp_path, cli):
    v = bb.Vehicle.from_dict({"body.mass_kg": 1700.0, "battery.capacity_ah": 80.0})
    f = tmp_path / "car.toml"
    v.to_file(f)
    back = bb.Vehicle.from_file(f)
    assert back == v and back.source == str(f)
    assert bb.Vehicle.from_toml(v.to_toml()) == v
    # The CLI reads the file the package wrote, and resolves it to the same values.
    assert run_cli(cli, "vehicle", "--check", f).stdout == v.to_toml()


def test_copy_and_pickle_keep_the_car():
    v = bb.Vehicle.from_dict({"body.mass_kg": 1600.0})
    for other in (v.copy(), copy.copy(v), copy.deepcopy(v), pickle.loads(pickle.dumps(v))):
        assert other == v and other.hash == v.hash and other.to_dict() == v.to_dict()


def test_a_negative_mass_is_a_value_error_naming_the_key(tmp_path, cli):
    with pytest.raises(ValueError, match=r"body\.mass_kg"):
        bb.Vehicle.from_dict({"body.mass_kg": -1928.0})
    with pytest.raises(ValueError, match=r"body\.mass_kg"):
        bb.Vehicle.default().with_values({"body": {"mass_kg": float("nan")}})
    with pytest.raises(ValueError, match="mass"):
        bb.Vehicle.from_dict({"body.mass": 1.0})
    with pytest.raises(ValueError):
        bb.Vehicle.from_dict({"brakes.front_share": 1.2})
    # From a file: exactly the message the CLI prints after "error: ".
    f = tmp_path / "neg.toml"
    f.write_text("[body]\nmass_kg = -1928.0\n")
    with pytest.raises(ValueError) as e:
        bb.Vehicle.from_file(f)
    p = subprocess.run([str(cli), "vehicle", "--check", str(f)], capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip() == f"error: {e.value}"
    assert "body.mass_kg" in str(e.value) and "neg.toml:2" in str(e.value)


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        bb.Vehicle.from_file(tmp_path / "nope.toml")
    with pytest.raises(OSError):
        bb.Vehicle.from_file(str(tmp_path / "nope.toml"))


def test_bad_types_are_type_errors():
    with pytest.raises(TypeError):
        bb.Vehicle.from_dict([1, 2])
    with pytest.raises(KeyError):
        bb.Vehicle()["body.nope"]
