"""fulcrum.World: run() gives the CLI's CSV columns bit for bit, step() the same numbers as
run(), reset and seeds are deterministic, inputs are checked, divergence is an exception."""

from __future__ import annotations

import numpy as np
import pytest

import fulcrum
from conftest import SCENES, read_csv, run_cli, same_bits


@pytest.mark.parametrize("scene_name", ["circle", "haptic-wall", "haptic-organs"])
def test_run_equals_the_cli_csv_bit_for_bit(tmp_path, fulcrum_bin, scene_name):
    path = SCENES / f"{scene_name}.toml"
    seconds = "1.5"
    cli = run_cli(fulcrum_bin, "run", str(path), "--duration", seconds, "--no-rrd", "--out", str(tmp_path))
    assert cli.returncode == 0, cli.stderr
    csv = read_csv(tmp_path / f"{scene_name}.csv")
    world = fulcrum.World(fulcrum.Scene.load(path))
    cols = world.run(float(seconds))
    assert list(cols) == list(csv) == world.columns
    for name, values in cols.items():
        if isinstance(values, list):
            assert values == csv[name], name
        else:
            assert same_bits(values, csv[name]), name


def test_step_by_step_equals_run_and_seeds_are_deterministic():
    scene = fulcrum.Scene.load(SCENES / "circle.toml")
    ran = fulcrum.World(scene, seed=7).run(0.2)
    w = fulcrum.World(scene, seed=7)
    reports = [w.step() for _ in range(200)]
    assert same_bits(np.array([r.t for r in reports]), ran["t"])
    assert same_bits(np.array([r.wrist for r in reports])[:, 0], ran["p_x"])
    assert same_bits(np.array([r.tips["raw"] for r in reports])[:, 2], ran["tip_raw_z"])
    ekf = np.array([r.fulcrum["ekf"] for r in reports])
    assert same_bits(ekf[:, 1], ran["ekf_y"])
    # reset() gives the same bits again; another seed other noise.
    w.reset()
    assert same_bits(w.run(0.2)["ekf_y"], ran["ekf_y"])
    w.reset(seed=8)
    assert not same_bits(w.run(0.2)["p_x"], ran["p_x"])


def test_step_inputs_act_and_are_checked():
    scene = fulcrum.Scene.load(SCENES / "haptic-wall.toml")
    w = fulcrum.World(scene)
    r = w.step(hand_force=[0.0, 0.0, -5.0])
    assert r.hand_phase == "external" and list(r.hand_force) == [0.0, 0.0, -5.0]
    for bad in ([np.nan, 0, 0], [1e9, 0, 0]):
        with pytest.raises(ValueError):
            w.step(hand_force=bad)
    with pytest.raises((TypeError, ValueError)):
        w.step(hand_force=[1.0, 2.0])
    c = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    start = c.step().true_wrist
    target = start + np.array([0.02, 0.0, 0.0])
    for _ in range(500):
        r = c.step(wrist_target=target)
    assert np.allclose(r.target, target)
    # The impedance controller pulls the wrist to the held target (within the body wall's pull).
    assert np.linalg.norm(r.true_wrist - target) < 5e-3, r.true_wrist - target
    with pytest.raises(ValueError):
        c.step(wrist_target=[1e6, 0, 0])


def test_run_arguments_are_checked():
    w = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    for bad in (0.0, -1.0, float("nan"), 1e300):
        with pytest.raises(ValueError, match="seconds"):
            w.run(bad)


def test_a_run_whose_columns_cannot_fit_in_memory_is_a_memory_error_before_it_starts():
    # 1e7 s at 1 kHz: 1e10 steps, terabytes of columns. Refused at once, saying what it needs,
    # and the world is untouched (no step taken).
    w = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    with pytest.raises(MemoryError, match=r"1e7.*10000000000 steps.*GB"):
        w.run(1e7)
    assert w.steps == 0
    w.run(0.01)
    assert w.steps == 10


class Exploding:
    """A body wall that returns an absurd force: the world must stop, not go on in NaN."""

    def wrench(self, s, dt):
        return [1e300, 0.0, 0.0]


def test_divergence_is_a_simulation_error_naming_step_and_quantity():
    w = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"), body_wall=Exploding())
    with pytest.raises(fulcrum.SimulationError) as e:
        w.run(1.0)
    assert e.value.step >= 1 and e.value.quantity, str(e.value)
    assert "diverged" in str(e.value)


def test_recording_to_rrd(tmp_path):
    w = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    out = tmp_path / "py.rrd"
    w.run(0.5, record=out)
    assert out.stat().st_size > 10_000
    # A folder that does not exist yet is made, as `fulcrum run --out` makes its own.
    nested = tmp_path / "new" / "folder" / "py.rrd"
    w.run(0.1, record=nested)
    assert nested.stat().st_size > 1000
    # One that cannot be made is named in the error.
    (tmp_path / "a-file").write_text("")
    with pytest.raises(OSError, match="a-file"):
        w.run(0.1, record=tmp_path / "a-file" / "py.rrd")


def test_ctrl_c_interrupts_a_run_cleanly(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    rrd = tmp_path / "cut.rrd"
    # Python turns SIGINT into KeyboardInterrupt only if SIGINT was not ignored when it started,
    # and a background job of a non-interactive shell (a CI script's `cmd &`) starts with it
    # ignored: the child sets the interactive default itself, so the test does not depend on how
    # it was launched (a cold CI run launched so hung here for its 30 s).
    script = f"""
import signal, sys, time, fulcrum
signal.signal(signal.SIGINT, signal.default_int_handler)
w = fulcrum.World(fulcrum.Scene.load({str(SCENES / 'circle.toml')!r}))
print("ready", flush=True)
t0 = time.perf_counter()
try:
    w.run(3600.0, record={str(rrd)!r})
except KeyboardInterrupt:
    print("interrupted", w.steps, flush=True)
    sys.exit(0)
print("not interrupted", flush=True)
sys.exit(3)
"""
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 0, out
    assert out.startswith("interrupted") and int(out.split()[1]) > 1000, out
    # Within the driver's check interval plus closing the recording.
    assert time.perf_counter() - sent < 5.0
    assert rrd.stat().st_size > 10_000


def test_the_gil_is_released_while_rust_runs():
    import sys
    import threading
    import time

    w = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    ticks = 0
    go, done = threading.Event(), threading.Event()

    def count():
        nonlocal ticks
        go.wait()
        while not done.is_set():
            ticks += 1
            time.sleep(0)  # gives the GIL back each tick, so this thread never blocks the other

    # A 100 s switch interval: this thread keeps the GIL unless it gives it up, and nothing here
    # does between `before` and the end of run() except the engine inside run().
    old = sys.getswitchinterval()
    t = threading.Thread(target=count)
    t.start()
    sys.setswitchinterval(100.0)
    try:
        go.set()
        before = ticks
        w.run(10.0)
        during = ticks - before
    finally:
        sys.setswitchinterval(old)
        done.set()
        t.join()
    # Held, the counter could not tick at all during the run (0); released, it ticks every few
    # microseconds of the run's ~0.2 s.
    assert during > 100, during


def test_run_says_why_it_ended_early():
    # The haptic-wall instrument pulled up with 6 N leaves the body at 0.116 s (issue 25): the
    # run ends there, and says so.
    class Pull:
        def act(self, p):
            return [0.0, -2.5, 6.0]

    world = fulcrum.World(fulcrum.Scene.load(SCENES / "haptic-wall.toml"), hand=Pull())
    cols = world.run(2.0)
    assert 100 < len(cols["t"]) < 200, len(cols["t"])
    assert world.stop is not None and world.stop.startswith("instrument out at t = 0.1"), world.stop
    assert cols["inserted"][-1] == 0.0 and cols["inserted"][0] == 1.0
    world.reset()
    assert world.stop is None
    circle = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"))
    circle.run(0.1)
    assert circle.stop is None


def test_fixtures_are_reached_by_scene_set_and_reported_per_step():
    # haptic-organs.toml's organ (a 3 cm ball bulging 5 mm above the wall on the slide's path).
    scene = fulcrum.Scene.load(SCENES / "haptic-organs.toml")
    assert scene.get("fixtures.0.name") == "organ"
    assert scene.get("fixtures.0.shape.radius") == 0.03
    scene.set("fixtures.0.shape.radius", 0.031)
    scene.set("fixtures.1.stiffness", 500)
    assert scene.get("fixtures.1.stiffness") == 500.0
    with pytest.raises(fulcrum.SceneError) as e:
        scene.set("fixtures.0.shape.radius", -1.0)
    assert e.value.field == "fixtures[0].shape.radius", str(e.value)
    with pytest.raises(fulcrum.SceneError) as e:
        scene.set("fixtures.1.name", "organ")
    assert e.value.field == "fixtures[1].name", str(e.value)
    world = fulcrum.World(scene)
    r = world.step()
    assert set(r.fixture_penetration_true) == {"organ", "vessel", "liver"}
    # At the start the tip is 5 cm above the wall: outside the organ by the distance from the
    # ball's surface (its centre 12 cm along y and 10 cm down, radius 3.1 cm).
    tip = np.asarray(r.true_tip)
    centre = np.array([0.0, 0.12, -0.1])
    assert r.fixture_penetration_true["organ"] == pytest.approx(
        0.031 - np.linalg.norm(tip - centre), abs=1e-12
    )
    assert r.fixture_penetration_estimated["organ"] is None  # no tip estimate yet
    assert np.all(r.fixture_haptic_force["vessel"] == 0.0)
    cols = world.run(20.0)
    assert max(cols["fixture_organ_penetration_true"]) > 0.0, "the slide reached the organ"
    assert np.any(np.asarray(cols["fixture_organ_haptic_force_z"]) != 0.0)
    plain = fulcrum.World(fulcrum.Scene.load(SCENES / "haptic-wall.toml")).step()
    assert plain.fixture_penetration_true == {}
    assert plain.fixture_contact_force == {}


def test_a_shaft_guard_and_a_collider_are_set_and_reported():
    # haptic-vessel.toml: a vessel guarding the shaft, a collider the true shaft touches.
    scene = fulcrum.Scene.load(SCENES / "haptic-vessel.toml")
    assert scene.get("fixtures.0.guards") == "shaft"
    assert scene.get("fixtures.0.collider.stiffness") == 500.0
    scene.set("fixtures.0.collider.stiffness", 800.0)
    scene.set("robot.instrument_radius", 0.003)
    with pytest.raises(fulcrum.SceneError) as e:
        scene.set("robot.instrument_radius", 0.5)
    assert e.value.field == "robot.instrument_radius", str(e.value)
    world = fulcrum.World(scene)
    r = world.step()
    assert set(r.fixture_contact_force) == {"vessel"}
    assert r.fixture_contact_force["vessel"].shape == (3,)
    cols = world.run(10.0)
    # The warm-up circle swings the shaft into the vessel: the true shaft touches it.
    assert max(cols["fixture_vessel_contact_penetration"]) > 0.0
    assert np.any(np.asarray(cols["fixture_vessel_contact_force_x"]) != 0.0)
