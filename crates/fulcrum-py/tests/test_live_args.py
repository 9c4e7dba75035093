"""`python -m fulcrum.live person`'s arguments checked before the trial (usage errors: exit 2,
the option named, no traceback, no network wait), the client over IPv6, and the states received
written to `--out` when the world goes silent midway. No simulator: the worlds here are sockets
of the test that answer in the protocol's text form (docs/live.md#state-world--device)."""

from __future__ import annotations

import csv
import importlib.util
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

LIVE_PY = Path(__file__).resolve().parents[1] / "python" / "fulcrum" / "live.py"


def _load_live():
    """`fulcrum.live` as installed; else (the extension not built) the source file itself, which
    needs only the standard library."""
    try:
        from fulcrum import live

        return live
    except ImportError:
        spec = importlib.util.spec_from_file_location("fulcrum_live_source", LIVE_PY)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up
        spec.loader.exec_module(module)
        return module


live = _load_live()
#: The CLI the way the docs run it: `python -m fulcrum.live` with the package installed, the
#: file itself without (docs/live.md: "runs the same without the package installed").
PERSON = [sys.executable, "-m", "fulcrum.live"] if live.__name__ == "fulcrum.live" else [sys.executable, str(LIVE_PY)]
#: s: a usage error returns at once; the trial would wait 10 s (wait_first) for a world.
FAST_S = 5.0


def person(*args: str, timeout: float = 30.0) -> tuple[subprocess.CompletedProcess, float]:
    started = time.monotonic()
    done = subprocess.run([*PERSON, "person", *args], capture_output=True, text=True, timeout=timeout)
    return done, time.monotonic() - started


def assert_usage_error(option: str, value: str, done: subprocess.CompletedProcess, elapsed: float) -> None:
    assert done.returncode == 2, (done.returncode, done.stdout, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert "error:" in last and option in last and repr(value) in last, done.stderr
    assert elapsed < FAST_S, f"{elapsed:.1f} s: the arguments were not checked before the trial"


def state_text(seq: int, t: float) -> bytes:
    """A state message as the world writes it: handle, its velocity, the force to display, NaN
    estimates, the true tip, the fulcrum estimate, the wall penetration, phase, stop."""
    return (
        f"{seq} state {t} 0 0 0.3 0 0 0 0.5 0 -1 NaN NaN NaN 0 0 -0.1 NaN NaN NaN -0.02 external -"
    ).encode()


def bind_world(family: int, host: str) -> socket.socket:
    world = socket.socket(family, socket.SOCK_DGRAM)
    try:
        world.bind((host, 0))
    except OSError as e:
        world.close()
        pytest.skip(f"{host} cannot be bound here: {e}")
    world.settimeout(5.0)
    return world


def a_port_nobody_listens_on() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BAD_NUMBERS = ["nan", "inf", "-inf", "-1", "0", "abc", "1e400"]


@pytest.mark.parametrize("value", BAD_NUMBERS + ["1e6"])
def test_a_bad_seconds_is_a_usage_error_before_the_trial(value):
    done, elapsed = person(f"--seconds={value}", "--address", f"127.0.0.1:{a_port_nobody_listens_on()}")
    assert_usage_error("--seconds", value, done, elapsed)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-1", "-0.001", "abc", "1e400", "1001"])
def test_a_negative_or_absurd_delay_is_a_usage_error_before_the_trial(value):
    done, elapsed = person(f"--delay-ms={value}", "--address", f"127.0.0.1:{a_port_nobody_listens_on()}")
    assert_usage_error("--delay-ms", value, done, elapsed)


def test_run_person_refuses_a_delay_out_of_range():
    from fulcrum.live import run_person

    for bad in (-1e-3, 2.0, float("nan")):
        with pytest.raises(ValueError, match="delay"):
            run_person(("127.0.0.1", a_port_nobody_listens_on()), 1.0, delay=bad)


@pytest.mark.parametrize("value", BAD_NUMBERS + ["1e-300", "1e6"])
def test_a_bad_rate_is_a_usage_error_before_the_trial(value):
    done, elapsed = person(f"--rate-hz={value}", "--address", f"127.0.0.1:{a_port_nobody_listens_on()}")
    assert_usage_error("--rate-hz", value, done, elapsed)


@pytest.mark.parametrize(
    "value",
    [
        "127.0.0.1",  # no port
        "127.0.0.1:",
        ":7070",  # no host
        "127.0.0.1:0",
        "127.0.0.1:65536",
        "127.0.0.1:70x",
        "127.0.0.1:-1",
        "300.1.1.1:7070",  # not an IPv4 address (refused without asking a name server)
        "::1:7070",  # IPv6 without its brackets
        "[::1]",
        "[::1:7070",
        "[::g]:7070",
        "[127.0.0.1]:7070",
        "[::1]:99999",
    ],
)
def test_a_bad_address_is_a_usage_error_before_the_trial(value):
    done, elapsed = person(f"--address={value}")
    assert_usage_error("--address", value, done, elapsed)


def test_a_bad_out_is_a_usage_error_before_the_trial(tmp_path):
    """The issue: `--out missing/dir/x.csv` ran the whole trial, then lost it to a traceback."""
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "nowhere" / "x.csv")
    port = a_port_nobody_listens_on()
    for value in [
        str(tmp_path / "missing" / "dir" / "x.csv"),
        str(tmp_path),  # a folder
        str(tmp_path / "new-folder") + "/",  # a trailing slash is a folder
        str(a_file / "x.csv"),  # its folder is a file
        str(dangling),
        "",
    ]:
        done, elapsed = person("--address", f"127.0.0.1:{port}", f"--out={value}")
        assert_usage_error("--out", value, done, elapsed)
    assert not (tmp_path / "new-folder").exists()


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes in any folder")
def test_an_out_in_a_read_only_folder_is_a_usage_error(tmp_path):
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        value = str(folder / "x.csv")
        done, elapsed = person("--address", f"127.0.0.1:{a_port_nobody_listens_on()}", f"--out={value}")
        assert_usage_error("--out", value, done, elapsed)
    finally:
        folder.chmod(0o700)


def test_addresses_parse_as_the_scene_writes_them():
    assert live.parse_address("127.0.0.1:7070") == ("127.0.0.1", 7070)
    assert live.parse_address("[::1]:9870") == ("::1", 9870)
    assert live.parse_address("localhost:1") == ("localhost", 1)
    assert live.parse_address("127.0.0.1:65535") == ("127.0.0.1", 65535)
    for bad in ["127.0.0.1", "::1:9870", "[::1]", "[::1]9870", "a:0", "a:65536", "256.0.0.1:80"]:
        with pytest.raises(ValueError):
            live.parse_address(bad)
    # IPv4 as before (a plain IPv4 socket), IPv6 for an IPv6 address.
    assert live.resolve_address(("127.0.0.1", 7070)) == (socket.AF_INET, ("127.0.0.1", 7070))
    family, sockaddr = live.resolve_address(("::1", 7070))
    assert family == socket.AF_INET6 and sockaddr[:2] == ("::1", 7070)


def test_the_client_speaks_ipv6_to_an_ipv6_address():
    world = bind_world(socket.AF_INET6, "::1")
    port = world.getsockname()[1]
    client = live.LiveClient(("::1", port), binary=False)
    try:
        assert client.sock.family == socket.AF_INET6
        client.send_position((0.1, 0.2, 0.3))
        data, peer = world.recvfrom(2048)
        assert data.split()[:2] == [b"1", b"position"], data
        assert [float(w) for w in data.split()[2:]] == [0.1, 0.2, 0.3]
        # And the state back, over the same socket.
        world.sendto(state_text(1, 0.001), peer)
        assert client.wait(5.0)
        state = client.receive()
        assert (state.seq, state.t, state.force) == (1, 0.001, (0.5, 0.0, -1.0))
    finally:
        client.close()
        world.close()


def test_the_client_stays_ipv4_for_an_ipv4_address():
    world = bind_world(socket.AF_INET, "127.0.0.1")
    client = live.LiveClient(world.getsockname())
    try:
        assert client.sock.family == socket.AF_INET
        client.release()
        data, _ = world.recvfrom(2048)
        assert data[:2] == bytes([live.VERSION, live.KIND_RELEASE]) and len(data) == 10
    finally:
        client.close()
        world.close()


ANSWERS = 50


def world_that_goes_silent(world: socket.socket, answered: list[float]) -> threading.Thread:
    """Answers the first ANSWERS commands (the k-th at t = k ms, with that command's seq), then
    says nothing more, as a world killed midway."""

    def answer():
        for k in range(1, ANSWERS + 1):
            try:
                data, peer = world.recvfrom(2048)
            except OSError:  # closed by the test, or nobody sent for 5 s
                return
            t = k * 1e-3
            world.sendto(state_text(int(data.split()[0]), t), peer)
            answered.append(t)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize("family, host, address", [
    (socket.AF_INET, "127.0.0.1", "127.0.0.1:{port}"),
    (socket.AF_INET6, "::1", "[::1]:{port}"),
])
def test_the_states_received_are_written_when_the_world_goes_silent(tmp_path, family, host, address):
    world = bind_world(family, host)
    answered: list[float] = []
    thread = world_that_goes_silent(world, answered)
    out = tmp_path / "felt.csv"
    try:
        done, elapsed = person(
            "--text", "--address", address.format(port=world.getsockname()[1]), "--out", str(out)
        )
    finally:
        thread.join(timeout=5.0)
        world.close()
    # A one-line error, a non-zero exit, no traceback; the silence noticed after 0.5 s, well
    # before the 10 s asked.
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "stopped answering" in lines[0], done.stderr
    assert f"written to {out}" in lines[0], lines[0]
    assert elapsed < live.WORLD_SILENT_S + FAST_S, elapsed
    # The file holds the states the person received: every answer after the one that introduced
    # the device (the first, or the first few if the world was slow to answer them), in order,
    # up to the last the world sent.
    assert len(answered) == ANSWERS
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == live.CSV_HEADER
    t = [float(r[1]) for r in rows[1:]]
    assert ANSWERS - 5 <= len(t) <= ANSWERS - 1, len(t)
    assert t == answered[ANSWERS - len(t):], t
    assert [float(v) for v in rows[-1][2:5]] == [0.5, 0.0, -1.0], rows[-1]
    # The summary says over how many states its round trips are.
    assert f"{len(t)} states received" in done.stdout, done.stdout
    assert " states" in done.stdout.split("p99")[1], done.stdout


def test_run_person_carries_the_rows_of_any_failure():
    """Not only the world's silence: a trial interrupted midway (Ctrl-C here, from the goal)
    raises with the states received so far."""
    world = bind_world(socket.AF_INET, "127.0.0.1")
    answered: list[float] = []
    thread = world_that_goes_silent(world, answered)

    def goal(t):
        if t >= 0.02:
            raise KeyboardInterrupt
        return (0.0, 0.0, 0.3)

    try:
        with pytest.raises(KeyboardInterrupt) as e:
            live.run_person(world.getsockname(), 10.0, binary=False, goal=goal)
    finally:
        world.close()
        thread.join(timeout=1.0)
    # The rows: the answers after the one that introduced the device, in order, up to the one
    # whose t made the goal raise.
    t = [r[1] for r in e.value.rows]
    assert t, "no rows carried"
    k0 = answered.index(t[0])
    assert k0 >= 1 and t == answered[k0 : k0 + len(t)], (t, answered)
    t0 = answered[k0 - 1]
    assert t[-1] - t0 >= 0.02 and all(s - t0 < 0.02 for s in t[:-1]), (t0, t)


@pytest.mark.parametrize("option,value", [("--rt-priority", "0"), ("--rt-priority", "100"),
                                          ("--rt-priority", "x"), ("--cpu", "-1"), ("--cpu", "100000")])
def test_a_bad_scheduling_option_is_a_usage_error(option, value):
    done, elapsed = person(option, value)
    assert_usage_error(option, value, done, elapsed)


def test_the_person_says_the_scheduling_it_got_and_the_truth():
    """In a process of its own (a SCHED_FIFO granted must not outlive the check): what
    request_realtime says it got is what the system reports, and a refusal is words, not an
    error."""
    code = (
        "import os, sys, json\n"
        f"sys.path.insert(0, {str(LIVE_PY.parent)!r})\n"
        "import live\n"
        "said, refused = live.request_realtime(10, 0)\n"
        "fifo = os.sched_getscheduler(0) == os.SCHED_FIFO\n"
        "print(json.dumps([said, refused, fifo, sorted(os.sched_getaffinity(0))]))\n"
    )
    import json

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    said, refused, fifo, cores = json.loads(done.stdout)
    assert said.startswith("SCHED_FIFO 10") == fifo, (said, refused)
    assert fifo or any("SCHED_FIFO 10" in r for r in refused), (said, refused)
    assert ("on core 0" in said) == (cores == [0]), (said, cores)
    _, refused = live.request_realtime(None, 10**6)
    assert any("core 1000000" in r for r in refused), refused
