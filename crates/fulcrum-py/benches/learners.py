"""The speed that makes learning practical: env steps per second per core, of fulcrum's tasks and
of the same arm in MuJoCo, bare and under Stable-Baselines3's learners.

    python crates/fulcrum-py/benches/learners.py --out out/learners.json

Rows, each measured in this one process with one torch thread (``torch.set_num_threads(1)``),
for each env of ``fulcrum/FulcrumCircle-v2``, ``fulcrum/HapticWall-v2`` and :class:`MujocoArm`:

``bare``
    One env, uniform random actions, ``--bare-steps`` env steps (default 3000), the resets of the
    episodes that end on the way included (the initial one not). The fulcrum envs are their
    classes built with the registered task's arguments and episode length, without
    ``gym.make``'s wrappers.
``ppo``
    SB3 PPO, default hyperparameters, 4 envs in a ``DummyVecEnv`` (``make_vec_env``): env steps
    per second of ``model.learn(--ppo-steps)`` (default 16384; PPO rounds up to whole rollouts of
    4 x 2048 env steps, the steps actually taken are counted), from the start of training (after
    ``learn``'s initial reset of the envs; the model's construction not counted either).
``sac``
    SB3 SAC with the CPU-sized setting of ``crates/fulcrum-py/hyperparams/sac.yml`` (its
    ``fulcrum/HapticWall-v2`` entry for every env; ``normalize`` and ``n_timesteps`` ignored):
    ``learn(--sac-steps)`` (default 6000) with ``learning_starts`` lowered to
    ``min(its value, steps // 3)`` so that the figure includes the gradient steps.
``vec16``, ``vec16-serial``
    The fulcrum vector env (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)
    of 16 worlds, ``parallel=True`` (on every core: that row is *not* per core, its thread count
    is printed) and ``parallel=False`` (the calling thread), random actions, ``--bare-steps`` env
    steps over the 16 worlds. For MuJoCo one row, ``gymnasium.vector.SyncVectorEnv`` of 16
    :class:`MujocoArm`, the baseline of both.

Each row: env steps per second and its ratio to the MuJoCo row of the same learner (above 1:
fulcrum is faster). ``--rounds`` repeats every row, round by round (the rows alternate, as this
machine's speed drifts), and reports the medians (the ratio is the median of the rounds' ratios).
``--only`` selects rows by env (``circle``, ``wall``, ``mujoco``) and/or learner (``bare``,
``ppo``, ``sac``, ``vec16``, ``vec16-serial``). Prints a markdown table; ``--out`` writes it as
JSON.

Needs the ``rl`` extra (Stable-Baselines3, torch; the ``bare`` and ``vec16`` rows need neither)
and ``pip install mujoco``.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import fulcrum

try:
    import mujoco
except ImportError:  # pragma: no cover - a usage error, reported in main()
    mujoco = None

REPO = Path(__file__).resolve().parents[3]
SCENE = REPO / "scenes" / "circle.toml"
SAC_YML = REPO / "crates" / "fulcrum-py" / "hyperparams" / "sac.yml"
SAC_ENTRY = "fulcrum/HapticWall-v2"

#: The envs of the rows: short name (for ``--only``) -> Gymnasium id, or ``MujocoArm``.
ENVS = {
    "circle": "fulcrum/FulcrumCircle-v2",
    "wall": "fulcrum/HapticWall-v2",
    "mujoco": "MujocoArm",
}
LEARNERS = ["bare", "ppo", "sac", "vec16", "vec16-serial"]
VECTOR_WORLDS = 16


# --- MuJoCo -------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def mujoco_arm_model(scene: Path = SCENE) -> tuple[Any, np.ndarray]:
    """The scene's arm in MuJoCo (one ``MjModel``, shared by every :class:`MujocoArm`) and
    fulcrum's start pose (qpos).

    ``benches/bench.py``'s ``arm_model``, as its ``mujoco_rollout`` uses it: the URDF through
    ``MjSpec``, the base placed from the scene's ``[robot]`` section, a joint motor
    (gear 1) on each actuated joint, 1 ms, implicit-fast integration, no contacts, hard Coulomb
    friction (as fulcrum's), and the start pose of a fulcrum world of the same scene. The URDF's
    ``effort`` limits arrive as MuJoCo's joint ``actuatorfrcrange`` (20, 20, 15 N m): MuJoCo clamps
    the motors' torques itself.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # benches/bench.py
    from bench import arm_model

    model, world = arm_model(scene)
    qpos = np.zeros(model.nq)
    for name, q in zip(world.joint_names, world.joint_positions):
        qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q
    return model, qpos


class MujocoArm(gym.Env):
    """The circle scene's arm in MuJoCo, stepped from Python: for comparison only.

    It has no trocar, no body wall, no estimators (the passive wrist and its instrument swing
    free): it is the floor of what the same arm costs in MuJoCo behind a Gymnasium env, not a
    task to learn (fulcrum's tasks do all of that in Rust on top of the physics).

    1 ms steps, one ``mj_step(..., nstep=20)`` per env step (50 Hz): no Python inside the env
    step's physics (a PD in Python at every substep made 3/4 of the step's time Python, a
    review measured). Action in [-1, 1]^3, standing for a wrist-target offset of up to 0.1 m per
    axis from the start (as FulcrumCircle's), realised IK-free: action ``i`` is an offset of
    ``joint_offset`` (0.3 rad) per unit of actuated joint ``i``'s angle from its start, held by
    MuJoCo's position actuators (``kp`` 100 N m/rad, ``kd`` 5 N m s/rad: about critically damped
    for the elbow's 0.05 kg m^2) with gravity compensation of every body (``body_gravcomp``);
    torques clamped by MuJoCo to the URDF's efforts. Observation (float32): qpos and qvel of all
    six joints. Reward: minus the norm of the actuated joints' error. Truncated after
    ``max_episode_steps`` (150) env steps; terminated only if the state is not finite. Every
    episode starts from fulcrum's start pose at rest.
    """

    metadata = {"render_modes": [], "render_fps": 50}

    def __init__(self, max_episode_steps: int = 150, joint_offset: float = 0.3,
                 kp: float = 100.0, kd: float = 5.0, substeps: int = 20) -> None:
        if mujoco is None:
            raise ImportError("MujocoArm needs MuJoCo: pip install mujoco")
        self.model, self._qpos0 = mujoco_arm_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        # Position servos in MuJoCo: force = kp (ctrl - q) - kd q'; gravity compensated.
        m.actuator_gaintype[:] = mujoco.mjtGain.mjGAIN_FIXED
        m.actuator_gainprm[:, 0] = kp
        m.actuator_biastype[:] = mujoco.mjtBias.mjBIAS_AFFINE
        m.actuator_biasprm[:, :3] = [0.0, -kp, -kd]
        m.body_gravcomp[:] = 1.0
        joints = [m.actuator_trnid[k, 0] for k in range(m.nu)]
        self._qa = np.array([m.jnt_qposadr[j] for j in joints])
        self._va = np.array([m.jnt_dofadr[j] for j in joints])
        self.max_episode_steps = max_episode_steps
        self.joint_offset, self.kp, self.kd, self.substeps = joint_offset, kp, kd, substeps
        self.observation_space = spaces.Box(-np.inf, np.inf, (m.nq + m.nv,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (m.nu,), np.float32)
        self._start = self._qpos0[self._qa].copy()
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.data.qpos, self.data.qvel]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._qpos0
        self._t = 0
        return self._obs(), {}

    def step(self, action):
        m, d, qa = self.model, self.data, self._qa
        target = self._start + self.joint_offset * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        d.ctrl[:] = target
        mujoco.mj_step(m, d, nstep=self.substeps)
        self._t += 1
        reward = -float(np.linalg.norm(target - d.qpos[qa]))
        terminated = not np.isfinite(reward)
        return self._obs(), reward, terminated, self._t >= self.max_episode_steps, {}


# --- the envs of the rows -----------------------------------------------------------------------


def bare_env(key: str) -> gym.Env:
    """One env without ``gym.make``'s wrappers: MujocoArm, or the fulcrum task's class built with
    the registered arguments and episode length (the env truncates itself)."""
    if key == "mujoco":
        return MujocoArm()
    spec = gym.spec(ENVS[key])
    kwargs = {k: v for k, v in spec.kwargs.items() if k != "_outer_time_limit"}
    cls = getattr(fulcrum.envs, spec.entry_point.split(":")[1])
    return cls(max_episode_steps=spec.max_episode_steps, **kwargs)


def env_id(key: str) -> str | Callable[[], gym.Env]:
    """What ``make_vec_env`` takes: the registered id (``gym.make``, as the Zoo trains), or
    :class:`MujocoArm`."""
    return MujocoArm if key == "mujoco" else ENVS[key]


def random_actions(n: int, shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, *shape)).astype(np.float32)


# --- the rows' measurements: (env steps per second, details) ------------------------------------


def run_bare(key: str, args) -> tuple[float, dict]:
    env = bare_env(key)
    env.reset(seed=0)
    actions = random_actions(args.bare_steps, env.action_space.shape)
    episodes = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
            episodes += 1
    elapsed = time.perf_counter() - t0
    env.close()
    return args.bare_steps / elapsed, {"env_steps": args.bare_steps, "resets": episodes, "threads": 1}


def run_vector(key: str, args, parallel: bool) -> tuple[float, dict]:
    if key == "mujoco":
        venv = gym.vector.SyncVectorEnv([MujocoArm] * VECTOR_WORLDS)
        threads = 1
    else:
        venv = gym.make_vec(ENVS[key], num_envs=VECTOR_WORLDS,
                            vectorization_mode="vector_entry_point", parallel=parallel)
        threads = int(getattr(venv, "threads", 1))
    venv.reset(seed=0)
    calls = max(1, -(-args.bare_steps // VECTOR_WORLDS))
    actions = random_actions(calls, venv.action_space.shape)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)  # autoreset (next step) inside
    elapsed = time.perf_counter() - t0
    venv.close()
    return calls * VECTOR_WORLDS / elapsed, {"env_steps": calls * VECTOR_WORLDS, "threads": threads}


def timed_learn(model, steps: int) -> float:
    """Seconds of ``model.learn(steps)`` from the start of training on: the clock starts at the
    callbacks' ``on_training_start``, after ``learn`` has reset the envs (the initial reset is not
    counted, as in the bare rows; the resets of the episodes that end on the way are)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Clock(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return True

    clock = Clock()
    model.learn(total_timesteps=steps, callback=clock)
    return time.perf_counter() - clock.t0


def run_ppo(key: str, args) -> tuple[float, dict]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(env_id(key), n_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, verbose=0, device="cpu")
    elapsed = timed_learn(model, args.ppo_steps)
    venv.close()
    minibatches = -(-model.n_steps * model.n_envs // model.batch_size)
    return model.num_timesteps / elapsed, {  # PPO's _n_updates counts epochs
        "env_steps": model.num_timesteps, "n_envs": 4, "epochs": model._n_updates,
        "gradient_steps": model._n_updates * minibatches, "threads": 1,
    }


def sac_config(steps: int) -> tuple[dict, int, int]:
    """The Zoo entry as ``SAC(**cfg)`` takes it, its ``n_envs`` and its own ``learning_starts``."""
    import torch
    import yaml

    with open(SAC_YML) as f:
        cfg = dict(yaml.load(f, Loader=yaml.UnsafeLoader)[SAC_ENTRY])  # the Zoo's loader (!!float)
    for k in ("n_timesteps", "normalize", "policy"):
        cfg.pop(k, None)
    n_envs = int(cfg.pop("n_envs", 1))
    if isinstance(cfg.get("policy_kwargs"), str):
        cfg["policy_kwargs"] = eval(cfg["policy_kwargs"], {"nn": torch.nn, "dict": dict})  # as the Zoo does
    zoo_starts = int(cfg.get("learning_starts", 100))
    cfg["learning_starts"] = min(zoo_starts, steps // 3)
    return cfg, n_envs, zoo_starts


def run_sac(key: str, args) -> tuple[float, dict]:
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_util import make_vec_env

    cfg, n_envs, zoo_starts = sac_config(args.sac_steps)
    venv = make_vec_env(env_id(key), n_envs=n_envs, seed=0)
    model = SAC("MlpPolicy", venv, seed=0, verbose=0, device="cpu", **cfg)
    elapsed = timed_learn(model, args.sac_steps)
    venv.close()
    return model.num_timesteps / elapsed, {
        "env_steps": model.num_timesteps, "n_envs": n_envs, "gradient_steps": model._n_updates,
        "learning_starts": cfg["learning_starts"], "zoo_learning_starts": zoo_starts, "threads": 1,
    }


def rows_to_run(only: list[str]) -> list[tuple[str, str]]:
    """(env, learner) of the selected rows, in the table's order (each env, then its learners)."""
    envs = [k for k in ENVS if k in only] or list(ENVS)
    learners = [k for k in LEARNERS if k in only] or LEARNERS
    rows = []
    for e in envs:
        for lrn in LEARNERS:
            if e == "mujoco" and lrn == "vec16-serial":
                continue  # one MuJoCo vector row (serial), the baseline of both
            picked = lrn in learners or (e == "mujoco" and lrn == "vec16" and "vec16-serial" in learners)
            if picked:
                rows.append((e, lrn))
    return rows


def measure(env: str, learner: str, args) -> tuple[float, dict]:
    if learner == "bare":
        return run_bare(env, args)
    if learner == "ppo":
        return run_ppo(env, args)
    if learner == "sac":
        return run_sac(env, args)
    return run_vector(env, args, parallel=learner == "vec16")


def label(env: str, learner: str) -> str:
    if learner == "vec16" and env == "mujoco":
        return "SyncVectorEnv, 16 envs"
    return {
        "bare": "bare env, random actions",
        "ppo": "PPO default, 4 envs (DummyVecEnv)",
        "sac": f"SAC {SAC_YML.name} ({SAC_ENTRY}), 4 envs",
        "vec16": "vector env, 16 worlds, parallel=True",
        "vec16-serial": "vector env, 16 worlds, parallel=False",
    }[learner]


def baseline_of(learner: str) -> str:
    return "vec16" if learner == "vec16-serial" else learner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bare-steps", type=int, default=3000,
                    help="env steps of the bare and vector rows (vector: in total over the 16 worlds)")
    ap.add_argument("--ppo-steps", type=int, default=16384, help="PPO's total_timesteps")
    ap.add_argument("--sac-steps", type=int, default=6000, help="SAC's total_timesteps")
    ap.add_argument("--only", nargs="+", default=[], choices=[*ENVS, *LEARNERS], metavar="ROW",
                    help=f"envs ({', '.join(ENVS)}) and/or learners ({', '.join(LEARNERS)})")
    ap.add_argument("--rounds", type=int, default=1, help="repeat every row, take the median")
    ap.add_argument("--out", type=Path, help="write the rows as JSON")
    args = ap.parse_args()
    if mujoco is None:
        raise SystemExit("learners.py needs MuJoCo: pip install mujoco")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        if any(lrn in ("ppo", "sac") for _, lrn in rows_to_run(args.only)):
            raise SystemExit("the ppo and sac rows need the rl extra (Stable-Baselines3, torch)")

    rows = rows_to_run(args.only)
    results: dict[tuple[str, str], list[tuple[float, dict]]] = {r: [] for r in rows}
    for k in range(args.rounds):
        for env, learner in rows:
            t0 = time.perf_counter()
            v, details = measure(env, learner, args)
            results[(env, learner)].append((v, details))
            print(f"round {k + 1}/{args.rounds}: {ENVS[env]} / {learner}: {v:,.0f} env steps/s "
                  f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)

    out_rows = []
    for env, learner in rows:
        per_round = [v for v, _ in results[(env, learner)]]
        base = results.get(("mujoco", baseline_of(learner)))
        ratio = None
        if base is not None:
            ratio = statistics.median(v / b for v, (b, _) in zip(per_round, base))
        out_rows.append({
            "env": ENVS[env], "learner": learner, "label": label(env, learner),
            "env_steps_per_s": statistics.median(per_round), "rounds": per_round,
            "ratio_to_mujoco": ratio, **results[(env, learner)][-1][1],
        })

    lines = ["| env | learner | env steps/s | ÷ MuJoCo | threads |", "|---|---|---:|---:|---:|"]
    for r in out_rows:
        ratio = "–" if r["ratio_to_mujoco"] is None else f"{r['ratio_to_mujoco']:.2f}"
        lines.append(f"| {r['env']} | {r['label']} | {r['env_steps_per_s']:,.0f} | {ratio} | {r['threads']} |")
    notes = [f"Medians of {args.rounds} round(s); one process, torch.set_num_threads(1); ÷ MuJoCo: "
             "against MujocoArm's row of the same learner (its SyncVectorEnv for both vector rows)."]
    sac = next((r for r in out_rows if r["learner"] == "sac"), None)
    if sac is not None:
        notes.append(f"SAC: learning_starts lowered from {sac['zoo_learning_starts']} to "
                     f"{sac['learning_starts']} (steps // 3) so that gradient steps are included "
                     f"({sac['gradient_steps']} in {sac['env_steps']} env steps).")
    ppo = next((r for r in out_rows if r["learner"] == "ppo"), None)
    if ppo is not None:
        notes.append(f"PPO: {ppo['env_steps']} env steps (whole rollouts of 4 x 2048), "
                     f"{ppo['epochs']} epochs, {ppo['gradient_steps']} gradient steps.")
    if any(r["learner"] == "vec16" and r["env"] != "MujocoArm" for r in out_rows):
        notes.append("parallel=True runs on its threads (not per core); every other row on one core.")
    notes.append("MujocoArm: no trocar, no body wall, no estimators (the floor of the arm in MuJoCo "
                 "from Python).")
    table = "\n".join(lines + [""] + [f"- {n}" for n in notes])
    print(table)

    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
            "bare_steps": args.bare_steps, "ppo_steps": args.ppo_steps, "sac_steps": args.sac_steps,
            "rounds": args.rounds, "cpu_count": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "fulcrum": fulcrum.__version__,
            "mujoco": mujoco.__version__, "gymnasium": gym.__version__,
        }
        for mod in ("stable_baselines3", "torch"):
            try:
                meta[mod] = __import__(mod).__version__
            except ImportError:
                pass
        args.out.write_text(json.dumps({"meta": meta, "rows": out_rows, "notes": notes}, indent=2) + "\n")
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
