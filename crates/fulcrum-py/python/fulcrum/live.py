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
import collections
import csv
import ipaddress
import math
import os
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
STOPS = (None, "fully-inserted", "unsafe", "end-of-recording", "released", "stale", "too-fast")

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


def parse_address(text: str) -> tuple[str, int]:
    """``host:port`` as the scene's ``agent.address`` writes it (``127.0.0.1:7070``; an IPv6
    address in brackets, ``[::1]:7070``) as ``(host, port)``; ValueError saying what is wrong."""
    if text.startswith("["):
        host, bracket, port = text[1:].partition("]")
        if not bracket or not port.startswith(":"):
            raise ValueError("[IPv6 address]:port expected, as [::1]:7070")
        port = port[1:]
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise ValueError(f"brackets hold an IPv6 address, not {host!r}") from None
    else:
        host, colon, port = text.rpartition(":")
        if not colon:
            raise ValueError("host:port expected")
        if ":" in host:
            raise ValueError("an IPv6 address goes in brackets, as [::1]:7070")
        if "[" in host or "]" in host:
            raise ValueError("brackets go around an IPv6 address, as [::1]:7070")
        if not host:
            raise ValueError("no host before the port")
        if all(c.isdigit() or c == "." for c in host):
            try:
                socket.inet_aton(host)  # what an IPv4 socket takes: 127.0.0.1, 127.1
            except OSError:
                raise ValueError(f"{host!r} is not an IPv4 address") from None
    if not (port.isascii() and port.isdigit() and 0 < int(port) < 65536):
        raise ValueError(f"the port must be a number in 1..65535, not {port!r}")
    return host, int(port)


def resolve_address(address) -> tuple[int, tuple]:
    """The socket family and the address to connect to for ``(host, port)``: IPv6 for an IPv6
    address (``"::1"``, or a 4-tuple), IPv4 otherwise, as a plain IPv4 socket resolves it (a
    name: its first IPv4 address; its first IPv6 one only if it has none). socket.gaierror for a
    host that does not resolve."""
    if len(address) == 4:
        return socket.AF_INET6, tuple(address)
    host, port = address
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if ":" in host:
        return socket.AF_INET6, _sockaddr(host, port, socket.AF_INET6)
    try:
        return socket.AF_INET, _sockaddr(host, port, socket.AF_INET)
    except socket.gaierror as no_ipv4:
        try:
            return socket.AF_INET6, _sockaddr(host, port, socket.AF_INET6)
        except socket.gaierror:
            raise no_ipv4 from None


def _sockaddr(host: str, port: int, family: int) -> tuple:
    return socket.getaddrinfo(host, port, family, socket.SOCK_DGRAM)[0][4]


class LiveClient:
    """One peer of a live scene: sends commands, reads states, never blocks. Speaks IPv6 to an
    IPv6 address (``("::1", 7070)``), IPv4 otherwise."""

    def __init__(self, address: tuple[str, int] = ("127.0.0.1", 7070), binary: bool = True):
        self.binary = binary
        family, sockaddr = resolve_address(address)
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.connect(sockaddr)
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


#: The largest damping the person's passivity controller adds, N·s/m (as the world's).
MAX_PASSIVITY_DAMPING = 1000.0

#: The most round-trip delay a virtual person is given, s (``--delay-ms``).
MAX_DELAY_S = 1.0


def run_person(
    address,
    seconds,
    rate_hz=1000.0,
    binary=True,
    wait_first=10.0,
    person=None,
    goal=None,
    delay=0.0,
    account=None,
    passivity_controller=False,
):
    """Closes the loop with a live scene for ``seconds`` of its time: the person's device
    position out as each state of the last one comes back (paced by the world; after 1/``rate_hz``
    s without it, the next goes anyway), the displayed force in. Returns the states received as rows:
    seq, t, the force as it arrived (felt ``delay`` s later), the handle, and the round trip (s) from sending the command of that
    seq to receiving its state (NaN for a later state of a command already answered). Starts at
    the handle of the first state: until the world answers, the person sends a zero force.
    ``delay`` s (at most ``MAX_DELAY_S``): the person feels each state's force that much later
    than it arrives, a round-trip delay of the device's link lumped on the way back (a
    teleoperation link, a slow device driver); 0 feels it as it comes. ``account``, a dict if
    given: the passivity observer at the device's side of the link (Hannaford & Ryu 2002), filled
    as the trial goes: ``energy_j`` the energy the person's device put into the link and the world
    (``−felt · velocity · T`` summed over its steps, plus what the controller dissipated; negative: they gave back more than they took,
    the delay or the world active), ``min_energy_j`` its least value, ``active_steps`` the steps it
    was negative, ``dissipated_j`` what the controller took out. ``passivity_controller``: on a
    step where that energy is negative, the device displays besides the damping that dissipates
    the excess (``α = −E / (T |v|²)``, at most ``MAX_PASSIVITY_DAMPING`` N·s/m). The world's own observer (the run's ``coupling`` line) sees only its coupling,
    not a delay on this side.

    A trial that fails (the world silent: TimeoutError; a socket error; Ctrl-C) raises with the
    rows received so far as the exception's ``rows``.
    """
    if not (0.0 <= delay <= MAX_DELAY_S):
        raise ValueError(f"delay = {delay!r} s is invalid: it must be in [0, {MAX_DELAY_S:g}] s")
    client = LiveClient(address, binary=binary)
    rows = []
    try:
        _close_the_loop(
            client, address, seconds, 1.0 / rate_hz, wait_first, person, goal, rows, delay, account,
            passivity_controller,
        )
    except BaseException as e:
        e.rows = rows
        raise
    finally:
        client.close()
    return rows


def _close_the_loop(
    client, address, seconds, period, wait_first, person, goal, rows, delay=0.0, account=None,
    passivity_controller=False,
) -> None:
    """``run_person``'s trial, appending to ``rows`` as the states come."""
    account = {} if account is None else account
    account.update(energy_j=0.0, min_energy_j=0.0, active_steps=0, dissipated_j=0.0)
    damping = (0.0, 0.0, 0.0)
    # The forces received and when, until they are ``delay`` old (felt then).
    arriving: collections.deque = collections.deque()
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
        shown = tuple(f + d for f, d in zip(felt, damping))
        person.step(period, goal(state.t - t0), shown)
        # The link and the world push the hand with `felt`, the hand pushes back with −felt: the
        # observed one-port is theirs (the controller's own damping is booked once, below).
        v = person.velocity
        energy = account["energy_j"] - sum(f * u for f, u in zip(felt, v)) * period
        damping = (0.0, 0.0, 0.0)
        if energy < 0.0:
            account["active_steps"] += 1
            v2 = sum(u * u for u in v)
            if passivity_controller and v2 > 0.0:
                alpha = min(-energy / (period * v2), MAX_PASSIVITY_DAMPING)
                damping = tuple(-alpha * u for u in v)
                energy += alpha * v2 * period
                account["dissipated_j"] += alpha * v2 * period
        account["energy_j"] = energy
        account["min_energy_j"] = min(account["min_energy_j"], energy)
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
                if delay > 0.0:
                    arriving.append((now, s.force))
                else:
                    felt = s.force
                rows.append((s.seq, s.t, *s.force, *s.handle, rtt))
                answered |= s.seq == client.seq
            while arriving and time.monotonic() - arriving[0][0] >= delay:
                felt = arriving.popleft()[1]
            left = next_due - time.monotonic()
            if answered or left <= 0.0:
                break
            client.wait(left)
        if time.monotonic() - heard > WORLD_SILENT_S:
            raise TimeoutError(
                f"the world stopped answering: no state for {WORLD_SILENT_S} s after t = {state.t:.3f} s"
            )
    client.release()


def request_realtime(priority: int | None = 50, cpu: int | None = None) -> tuple[str, list[str]]:
    """Asks the system for what a device loop needs, for this process: SCHED_FIFO at ``priority``
    (1-99; None: the normal scheduler) and, with ``cpu``, to run on that core only (the world's
    ``fulcrum run --realtime`` asks the same). Returns what was granted, in words, and what was
    refused and why: a refusal is never an error (no CAP_SYS_NICE, an rtprio limit of 0)."""
    granted, refused = [], []
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            granted.append(f"on core {cpu}")
        except (OSError, ValueError, AttributeError) as e:
            refused.append(f"core {cpu}: {e}")
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            granted.insert(0, f"SCHED_FIFO {priority}")
        except (OSError, AttributeError) as e:
            refused.append(
                f"SCHED_FIFO {priority}: {e} (needs CAP_SYS_NICE or an rtprio limit, ulimit -r, of at least {priority})"
            )
    if not granted or not granted[0].startswith("SCHED_FIFO"):
        granted.insert(0, "the normal scheduler")
    return ", ".join(granted), refused


#: The person's options, checked before a trial (out of range: a usage error). The hand is
#: integrated at 1/rate_hz s: semi-implicitly, 0.5 kg, 300 N/m and 25 N·s/m diverge beyond
#: 33 ms, and the world's silence (WORLD_SILENT_S) must span many periods.
RATE_HZ_RANGE = (100.0, 100_000.0)
#: s of the world's time: up to a day.
SECONDS_RANGE = (0.0, 86_400.0)

CSV_HEADER = ["seq", "t", "force_x", "force_y", "force_z", "handle_x", "handle_y", "handle_z", "round_trip_s"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fulcrum.live", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    person = sub.add_parser("person", help="a virtual person closing the loop with a live scene")
    person.add_argument(
        "--address",
        type=_address,
        default="127.0.0.1:7070",
        help="the scene's agent.address: host:port, an IPv6 address in brackets ([::1]:7070)",
    )
    lo, hi = SECONDS_RANGE
    person.add_argument(
        "--seconds", type=_number_in(lo, hi, "s"), default=10.0, help=f"s of the world's time, in ({lo:g}, {hi:g}]"
    )
    lo, hi = RATE_HZ_RANGE
    person.add_argument(
        "--rate-hz",
        type=_number_in(lo, hi, "Hz", low_included=True),
        default=1000.0,
        help=f"the person's steps a second (a command at least this often), in [{lo:g}, {hi:g}]",
    )
    person.add_argument("--text", action="store_true", help="the text protocol (default: binary)")
    person.add_argument(
        "--delay-ms",
        type=_number_in(0.0, MAX_DELAY_S * 1e3, "ms", low_included=True),
        default=0.0,
        help=f"a round-trip delay, ms: the person feels each state's force this much later, in [0, {MAX_DELAY_S * 1e3:g}]",
    )
    person.add_argument(
        "--passivity-controller",
        action="store_true",
        help="damp the device when its side's passivity observer finds the link and the world active",
    )
    person.add_argument(
        "--rt-priority",
        type=_whole_in(1, 99),
        default=50,
        help="SCHED_FIFO priority asked for the person's loop, 1-99 (as the world's --realtime)",
    )
    person.add_argument("--no-rt", action="store_true", help="ask for no real-time scheduling")
    person.add_argument(
        "--cpu",
        type=_whole_in(0, max(os.cpu_count() or 1, 1) - 1),
        help="run the person on this core only",
    )
    person.add_argument(
        "--out",
        type=_out_file,
        help="CSV of what the person felt: seq, t, force, handle (written too if the trial fails)",
    )
    args = p.parse_args(argv)
    scheduling, refused = request_realtime(None if args.no_rt else args.rt_priority, args.cpu)
    for r in refused:
        print(f"warning: real time: not granted: {r}: the person runs without it", file=sys.stderr)
    print(f"real time: {scheduling}")
    failure, code = None, 1
    account: dict = {}
    try:
        rows = run_person(
            args.address,
            args.seconds,
            args.rate_hz,
            binary=not args.text,
            delay=args.delay_ms * 1e-3,
            account=account,
            passivity_controller=args.passivity_controller,
        )
    except OSError as e:  # TimeoutError included: the world silent, or never there
        rows, failure = getattr(e, "rows", []), str(e)
    except KeyboardInterrupt as e:
        rows, failure, code = getattr(e, "rows", []), "interrupted", 130
    # What was received is written whether the trial ended or failed, then the failure told.
    saved = ""
    if args.out:
        try:
            with open(args.out, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(CSV_HEADER)
                w.writerows(rows)
            saved = f", written to {args.out}"
        except OSError as e:
            if failure is None:
                failure = f"--out {args.out!r}: the states could not be written ({e})"
            else:
                saved = f", not written to {args.out} ({e})"
    if failure is not None:
        print(f"{failure} ({len(rows)} states received{saved})", file=sys.stderr)
    elif not rows:
        print("no state received", file=sys.stderr)
        return 1
    if not rows:
        return code
    trips = sorted(r[-1] for r in rows if not math.isnan(r[-1]))

    def quantile(q: float) -> float:
        return trips[min(len(trips) - 1, int(q * len(trips)))] * 1e3 if trips else math.nan

    print(
        f"{len(rows)} states received over {rows[-1][1] - rows[0][1]:.3f} s; round trip (a command to "
        f"its state) p50 {quantile(0.5):.3f} ms, p99 {quantile(0.99):.3f} ms over {len(trips)} states"
    )
    if account:
        print(
            f"device side (passivity observer): {account['energy_j']:.4f} J from the person into the link and "
            f"the world, least {account['min_energy_j']:.4f} J; active (observed energy negative) on "
            f"{account['active_steps']} steps"
            + (f"; the passivity controller dissipated {account['dissipated_j']:.4f} J" if args.passivity_controller else "")
        )
    return 0 if failure is None else code


def _number_in(lo: float, hi: float, unit: str, low_included: bool = False):
    """An option's type: a finite number in (lo, hi] (or [lo, hi]) of ``unit``."""
    interval = f"{'[' if low_included else '('}{lo:g}, {hi:g}] {unit}"

    def number(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        inside = (lo <= value if low_included else lo < value) and value <= hi
        if not (math.isfinite(value) and inside):
            raise argparse.ArgumentTypeError(f"{text!r}: a finite number in {interval} expected")
        return value

    return number


def _whole_in(lo: int, hi: int):
    """An option's type: a whole number in [lo, hi]."""

    def whole(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: a whole number in [{lo}, {hi}] expected") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text!r}: a whole number in [{lo}, {hi}] expected")
        return value

    return whole


def _address(text: str) -> tuple[str, int]:
    """--address: host:port parsed, the host resolved, before any trial."""
    try:
        host, port = parse_address(text)
        resolve_address((host, port))
    except socket.gaierror as e:
        raise argparse.ArgumentTypeError(f"{text!r}: the host does not resolve ({e.strerror})") from None
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {e}") from None
    return host, port


def _out_file(text: str) -> str:
    """--out: a file that can be written once the trial is over, checked before it starts: not a
    folder (an existing one, or a path ending in a slash), not a dangling symlink, in a folder
    that exists and can be written to (or an existing file that can)."""

    def refused(requirement: str):
        return argparse.ArgumentTypeError(f"{text!r}: {requirement}")

    if not text:
        raise refused("a file path expected")
    if text.endswith(tuple(filter(None, ("/", os.sep, os.altsep)))) or os.path.isdir(text):
        raise refused("a file expected, not a folder")
    if os.path.lexists(text) and not os.path.exists(text):
        raise refused("a symlink to nothing (dangling, or a loop)")
    if os.path.exists(text):
        if not os.access(text, os.W_OK):
            raise refused("a file that can be written to (this one cannot)")
        return text
    folder = os.path.dirname(text) or "."
    if not os.path.isdir(folder):
        what = "is a file" if os.path.exists(folder) else "does not exist"
        raise refused(f"a file in a folder ({folder!r} {what})")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise refused(f"a file in a folder that can be written to ({folder!r} cannot)")
    return text


if __name__ == "__main__":
    sys.exit(main())
