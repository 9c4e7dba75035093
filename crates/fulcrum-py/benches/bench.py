"""Side-by-side speed of the Python package, the CLI and (when installed) MuJoCo. Medians; the
comparisons (1, 2, 4) are of figures measured alternately, round by round.

    python crates/fulcrum-py/benches/bench.py --fulcrum-bin target/release/fulcrum

1. ``World.run(10)`` against ``fulcrum run --no-csv --no-rrd`` on the same scene (the CLI's own
   per-step figure from its timing line).
2. ``World.step()`` from a Python loop against the Rust step (``World.run``'s per-step time).
3. The ``fulcrum/HapticWall-v1`` env step (the hand, six tip estimates, the reward terms and
   info in Rust) from a Python loop, through ``gymnasium.make`` (its checker and order wrappers
   included) and bare, at ``control_hz`` 1000 (one physics step per env step) against
   ``World.step(hand_force=…)`` on the same scene, and env steps per second at 50 Hz (20
   physics steps each).
4. The vector env: 16 worlds on every core, steps per second against one world; and, for
   scale, two independent processes against one (what this machine's cores give at best).
5. MuJoCo (``pip install mujoco``), the peer a user would otherwise pick: ``urdf/achilles.urdf``
   with a Python joint controller and a Python wall force, stepped from Python; and
   ``mujoco.rollout`` of the same arm without a trocar (MuJoCo's floor: no Python in the loop, no
   loop closure) driven by a fulcrum run's torques, against ``fulcrum run``'s step, alternately
   (``--versus-mujoco`` runs only that comparison).
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import fulcrum

REPO = Path(__file__).resolve().parents[3]
SCENE = REPO / "scenes" / "circle.toml"


def median_of(fn, rounds: int) -> float:
    return statistics.median(fn() for _ in range(rounds))


def paired(fa, fb, rounds: int) -> tuple[float, float, float, float]:
    """``fa`` and ``fb`` measured alternately, ``rounds`` times each (this VM's speed drifts by
    tens of % over seconds: a comparison is fair only between figures taken side by side).
    Returns the medians of a, b, a / b and a - b over the rounds."""
    pairs = [(fa(), fb()) for _ in range(rounds)]
    a, b = zip(*pairs)
    return (
        statistics.median(a),
        statistics.median(b),
        statistics.median(x / y for x, y in pairs),
        statistics.median(x - y for x, y in pairs),
    )


def world_run(seconds: float) -> float:
    w = fulcrum.World(fulcrum.Scene.load(SCENE))
    t0 = time.perf_counter()
    w.run(seconds)
    return (time.perf_counter() - t0) / (seconds / w.dt) * 1e6


def cli_run(binary: str, seconds: float) -> float:
    out = subprocess.run(
        [binary, "run", str(SCENE), "--no-csv", "--no-rrd", "--duration", str(seconds), "--out", "/tmp/fulcrum-bench"],
        capture_output=True, text=True, check=True,
    ).stdout
    m = re.search(r"([0-9.]+) µs per step", out)
    if not m:
        raise RuntimeError(f"no timing in the CLI's output:\n{out}")
    return float(m.group(1))


def python_steps(n: int) -> float:
    w = fulcrum.World(fulcrum.Scene.load(SCENE))
    w.run(0.5)
    t0 = time.perf_counter()
    for _ in range(n):
        w.step()
    return (time.perf_counter() - t0) / n * 1e6


def env_steps(n: int, wrapped: bool, control_hz: float = 1000.0) -> float:
    """µs per env step (resets not counted); the hand holds still (no episode ends early)."""
    kwargs = {"control_hz": control_hz}
    env = gym.make("fulcrum/HapticWall-v1", **kwargs) if wrapped else fulcrum.envs.HapticWall(**kwargs)
    env.reset(seed=0)
    a = np.zeros(3, dtype=np.float32)
    spent = 0.0
    for _ in range(n):
        t0 = time.perf_counter()
        _, _, te, tr, _ = env.step(a)
        spent += time.perf_counter() - t0
        if te or tr:
            env.reset()
    return spent / n * 1e6


def hand_world_steps(n: int) -> float:
    """µs per ``World.step(hand_force=…)`` from Python on the haptic-wall scene (the env's)."""
    w = fulcrum.World(fulcrum.Scene.load(REPO / "scenes" / "haptic-wall.toml"))
    f = np.zeros(3)
    for _ in range(500):
        w.step(hand_force=f)
    t0 = time.perf_counter()
    for _ in range(n):
        w.step(hand_force=f)
    return (time.perf_counter() - t0) / n * 1e6


def vector_env(num_envs: int, parallel: bool = True):
    env = fulcrum.envs.HapticWallVector(num_envs=num_envs, parallel=parallel, control_hz=1000.0)
    env.reset(seed=0)
    a = np.zeros((num_envs, 3))
    for _ in range(20):
        env.step(a)
    return env, a


def vector_burst(env, a, seconds: float = 0.15) -> float:
    """Steps per second (worlds x steps) of the vector env over about ``seconds``."""
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(10):
            env.step(a)
        n += 10
        elapsed = time.perf_counter() - t0
        if elapsed > seconds:
            return env.num_envs * n / elapsed


def vector_scaling(rounds: int, parallel: bool = True) -> tuple[float, float, float]:
    """16 worlds against 1, in short interleaved bursts (1 world, 16 worlds, 1 world): this VM's
    speed drifts by tens of % over seconds, so each 16-world burst is compared with the 1-world
    bursts around it. Returns the medians of (1 world's steps/s, 16 worlds' steps/s, their
    ratio)."""
    one, sixteen = vector_env(1), vector_env(16, parallel)
    ones, sixteens, ratios = [], [], []
    for _ in range(rounds):
        before = vector_burst(*one)
        s = vector_burst(*sixteen)
        after = vector_burst(*one)
        ones.append((before + after) / 2)
        sixteens.append(s)
        ratios.append(s / ones[-1])
    return statistics.median(ones), statistics.median(sixteens), statistics.median(ratios)


def two_process_scaling(seconds: float) -> float:
    """The machine's own ceiling: steps per second of two processes running World.run side by
    side, against one (two independent processes share nothing but the hardware)."""
    import sys

    code = (
        "import fulcrum, time; w = fulcrum.World(fulcrum.Scene.load(%r)); t0 = time.perf_counter(); "
        "w.run(%r); print(time.perf_counter() - t0)" % (str(SCENE), seconds)
    )

    def launch():
        return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)

    one = float(launch().communicate()[0])
    pair = [launch(), launch()]
    both = [float(p.communicate()[0]) for p in pair]
    return (2 / max(both)) / (1 / one)


def mujoco_steps(n: int) -> float | None:
    try:
        import mujoco
    except ImportError:
        return None
    model = mujoco.MjModel.from_xml_path(str(REPO / "urdf" / "achilles.urdf"))
    model.opt.timestep = 1e-3
    data = mujoco.MjData(model)
    target = np.zeros(model.nq)
    wall_z, k = -0.075, 2000.0
    t0 = time.perf_counter()
    for _ in range(n):
        # A Python PD controller on every joint and a Python virtual-wall force on the last body.
        data.ctrl[:] = 0.0
        data.qfrc_applied[:] = 50.0 * (target - data.qpos) - 2.0 * data.qvel
        z = data.xpos[-1][2]
        data.xfrc_applied[-1, 2] = k * (wall_z - z) if z < wall_z else 0.0
        mujoco.mj_step(model, data)
    return (time.perf_counter() - t0) / n * 1e6


def arm_model(scene: Path = SCENE):
    """The scene's arm in MuJoCo and a fulcrum world of the same scene (for its start pose): the
    URDF through ``MjSpec``, the base placed from the scene's ``[robot]``, a joint motor (gear 1)
    on each actuated joint, the scene's dt, implicit-fast integration, no contacts, hard Coulomb
    friction (as fulcrum's). Also ``benches/learners.py``'s ``MujocoArm``."""
    import mujoco
    import tomllib

    raw = tomllib.loads(scene.read_text())
    robot = raw["robot"]
    spec = mujoco.MjSpec.from_file(str((scene.parent / robot["urdf"]).resolve()))
    base_quat = np.zeros(4)
    mujoco.mju_euler2Quat(base_quat, np.radians(robot.get("base_rpy_deg", [0.0, 0.0, 0.0])), "XYZ")
    for body in spec.worldbody.bodies:  # the URDF's fixed root is fused into the world
        pos, quat = np.zeros(3), np.zeros(4)
        mujoco.mju_rotVecQuat(pos, np.array(body.pos), base_quat)
        mujoco.mju_mulQuat(quat, base_quat, np.array(body.quat))
        body.pos = np.array(robot.get("base_position", [0.0, 0.0, 0.0])) + pos
        body.quat = quat
    for name in robot["actuated"]:
        spec.add_actuator(target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    model = spec.compile()
    model.opt.timestep = raw.get("dt", 1e-3)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    # Coulomb friction, as fulcrum's (tests/test_mujoco.py): MuJoCo's soft default made hard.
    model.dof_solref[:, 0] = 2 * model.opt.timestep
    world = fulcrum.World(fulcrum.Scene.load(scene))
    return model, world


def mujoco_rollout(rounds_of: int = 20) -> float | None:
    """µs per step of ``mujoco.rollout`` (one thread): the circle scene's arm, free, from
    fulcrum's start pose, ``rounds_of`` rollouts of 1 s of the circle's torques (open loop)."""
    try:
        import mujoco
        from mujoco import rollout
    except ImportError:
        return None
    model, world = arm_model()
    data = mujoco.MjData(model)
    for name, q in zip(world.joint_names, world.joint_positions):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q
    mujoco.mj_forward(model, data)
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    steps = round(1.0 / world.dt)
    control = np.array([world.step().torques for _ in range(steps)])[None]
    initial = np.repeat(state[None], rounds_of, axis=0)
    t0 = time.perf_counter()
    out, _ = rollout.rollout(model, data, initial, control)
    elapsed = time.perf_counter() - t0
    if not np.isfinite(out).all():
        raise RuntimeError("MuJoCo's rollout diverged")
    return elapsed / (rounds_of * steps) * 1e6


def versus_mujoco(binary: str, rounds: int) -> None:
    if mujoco_rollout(1) is None:
        raise SystemExit("--versus-mujoco needs MuJoCo: pip install mujoco")
    ours, theirs, ratio, _ = paired(lambda: cli_run(binary, 10.0), mujoco_rollout, rounds)
    print(f"{'fulcrum run --no-csv --no-rrd (circle, six tips), µs per step':<64}  {ours:8.2f}")
    print(f"{'mujoco.rollout, the same arm free (no trocar), µs per step':<64}  {theirs:8.2f}")
    print(f"{'  fulcrum / MuJoCo (median of the rounds ratios)':<64}  {ratio:8.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fulcrum-bin", default=str(REPO / "target" / "release" / "fulcrum"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument(
        "--busy-core",
        action="store_true",
        help="only the vector env, with a busy loop in another process on one core: "
        "parallel=True against parallel=False",
    )
    ap.add_argument("--versus-mujoco", action="store_true", help="only fulcrum's step against mujoco.rollout")
    args = ap.parse_args()
    r = args.rounds
    if args.versus_mujoco:
        versus_mujoco(args.fulcrum_bin, r)
        return
    if args.busy_core:
        import sys

        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            rows = [
                (f"16 worlds / 1 world, one core busy, parallel={p}", vector_scaling(8 * r, p)[2])
                for p in (True, False)
            ]
        finally:
            busy.kill()
        for name, v in rows:
            print(f"{name:<50}  {v:10.2f}")
        return
    rows = []
    py_run, cli, run_ratio, _ = paired(
        lambda: world_run(10.0), lambda: cli_run(args.fulcrum_bin, 10.0), r
    )
    rows.append(("World.run(10), µs per step", py_run))
    rows.append(("fulcrum run --no-csv --no-rrd, µs per step", cli))
    rows.append(("  World.run / CLI", run_ratio))
    step, _, _, above = paired(lambda: python_steps(20000), lambda: world_run(10.0), r)
    rows.append(("World.step() from Python, µs", step))
    rows.append(("  above the Rust step (World.run), µs", above))
    world, bare, ratio, _ = paired(lambda: hand_world_steps(20000), lambda: env_steps(20000, False), r)
    rows.append(("World.step(hand_force) on haptic-wall, µs", world))
    rows.append(("HapticWall-v1 env step at 1000 Hz, bare, µs", bare))
    rows.append(("  env step at 1000 Hz / World.step", 1.0 / ratio))
    rows.append(("HapticWall-v1 env step at 1000 Hz via gym.make, µs", median_of(lambda: env_steps(20000, True), r)))
    rows.append(("HapticWall-v1 env steps/s at 50 Hz, one core", median_of(lambda: 1e6 / env_steps(2000, False, 50.0), r)))
    rows.append(("HapticWall-v1 env steps/s at 1000 Hz, one core", 1e6 / bare))
    one, sixteen, ratio = vector_scaling(8 * r)
    rows.append(("vector env, 1 world, steps/s", one))
    rows.append(("vector env, 16 worlds, steps/s", sixteen))
    rows.append(("  16 worlds / 1 world (interleaved bursts)", ratio))
    rows.append(("two processes / one (the machine's ceiling)", median_of(lambda: two_process_scaling(10.0), r)))
    mj = median_of(lambda: mujoco_steps(20000), r) if mujoco_steps(10) is not None else None
    rows.append(("MuJoCo achilles.urdf + Python control and wall, µs", mj if mj is not None else float("nan")))
    roll = median_of(mujoco_rollout, r) if mujoco_rollout(1) is not None else None
    rows.append(("mujoco.rollout, the same arm free (no trocar), µs", roll if roll is not None else float("nan")))
    width = max(len(n) for n, _ in rows)
    for name, v in rows:
        print(f"{name:<{width}}  {v:10.2f}")


if __name__ == "__main__":
    main()
