"""The live hand's two-way protocol closed by a virtual person in another process than the world:
`fulcrum run scenes/haptic-live.toml --realtime` (the CLI) and `fulcrum.live.run_person` (this
process) over loopback, against the same person run in-process as a Python hand."""

from __future__ import annotations

import re
import socket
import subprocess

import numpy as np
import pytest

import fulcrum
from conftest import REPO, SCENES, read_csv
from fulcrum import live

SECONDS = 10.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def live_scene(tmp_path, port: int):
    """scenes/haptic-live.toml listening on `port`, beside the repository's URDF."""
    (tmp_path / "scenes").mkdir()
    (tmp_path / "urdf").symlink_to(REPO / "urdf")
    path = tmp_path / "scenes" / "haptic-live.toml"
    text = (SCENES / "haptic-live.toml").read_text()
    assert '"127.0.0.1:7070"' in text
    path.write_text(text.replace('"127.0.0.1:7070"', f'"127.0.0.1:{port}"'))
    return path


class InProcessPerson:
    """The same virtual person as a Python hand: its device coupled to the handle by the scene's
    spring-damper computed here, the reaction felt on the next step, no network."""

    def __init__(self, k: float, b: float):
        self.k, self.b = k, b
        self.person = None
        self.goal = None
        self.felt = (0.0, 0.0, 0.0)
        self.t0 = None

    def act(self, p):
        if self.person is None:
            self.person = live.VirtualPerson(tuple(p.handle))
            self.goal = live.press_and_slide(tuple(p.handle))
            self.t0 = p.t
        if p.t - self.t0 >= SECONDS:
            return None
        self.person.step(1e-3, self.goal(p.t - self.t0), self.felt)
        f = live.coupling_force(
            self.k, self.b, self.person.position, self.person.velocity, p.handle, p.handle_velocity
        )
        self.felt = tuple(-c for c in f)
        return f


def stat(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in:\n{text}"
    return float(m.group(1))


def test_a_virtual_person_closes_the_loop_over_loopback_at_1_khz(tmp_path, fulcrum_bin):
    port = free_port()
    scene = live_scene(tmp_path, port)
    out = tmp_path / "out"
    world = subprocess.Popen(
        [str(fulcrum_bin), "run", str(scene), "--realtime", "--no-rrd", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        rows = live.run_person(("127.0.0.1", port), SECONDS)
        stdout, stderr = world.communicate(timeout=60)
    finally:
        world.kill()
    assert world.returncode == 0, stderr
    assert "hand let go" in stdout and "released" in stdout, stdout
    # Scored from the first touch of the wall, and said so. The person pivots the instrument
    # before it reaches the wall, so the EKF has converged in that window: the scripted trials'
    # bound on its mean fulcrum error, 0.5 mm (0.20 mm measured; a push straight down without
    # the warm-up gave 5.6 mm, 78 mm at most).
    assert "from the tip's first touch of the wall" in stdout, stdout
    summary = (out / "haptic-live-summary.csv").read_text().splitlines()
    ekf = next(r.split(",") for r in summary if r.startswith("haptic-live,fulcrum_error_m,ekf,"))
    assert float(ekf[3]) < 5e-4, ekf
    felt = np.array(rows)
    assert felt[-1, 1] - felt[0, 1] >= SECONDS - 0.01, "10 s of the world's time"
    # Every command arrived, none was stale (the person sends one a millisecond); the command's
    # age at its step (its socket wait for the step included): on an idle machine p99 0.9-1.0 ms
    # (docs/live.md#measured, inside the 2 ms asked of an idle machine); here, beside pytest and
    # whatever else CI runs, under 5 ms.
    assert stat(r"(\d+) lost in transit", stdout) == 0, stdout
    assert stat(r"command age p50 [\d.]+ ms, p99 ([\d.]+) ms", stdout) <= 5.0, stdout
    # The loop's deadline misses: 6-16 in 10 000 steps measured idle (docs/live.md#measured); a
    # 2-core VM beside a busy-polling person and pytest was measured at 101 (a late step still
    # uses its command; nothing is lost): the bound is 5 % of the steps, far below a loop that
    # cannot keep up.
    assert stat(r"(\d+) deadline misses", stdout) <= 0.05 * SECONDS * 1000, stdout
    # What the device displayed is what the world's CSV says the coupling pulled with, reversed
    # (the state of the step with that t): bit for bit after the text round trip of the CSV.
    cols = read_csv(out / "haptic-live.csv")
    t = cols["t"]
    index = np.searchsorted(t, felt[:, 1])
    assert np.all(t[index] == felt[:, 1])
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(felt[:, 2 + k], -cols[f"hand_force_{axis}"][index])
    # The same person in-process (same spring, same coupling, no network): the same trial
    # within what the network's jitter moves (a command 0-1 ms older at some steps): the tip as
    # deep into the wall within 0.3 mm, the handle where it ends within 1 mm.
    s = fulcrum.Scene.load(scene)
    # The scene's own coupling gains, not a copy of them.
    coupling = InProcessPerson(s.get("agent.coupling_stiffness"), s.get("agent.coupling_damping"))
    ref = fulcrum.World(s, hand=coupling)
    ref_cols = ref.run(SECONDS + 5.0)
    depth = np.nanmax(cols["penetration_true"])
    ref_depth = np.nanmax(ref_cols["penetration_true"])
    assert depth > 0.0005, "the person pressed the tip into the wall"
    assert abs(depth - ref_depth) < 3e-4, (depth, ref_depth)
    end = np.array([cols[f"true_p_{a}"][-1] for a in "xyz"])
    ref_end = np.array([ref_cols[f"true_p_{a}"][-1] for a in "xyz"])
    assert np.linalg.norm(end - ref_end) < 1e-3, (end, ref_end)


def test_state_messages_parse_in_both_forms():
    text = b"7 state 0.5 0 0 0.3 0 0 0 1 2 3 NaN NaN NaN 0 0 -0.1 0 0 0 -0.02 external -"
    s = live.parse_state(text)
    assert (s.seq, s.t, s.force, s.tip_estimate, s.wall_penetration, s.stop) == (
        7,
        0.5,
        (1.0, 2.0, 3.0),
        None,
        -0.02,
        None,
    )
    with pytest.raises(ValueError):
        live.parse_state(b"7 state 0.5 1 2")
    with pytest.raises(ValueError):
        live.parse_state(bytes([live.VERSION, live.KIND_STATE]) + bytes(10))


def test_the_person_stops_when_the_world_goes_silent():
    """A world that answers 50 commands and then ends without a word (killed, interrupted):
    the person does not wait for it forever; it says so, with what it received."""
    import threading
    import time

    world = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    world.bind(("127.0.0.1", 0))
    world.settimeout(5.0)

    def answer():
        for k in range(50):
            data, peer = world.recvfrom(2048)
            seq = int(data.split()[0])
            t = (k + 1) * 1e-3
            world.sendto(f"{seq} state {t} 0 0 0.3 0 0 0 0 0 0 NaN NaN NaN 0 0 -0.1 0 0 0 -0.02 external -".encode(), peer)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    started = time.monotonic()
    with pytest.raises(TimeoutError, match="stopped answering") as e:
        live.run_person(world.getsockname(), 10.0, binary=False)
    elapsed = time.monotonic() - started
    thread.join(timeout=5.0)
    world.close()
    # 50 states: the first introduces the device, the other 49 are the rows; silence is noticed
    # after live.WORLD_SILENT_S (0.5 s), well before the 10 s asked.
    assert len(e.value.rows) == 49
    assert elapsed < live.WORLD_SILENT_S + 2.0, elapsed
