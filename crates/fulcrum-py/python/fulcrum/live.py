"""A client of the live hand's UDP protocol, and a virtual person to close the loop with.

``LiveClient`` speaks to a scene whose ``[agent]`` is ``kind = "live"`` (``fulcrum run
scenes/haptic-live.toml --realtime``): it sends the device's handle position (or a force, or a
target) and reads the state the world answers after each step, without blocking. Wiring a
haptic device is then a loop of a few lines::

    client = LiveClient(("127.0.0.1", 7070))
    while running:
        x, v = device.position(), device.velocity()      # the device SDK's calls, m and m/s
        client.send_position(x, v)
        state = client.receive()                         # the newest state, or None
        if state is not None:
            device.set_force(state.force)                # N: what the person must feel
            if state.stop is not None:
                break

``VirtualPerson`` is a person's hand as a mass–spring–damper that moves its device towards a
goal and yields to the force it feels; ``python -m fulcrum.live person`` runs one against a live
scene (at 1 kHz, its own process) and writes what it felt. This module needs only the Python
standard library: it runs where the extension is not built.

Units are SI, world frame. The protocol (text and binary) is the one of the README.
"""

from __future__ import annotations

import argparse
import csv
import math
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass

VERSION = 1
KIND_FORCE, KIND_TARGET, KIND_POSITION, KIND_RELEASE, KIND_STATE = 1, 2, 3, 4, 128
STATE_BYTES = 172
PHASES = ("warmup", "approach", "settle", "slide", "external", "done")
STOPS = (None, "fully-inserted", "unsafe", "end-of-recording", "released", "stale")

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class State:
    """The world after a step, as the live hand answers it."""

    seq: int
    t: float
    handle: Vec3
    handle_velocity: Vec3
    #: What the device must display, N.
    force: Vec3
    tip_estimate: Vec3 | None
    tip_true: Vec3
    fulcrum_estimate: Vec3 | None
    wall_penetration: float | None
    phase: str
    stop: str | None


def _vec(v, k: int) -> Vec3:
    return (v[k], v[k + 1], v[k + 2])


def _maybe(v: Vec3) -> Vec3 | None:
    return None if any(math.isnan(c) for c in v) else v


def parse_state(data: bytes) -> State:
    """A state message, binary or text (ValueError for anything else)."""
    if data[:1] == bytes([VERSION]):
        if len(data) != STATE_BYTES or data[1] != KIND_STATE:
            raise ValueError(f"not a state frame ({len(data)} bytes, kind {data[1:2]!r})")
        seq, t = struct.unpack_from("<Qd", data, 2)
        n = struct.unpack_from("<19d", data, 18)
        phase, stop = data[-2], data[-1]
        if phase >= len(PHASES) or stop >= len(STOPS):
            raise ValueError(f"phase {phase} or stop {stop} out of range")
        phase_name, stop_name = PHASES[phase], STOPS[stop]
    else:
        words = data.decode("ascii").split()
        if len(words) != 24 or words[1] != "state":
            raise ValueError(f"not a state message: {data[:60]!r}")
        seq, t = int(words[0]), float(words[2])
        n = [float(w) for w in words[3:22]]
        phase_name, stop_name = words[22], (None if words[23] == "-" else words[23])
    pen = n[18]
    return State(
        seq=seq,
        t=t,
        handle=_vec(n, 0),
        handle_velocity=_vec(n, 3),
        force=_vec(n, 6),
        tip_estimate=_maybe(_vec(n, 9)),
        tip_true=_vec(n, 12),
        fulcrum_estimate=_maybe(_vec(n, 15)),
        wall_penetration=None if math.isnan(pen) else pen,
        phase=phase_name,
        stop=stop_name,
    )


class LiveClient:
    """One peer of a live scene: sends commands, reads states, never blocks."""

    def __init__(self, address: tuple[str, int] = ("127.0.0.1", 7070), binary: bool = True):
        self.binary = binary
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(address)
        self.sock.setblocking(False)
        self.seq = 0

    def _send(self, kind: int, word: str, numbers: tuple[float, ...]) -> None:
        self.seq += 1
        if self.binary:
            frame = struct.pack("<BBQ", VERSION, kind, self.seq)
            frame += struct.pack(f"<{len(numbers)}d", *numbers)
        else:
            frame = " ".join([str(self.seq), word, *(repr(float(v)) for v in numbers)]).encode()
        try:
            self.sock.send(frame)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # the world is not listening (yet, or any more): the next send tries again

    def send_position(self, x, v=None) -> None:
        """The device's handle at ``x`` m (moving at ``v`` m/s, if known)."""
        numbers = tuple(float(c) for c in x) + (tuple(float(c) for c in v) if v is not None else ())
        self._send(KIND_POSITION, "position", numbers)

    def send_force(self, f) -> None:
        """A force on the handle, N (a force sensor on a real handle)."""
        self._send(KIND_FORCE, "force", tuple(float(c) for c in f))

    def send_target(self, x) -> None:
        """A handle target, m, pulled by the scene's hand impedance."""
        self._send(KIND_TARGET, "target", tuple(float(c) for c in x))

    def release(self) -> None:
        """Let go: the run ends."""
        self._send(KIND_RELEASE, "release", ())

    def receive(self) -> State | None:
        """The newest state waiting (older ones are skipped), or None."""
        states = self.receive_each()
        return states[-1] if states else None

    def receive_each(self) -> list[State]:
        """Every state waiting, oldest first (without blocking; unreadable datagrams skipped)."""
        states = []
        while True:
            try:
                data = self.sock.recv(1024)
            except (BlockingIOError, ConnectionRefusedError):
                return states
            try:
                states.append(parse_state(data))
            except ValueError:
                continue

    def wait(self, timeout: float) -> bool:
        """Blocks up to ``timeout`` s for a state to arrive (without using the CPU); True if one
        is waiting."""
        readable, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        return bool(readable)

    def close(self) -> None:
        self.sock.close()


@dataclass
class VirtualPerson:
    """A hand as a mass–spring–damper holding a device: ``m a = k (goal − x) − b v + felt``.

    ``goal(t)`` is where the person means the handle to be; ``felt`` the force the device
    displays. Integrated semi-implicitly at ``dt``.
    """

    position: list[float]
    mass: float = 0.5
    stiffness: float = 300.0
    damping: float = 25.0
    velocity: list[float] | None = None

    def __post_init__(self) -> None:
        self.position = list(self.position)
        self.velocity = [0.0, 0.0, 0.0] if self.velocity is None else list(self.velocity)

    def step(self, dt: float, goal, felt) -> None:
        for i in range(3):
            a = (self.stiffness * (goal[i] - self.position[i]) - self.damping * self.velocity[i] + felt[i]) / self.mass
            self.velocity[i] += a * dt
            self.position[i] += self.velocity[i] * dt


def press_and_slide(
    start,
    warmup=3.0,
    warmup_radius=0.03,
    warmup_period=1.0,
    press=0.03,
    press_time=1.0,
    slide_speed=0.01,
    slide_after=1.5,
):
    """A goal: first ``warmup`` s of circles of the handle about ``start`` (up to
    ``warmup_radius`` m, one each ``warmup_period`` s, swelling from and shrinking back to
    nothing): the instrument pivots about the incision, as the scripted subject's warm-up makes
    it, so the fulcrum estimates have converged when the tip reaches the wall (a push straight
    down tells no estimator where the fulcrum is); then down by ``press`` m over ``press_time``
    s (the tip into the wall), and along +y from ``slide_after`` s after the warm-up on."""

    def goal(t: float) -> Vec3:
        if t < warmup:
            r = warmup_radius * math.sin(math.pi * t / warmup)
            a = 2.0 * math.pi * t / warmup_period
            return (start[0] + r * math.cos(a), start[1] + r * math.sin(a), start[2])
        t -= warmup
        down = press * min(t / press_time, 1.0)
        along = slide_speed * max(t - slide_after, 0.0)
        return (start[0], start[1] + along, start[2] - down)

    return goal


def coupling_force(stiffness, damping, device, device_velocity, handle, handle_velocity) -> Vec3:
    """The virtual coupling's pull on the handle (the world's, for an in-process run)."""
    return tuple(
        stiffness * (device[i] - handle[i]) + damping * (device_velocity[i] - handle_velocity[i])
        for i in range(3)
    )


#: s without a state from the world: it has ended (or hangs) and the person stops.
WORLD_SILENT_S = 0.5


def run_person(address, seconds, rate_hz=1000.0, binary=True, wait_first=10.0, person=None, goal=None):
    """Closes the loop with a live scene for ``seconds`` of its time: the person's device
    position out as each state of the last one comes back (paced by the world; after 1/``rate_hz``
    s without it, the next goes anyway), the displayed force in. Returns the states received as rows:
    seq, t, the felt force, the handle, and the round trip (s) from sending the command of that
    seq to receiving its state (NaN for a later state of a command already answered). Starts at
    the handle of the first state: until the world answers, the person sends a zero force.
    """
    client = LiveClient(address, binary=binary)
    period = 1.0 / rate_hz
    rows = []
    first = None
    deadline = time.monotonic() + wait_first
    # Introduce the device: a zero force until the world answers with its handle.
    while first is None:
        client.send_force((0.0, 0.0, 0.0))
        time.sleep(0.002)
        first = client.receive()
        if first is None and time.monotonic() > deadline:
            raise TimeoutError(f"no state from {address} within {wait_first} s")
    person = person or VirtualPerson(first.handle)
    goal = goal or press_and_slide(first.handle)
    t0 = first.t
    felt = (0.0, 0.0, 0.0)
    state = first
    sent: dict[int, float] = {}
    next_due = time.monotonic()
    heard = next_due
    while state.stop is None and state.t - t0 < seconds:
        person.step(period, goal(state.t - t0), felt)
        client.send_position(person.position, person.velocity)
        sent[client.seq] = time.monotonic()
        next_due = max(next_due + period, time.monotonic())
        # Paced by the world: the next command goes out when the state of this one comes back
        # (so each step has a new command), or after a period without it; the CPU is free while
        # waiting.
        answered = False
        while not answered:
            for s in client.receive_each():
                now = time.monotonic()
                rtt = now - sent.pop(s.seq) if s.seq in sent else math.nan
                # Commands before it will not be answered (a world replying every few steps,
                # or a lost state): forgotten, so the map stays small over a long run.
                for k in [k for k in sent if k < s.seq]:
                    del sent[k]
                state = s
                heard = now
                felt = s.force
                rows.append((s.seq, s.t, *s.force, *s.handle, rtt))
                answered |= s.seq == client.seq
            left = next_due - time.monotonic()
            if answered or left <= 0.0:
                break
            client.wait(left)
        if time.monotonic() - heard > WORLD_SILENT_S:
            client.close()
            e = TimeoutError(
                f"the world stopped answering: no state for {WORLD_SILENT_S} s after t = {state.t:.3f} s"
            )
            e.rows = rows
            raise e
    client.release()
    client.close()
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fulcrum.live", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    person = sub.add_parser("person", help="a virtual person closing the loop with a live scene")
    person.add_argument("--address", default="127.0.0.1:7070", help="the scene's agent.address")
    person.add_argument("--seconds", type=_positive, default=10.0, help="of the world's time")
    person.add_argument("--rate-hz", type=_positive, default=1000.0)
    person.add_argument("--text", action="store_true", help="the text protocol (default: binary)")
    person.add_argument("--out", help="CSV of what the person felt: seq, t, force, handle")
    args = p.parse_args(argv)
    host, _, port = args.address.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        p.error(f"--address {args.address!r}: host:port expected (as the scene's agent.address)")
    silent = None
    try:
        rows = run_person((host, int(port)), args.seconds, args.rate_hz, binary=not args.text)
    except TimeoutError as e:
        rows, silent = getattr(e, "rows", []), e
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["seq", "t", "force_x", "force_y", "force_z", "handle_x", "handle_y", "handle_z", "round_trip_s"])
            w.writerows(rows)
    if silent is not None:
        print(silent, file=sys.stderr)
    if not rows:
        print("no state received", file=sys.stderr)
        return 1
    trips = sorted(r[-1] for r in rows if not math.isnan(r[-1]))

    def quantile(q: float) -> float:
        return trips[min(len(trips) - 1, int(q * len(trips)))] * 1e3 if trips else math.nan

    print(
        f"{len(rows)} states received over {rows[-1][1] - rows[0][1]:.3f} s; round trip (a command to "
        f"its state) p50 {quantile(0.5):.3f} ms, p99 {quantile(0.99):.3f} ms over {len(trips)}"
    )
    return 0 if silent is None else 1


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r}: a positive number expected")
    return value


if __name__ == "__main__":
    sys.exit(main())
