"""fulcrum.Scene: load, set by dotted path with `fulcrum sweep --set`'s checks, TOML round
trip, and errors as SceneError with file, field and value and the CLI's message."""

from __future__ import annotations

import math

import pytest

import fulcrum
from conftest import SCENES, run_cli


def test_load_get_set_and_round_trip(tmp_path):
    s = fulcrum.Scene.load(SCENES / "circle.toml")
    assert s.name == "circle" and s.dt == 0.001
    assert s.get("body_wall.lateral.stiffness") == 2000.0
    s.set("body_wall.lateral.stiffness", 5000)  # an int widens to the float the scene holds
    assert s.get("body_wall.lateral.stiffness") == 5000.0
    s.set("estimators.dong.0.buffer_len", 100)
    assert s.get("estimators.dong.0.buffer_len") == 100
    again = fulcrum.Scene.from_toml(s.to_toml(), SCENES / "circle.toml")
    assert again.to_toml() == s.to_toml()


@pytest.mark.parametrize(
    "path, value, field, needle",
    [
        ("body_wall.lateral.stiffnes", 1.0, "body_wall.lateral.stiffnes", "a path that exists"),
        ("dt", math.nan, "dt", "dt = NaN is invalid: it must be in [1e-6, 0.1] s"),
        ("dt", 1e-300, "dt", "[1e-6, 0.1] s"),
        ("estimators.dong.0.buffer_len", 2**40, "estimators.dong[0].buffer_len", "at most 1e9"),
        ("estimators.dong.0.buffer_len", 2_000_000, "estimators.dong[0].buffer_len", "2000000"),
    ],
)
def test_a_bad_value_is_a_scene_error_naming_file_field_and_value(path, value, field, needle):
    s = fulcrum.Scene.load(SCENES / "circle.toml")
    before = s.to_toml()
    with pytest.raises(fulcrum.SceneError) as e:
        s.set(path, value)
    assert isinstance(e.value, ValueError)
    assert e.value.file.endswith("circle.toml")
    assert e.value.field == field, str(e.value)
    assert needle in str(e.value), str(e.value)
    assert s.to_toml() == before, "a refused set leaves the scene unchanged"


def test_a_wrong_type_is_a_type_error_with_the_clis_words():
    s = fulcrum.Scene.load(SCENES / "circle.toml")
    with pytest.raises(TypeError):
        s.set("dt", [0.001])
    with pytest.raises(TypeError, match=r"buffer_len = 2.5 is invalid: it must be an integer"):
        s.set("estimators.dong.0.buffer_len", 2.5)
    # Text is not a number, and the message shows it as text.
    with pytest.raises(TypeError, match=r'stiffness = "2000" is invalid: it must be a number'):
        s.set("body_wall.lateral.stiffness", "2000")


def test_an_integer_beyond_tomls_is_a_value_error_naming_the_path():
    s = fulcrum.Scene.load(SCENES / "circle.toml")
    with pytest.raises(ValueError, match=r"seed = 9223372036854775808 is invalid: it must be an integer in"):
        s.set("seed", 2**63)
    s.set("seed", 2**63 - 1)
    assert s.get("seed") == 2**63 - 1


def test_estimator_parameters_are_value_errors_in_the_tables_words():
    with pytest.raises(ValueError, match=r"angle_measurement_std_deg = -1 is invalid"):
        fulcrum.Ekf(angle_measurement_std_deg=-1.0)
    with pytest.raises(ValueError, match=r"buffer_len = 0 is invalid"):
        fulcrum.DongLeastSquares(buffer_len=0)
    with pytest.raises(ValueError) as e:
        fulcrum.Refinement(gain=math.nan)
    assert str(e.value) == "gain = NaN is invalid: it must be in (0, 1)", str(e.value)


def test_the_message_is_the_clis(tmp_path, fulcrum_bin):
    text = "dt = 1e-300\n" + (SCENES / "circle.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('urdf = "../urdf/', f'urdf = "{SCENES.parent}/urdf/'))
    with pytest.raises(fulcrum.SceneError) as e:
        fulcrum.Scene.load(bad)
    assert e.value.field == "dt" and e.value.value == "1e-300"
    cli = run_cli(fulcrum_bin, "check-scene", str(bad))
    assert cli.returncode == 1
    assert str(e.value) in cli.stderr, (str(e.value), cli.stderr)


def test_a_missing_file_is_a_scene_error(tmp_path):
    with pytest.raises(fulcrum.SceneError) as e:
        fulcrum.Scene.load(tmp_path / "nope.toml")
    assert e.value.file.endswith("nope.toml") and e.value.field is None
