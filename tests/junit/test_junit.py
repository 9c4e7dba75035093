"""`fulcrum test --junit` read by an independent JUnit reader (junitparser): the repository's
scenes pass case by case, and a failing, an erroring and a passing scene come out as a failure
(with the value in its message), an error and a pass."""

import os
import pathlib
import subprocess
import sys
import tomllib

import pytest
from check_junit import expected_cases, read

ROOT = pathlib.Path(__file__).resolve().parents[2]


# Here, not in a conftest.py: pytest runs this folder with crates/fulcrum-py/tests, whose test
# modules import from their own `conftest`, and two modules of that name would collide.
@pytest.fixture(scope="session")
def fulcrum_bin():
    """The CLI of the same build (tests/python sets FULCRUM_BIN)."""
    path = os.environ.get("FULCRUM_BIN")
    if not path or not pathlib.Path(path).exists():
        pytest.skip("FULCRUM_BIN is not set to the fulcrum binary (run through tests/python)")
    return path


def fulcrum_test(fulcrum_bin, *args):
    return subprocess.run([fulcrum_bin, "test", *map(str, args)], capture_output=True, text=True)


def test_the_scenes_report_one_passing_case_per_expectation(fulcrum_bin, tmp_path):
    report = tmp_path / "report.xml"
    done = fulcrum_test(fulcrum_bin, ROOT / "scenes", "--junit", report)
    assert done.returncode == 0, done.stdout + done.stderr
    xml, suites = read(report)
    wanted = expected_cases(ROOT / "scenes")
    assert {n: len(c) for n, c in suites.items()} == wanted
    assert xml.tests == sum(wanted.values()) and xml.failures == 0 and xml.errors == 0
    assert all(kind is None for rows in suites.values() for _, kind, _ in rows)


def scene(folder, name, expect):
    """circle.toml as `name`, 2 s, with `expect` instead of its own expectations."""
    text = (ROOT / "scenes" / "circle.toml").read_text()
    body = text.split("[[expect]]")[0]  # the expectations come last in circle.toml
    body = body.replace('"../urdf/achilles.urdf"', '"' + str(ROOT / "urdf" / "achilles.urdf") + '"')
    body = body.replace("duration = 10.0", "duration = 2.0")
    path = folder / f"{name}.toml"
    path.write_text(body + expect)
    tomllib.loads(path.read_text())  # valid TOML
    return path


def test_a_failure_an_error_and_a_pass_as_junit_readers_see_them(fulcrum_bin, tmp_path):
    ekf = '[[expect]]\nquantity = "fulcrum_error"\nestimator = "ekf"\nbelow = '
    scene(tmp_path, "good", ekf + "0.01\n")
    scene(tmp_path, "bad", ekf + "1e-6\n")
    scene(tmp_path, "broken", '[[expect]]\nquantity = "fulcrum_eror"\nestimator = "ekf"\n')
    report = tmp_path / "out" / "report.xml"
    done = fulcrum_test(fulcrum_bin, tmp_path, "--junit", report)
    # An error (a scene that cannot run) wins over a failure: exit 1, not 3.
    assert done.returncode == 1, done.stdout + done.stderr
    xml, suites = read(report)
    assert (xml.tests, xml.failures, xml.errors) == (3, 1, 1)
    (name, kind, message), = suites["bad"]
    assert (name, kind) == ("mean fulcrum_error_m of ekf", "Failure")
    assert message.startswith("mean fulcrum_error_m of ekf = ") and "must be < 0.001 mm" in message
    value_mm = float(message.split(" = ")[1].split(" mm")[0])
    assert 0.01 < value_mm < 5.0, message
    (name, kind, message), = suites["broken"]
    assert (name, kind) == ("run", "Error")
    assert 'expect[0].quantity = "fulcrum_eror"' in message
    (name, kind, _), = suites["good"]
    assert kind is None


if __name__ == "__main__":
    sys.exit(subprocess.call([sys.executable, "-m", "pytest", __file__]))
