"""The learning benchmark: every task's results table, made by one command.

For each task: the zero, random and constant policies, the scripted subject (HapticWall) or the
paper's circle and the same circle twice as fast (FulcrumCircle), PPO with Stable-Baselines3's
default hyperparameters on 5 seeds, PPO and SAC with the tuned hyperparameters of
``crates/fulcrum-py/hyperparams/`` (RL Baselines3 Zoo files) on 5 and 3 seeds; each evaluated on
the same held-out seeds (a learner with its mean action, as SB3 evaluates, and again with
actions sampled from its policy), and reported as mean ± std over the seeds' evaluations of the return, the success rate and the
task's own measure. Learning curves (the training episodes' success rate, as SB3's logger
reports it, against env steps) for each learner.

Needs the ``rl`` extra (Stable-Baselines3, torch, matplotlib; ``pip install torch --index-url
https://download.pytorch.org/whl/cpu`` first for torch's CPU build). Usage::

    python crates/fulcrum-py/examples/benchmark.py --out out/benchmark            # everything
    python crates/fulcrum-py/examples/benchmark.py --out out/b --rows baselines   # numpy only
    python crates/fulcrum-py/examples/benchmark.py --out out/b --tasks fulcrum/HapticWall-v2 \\
        --rows ppo-default --seeds 0 1

writes ``<out>/results.md`` (the table docs/python.md shows), ``<out>/results.csv`` (one row per
policy and seed), ``<out>/<task>/<row>/seed-<k>/`` (the envs' ``<i>.monitor.csv``, ``progress.csv``,
``model.zip``, ``eval.json``) and ``<out>/<task>-learning.png``. A finished run is kept: the
command run again resumes where it stopped. ``--jobs`` learners train at once, each in its own
process with one torch thread (2 on a 2-core machine).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
HYPERPARAMS = HERE.parent / "hyperparams"
TASKS = ["fulcrum/HapticWall-v2", "fulcrum/HapticWallHand-v2", "fulcrum/FulcrumCircle-v2"]
#: The learners: (algorithm, hyperparameters: "default" or the Zoo file's, seeds).
LEARNERS = {
    "ppo-default": ("ppo", "default", 5),
    "ppo-tuned": ("ppo", "tuned", 5),
    "sac-tuned": ("sac", "tuned", 3),
}
#: Env steps of each learner's training (the issue's budgets: 300k for PPO, 100k for SAC).
STEPS = {"ppo": 300_000, "sac": 100_000}
#: Held-out episodes per evaluation.
EPISODES = 50
#: The ``default`` rows' entry: Stable-Baselines3's defaults on 4 envs.
DEFAULT_ENTRY = {"n_envs": 4, "policy": "MlpPolicy"}


def write_json(path: Path, value) -> None:
    """Writes ``path`` atomically (a temporary file renamed over it): a run interrupted while
    writing leaves the old file or none, never half of one that a resume would choke on."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=2))
    os.replace(tmp, path)


def zoo_config(algo: str, task: str) -> dict:
    """The task's entry of the Zoo file ``hyperparams/<algo>.yml`` (as rl_zoo3 reads it)."""
    import yaml

    with open(HYPERPARAMS / f"{algo}.yml") as f:
        table = yaml.safe_load(f)  # as rl_zoo3 reads it (!!float is a standard tag)
    if task not in table:
        raise SystemExit(f"{HYPERPARAMS / (algo + '.yml')}: no entry for {task}")
    return dict(table[task])


def entry(row: str, task: str) -> dict:
    """The hyperparameters a learner row trains with on ``task``: ``DEFAULT_ENTRY``, or the
    task's entry of the row's Zoo file, as JSON has it (what a run's ``eval.json`` records
    under ``hyperparameters``, and ``stale`` compares)."""
    algo, hyper, _ = LEARNERS[row]
    cfg = DEFAULT_ENTRY if hyper == "default" else zoo_config(algo, task)
    return json.loads(json.dumps(cfg))


def entry_source(row: str, task: str) -> str:
    """Where a row's hyperparameters on ``task`` come from, for messages."""
    algo, hyper, _ = LEARNERS[row]
    if hyper == "default":
        return f"Stable-Baselines3's defaults on {DEFAULT_ENTRY['n_envs']} envs"
    return f"the {task} entry of {HYPERPARAMS / algo}.yml"


def evaluate_model(task: str, model, norm, parallel: bool | int = False) -> dict:
    """A trained model on the held-out seeds: its summary with the policy's mean action
    (deterministic, as SB3 evaluates), and under ``"sampled"`` with actions drawn from the
    policy (torch seeded with the held-out seed: the same numbers every time). The two differ
    where the policy's own noise does the work: on FulcrumCircle it excites the estimator."""
    import torch

    from fulcrum import baselines

    def policy(deterministic: bool):
        def act(obs, k):
            o = norm.normalize_obs(obs) if norm is not None else obs
            return model.predict(o, deterministic=deterministic)[0]
        return act

    row = baselines.evaluate(task, policy(True), EPISODES, parallel=parallel).summary()
    torch.manual_seed(baselines.HELD_OUT)
    if getattr(model, "use_sde", False):  # gSDE's exploration matrix, drawn again from the seed
        model.policy.reset_noise(EPISODES)
    row["sampled"] = baselines.evaluate(task, policy(False), EPISODES, parallel=parallel).summary()
    return row


def build_model(algo: str, cfg: dict, task: str, seed: int, out: Path):
    """The learner of a Zoo entry ``cfg`` (read as rl_zoo3 reads it: ``n_envs``, ``normalize``,
    ``env_wrapper``, ``policy_kwargs`` as a string, ``lin_`` schedules) on ``seed``'s training
    worlds, logging to ``out``: ``(model, venv, normalized, steps)``, ``steps`` the entry's
    budget (``n_timesteps``) or the benchmark's (STEPS)."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    import fulcrum  # noqa: F401  (registers the tasks)

    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    algo_class = {"ppo": PPO, "sac": SAC}[algo]
    cfg = dict(cfg)
    # The Zoo file's budget for its rows (what rl_zoo3 trains), STEPS for the default ones.
    zoo_steps = cfg.pop("n_timesteps", None)
    n_envs = int(cfg.pop("n_envs", 1))
    normalize = cfg.pop("normalize", False)
    if isinstance(normalize, str):  # as the Zoo does: "dict(norm_obs=True, norm_reward=False)"
        normalize = eval(normalize, {"dict": dict})
    policy = cfg.pop("policy")
    if isinstance(cfg.get("policy_kwargs"), str):
        cfg["policy_kwargs"] = eval(cfg["policy_kwargs"], {"nn": torch.nn, "dict": dict})  # as the Zoo does
    for k in ("learning_rate", "clip_range"):
        v = cfg.get(k)
        if isinstance(v, str) and v.startswith("lin_"):
            start = float(v[4:])
            cfg[k] = lambda p, s=start: p * s
    wrapper = None
    if cfg.get("env_wrapper") is not None:  # training-only wrappers (fulcrum.wrappers), as the Zoo applies them
        import gymnasium as gym
        from rl_zoo3.utils import get_wrapper_class

        wrapper = get_wrapper_class(cfg)
        plain = gym.make(task)
        wrapped = wrapper(gym.make(task))
        try:
            # The evaluation runs the task itself: a training wrapper may not change its spaces.
            if (wrapped.observation_space, wrapped.action_space) != (plain.observation_space, plain.action_space):
                raise SystemExit(f"{task}: env_wrapper {cfg['env_wrapper']!r} changes the observation or action "
                                 "space; the benchmark evaluates the task itself, so a training wrapper may "
                                 "change the reward only")
        finally:
            wrapped.close()
            plain.close()
    cfg.pop("env_wrapper", None)
    # SB3 seeds env i with seed + i: seed * n_envs gives each learner seed its own training
    # worlds (seed 1's first env would otherwise replay seed 0's second).
    venv = make_vec_env(task, n_envs=n_envs, seed=seed * n_envs, wrapper_class=wrapper,
                        monitor_dir=str(out), monitor_kwargs={"info_keywords": ("is_success",)})
    if normalize:
        kw = dict(normalize) if isinstance(normalize, dict) else {}
        kw.setdefault("gamma", cfg.get("gamma", 0.99))
        venv = VecNormalize(venv, **kw)
    model = algo_class(policy, venv, seed=seed, verbose=0, **cfg)
    model.set_logger(configure(str(out), ["csv"]))
    return model, venv, bool(normalize), int(zoo_steps or STEPS[algo])


def learner(row: str, task: str, seed: int, steps: int | None, out: Path) -> None:
    """Trains one learner row (of ``LEARNERS``) on one seed and evaluates it on the held-out
    seeds (in this process); its ``eval.json`` records the hyperparameters it trained with and
    the task's fingerprint."""
    algo = LEARNERS[row][0]
    cfg = entry(row, task)
    model, venv, normalize, budget = build_model(algo, cfg, task, seed, out)
    steps = steps or budget
    fingerprint = task_fingerprint(task)  # the task as this process has it (its build loaded at import)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    if normalize:
        venv.save(str(out / "vecnormalize.pkl"))
        venv.training = False
    # (One thread: another learner may be training beside this one.)
    result = evaluate_model(task, model, venv if normalize else None)
    done = int(model.num_timesteps)  # (PPO rounds up to whole rollouts)
    record = dict(result, train_s=wall, env_steps=done, steps_asked=steps, fps=done / wall,
                  observation_shape=list(venv.observation_space.shape), task_fingerprint=fingerprint,
                  hyperparameters=cfg)
    write_json(out / "eval.json", record)


def reevaluate(out: Path, tasks: list[str], rows: list[str]) -> None:
    """Evaluates every trained model of the task as it is now again on the held-out seeds (the
    evaluation changed: its episodes, its code): its ``eval.json`` keeps the training's figures,
    the evaluation's are new. A model of another version of the task is skipped (``stale``): a
    policy trained on one task and scored on another is no row of the table."""
    for task in tasks:
        for row in rows:
            if row not in LEARNERS:
                continue
            algo = LEARNERS[row][0]
            for d in sorted((out / task.replace("/", "_") / row).glob("seed-*")):
                if not (d / "model.zip").exists() or not (d / "eval.json").exists():
                    continue
                old = json.loads((d / "eval.json").read_text())
                why = stale(old, task, row)
                if why is not None:
                    print(f"{task} {row} {d.name}: skipped, {why}", flush=True)
                    continue
                model, norm = load_run(algo, task, d)
                result = evaluate_model(task, model, norm)
                write_json(d / "eval.json", dict(result, **training_figures(old)))
                print(f"{task} {row} {d.name}: success {old['success']:.2f} -> {result['success']:.2f} "
                      f"(sampled actions {result['sampled']['success']:.2f})", flush=True)


#: What a run's ``eval.json`` keeps from its training when it is evaluated again.
TRAINING_KEYS = ("train_s", "env_steps", "steps_asked", "fps", "observation_shape", "task_fingerprint",
                 "hyperparameters")


def training_figures(old: dict) -> dict:
    """The training's figures of a run's ``eval.json`` (``TRAINING_KEYS``, where recorded)."""
    return {k: old[k] for k in TRAINING_KEYS if k in old}


def load_run(algo: str, task: str, d: Path):
    """A trained run's model and its ``VecNormalize`` statistics (None without them)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import fulcrum  # noqa: F401  (registers the tasks)

    torch.set_num_threads(1)
    model = {"ppo": PPO, "sac": SAC}[algo].load(d / "model.zip", device="cpu")
    norm = None
    if (d / "vecnormalize.pkl").exists():
        norm = VecNormalize.load(str(d / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(task)]))
        norm.training = False
    return model, norm


def baseline_rows(task: str, out: Path) -> list[dict]:
    """The rows that need no learner, each evaluated on the held-out seeds."""
    from fulcrum import baselines as b

    path = out / task.replace("/", "_") / "baselines.json"
    if path.exists():
        rows = json.loads(path.read_text())
        if all(r.get("episodes") == EPISODES and current(r, task) for r in rows):
            return rows
        print(f"{path}: of another version of {task} or another number of episodes: evaluated again", flush=True)
    rows = []
    circle = "Circle" in task
    best, _ = b.best_constant(task)
    policies = [
        ("zero", b.zero, {}),
        ("random", b.random_policy(0), {}),
        ("constant (" + ", ".join(f"{x:.2f}" for x in best) + ")", b.constant(best), {}),
        ("circle (the paper's)", b.circle(), {}) if circle else ("scripted subject", b.zero, {"scripted": True}),
    ]
    if circle:  # the same circle twice as fast: the best of the excitations tried by hand
        policies.append(("circle, 1 s a turn", b.circle(period_s=1.0), {}))
    for name, policy, kw in policies:
        t0 = time.perf_counter()
        result = b.evaluate(task, policy, EPISODES, **kw)
        rows.append(dict(result.summary(), row=name, seed="", eval_s=time.perf_counter() - t0,
                         task_fingerprint=task_fingerprint(task)))
        print(f"{task} {name}: {rows[-1]}", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, rows)
    return rows


def run_dir(out: Path, task: str, row: str, seed: int) -> Path:
    return out / task.replace("/", "_") / row / f"seed-{seed}"


_SHAPES: dict[str, list[int]] = {}
_FINGERPRINTS: dict[str, str] = {}
#: Env steps of the rollout a task's fingerprint hashes, through its resets.
FINGERPRINT_STEPS = 3000


def observation_shape(task: str) -> list[int]:
    """The task's observation shape as it is now (a model trained on another no longer fits)."""
    if task not in _SHAPES:
        import gymnasium as gym

        import fulcrum  # noqa: F401  (registers the tasks)

        _SHAPES[task] = list(gym.make(task).observation_space.shape)
    return _SHAPES[task]


def task_fingerprint(task: str) -> str:
    """The task as it is now, known by what it does: the SHA-256 of its registered arguments,
    its time limit, and a seeded rollout of ``FINGERPRINT_STEPS`` env steps (every observation,
    reward, ending and ``is_success``, through its resets and redraws). Each episode of it holds
    an aim drawn from the action space, with noise; on a FulcrumCircle every other episode runs
    the paper's circle at 1 s a turn instead. It is a proxy: a change of the observation, the
    reward, the endings, the dynamics or the drawn settings is caught where the rollout meets
    it, which a comparison of shapes would not do (FulcrumCircle-v2's forfeit kept the shape);
    what the rollout never meets is not (no task diverges in it; ``tests/test_learning.py`` and
    docs/python.md list what each task's rollout meets). Values are hashed as float32: the same
    on every run on one machine (same seed, same numbers); on another machine's floating point,
    or with other versions of numpy or Gymnasium, runs may count as stale and train again."""
    if task not in _FINGERPRINTS:
        h, _ = fingerprint_rollout(task)
        _FINGERPRINTS[task] = h
    return _FINGERPRINTS[task]


def fingerprint_rollout(task: str, steps: int = FINGERPRINT_STEPS) -> tuple[str, list]:
    """``task_fingerprint``'s hash and the endings its rollout met, each (ending, is_success)
    (``"time limit"`` for a truncation)."""
    import gymnasium as gym

    import fulcrum  # noqa: F401  (registers the tasks)

    env = gym.make(task)
    try:
        return _hash_rollout(env, task, steps)
    finally:
        env.close()


def _hash_rollout(env, task: str, steps: int) -> tuple[str, list]:
    from fulcrum import baselines

    h = hashlib.sha256(repr((task, sorted(env.spec.kwargs.items()), env.spec.max_episode_steps)).encode())
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    circle = baselines.circle(period_s=1.0) if "Circle" in task else None
    obs, _ = env.reset(seed=0)
    aim, episode, k, endings = rng.uniform(low, high), 0, 0, []
    h.update(np.asarray(obs, np.float32).tobytes())
    for _ in range(steps):
        if circle is not None and episode % 2 == 1:
            action = circle(np.asarray(obs)[None], k)[0]
        else:
            action = np.clip(aim + 0.3 * rng.uniform(low, high), low, high).astype(np.float32)
        obs, r, term, trunc, info = env.step(action)
        k += 1
        h.update(np.asarray(obs, np.float32).tobytes())
        h.update(np.array([r, term, trunc, bool(info.get("is_success"))], np.float32).tobytes())
        if term or trunc:
            endings.append((info.get("ending") if term else "time limit", bool(info.get("is_success"))))
            obs, _ = env.reset()
            aim, episode, k = rng.uniform(low, high), episode + 1, 0
            h.update(np.asarray(obs, np.float32).tobytes())
    return h.hexdigest(), endings


def stale(e: dict, task: str, row: str | None = None) -> str | None:
    """Why a run's evaluation is not of the task as it is now (it must train again), or None;
    with a learner ``row``, also why it was not trained with the row's hyperparameters as they
    are now (an entry of the Zoo file changed since)."""
    if e.get("task_fingerprint") != task_fingerprint(task):
        return _other_task(e, task)
    if row is None:
        return None
    want, have = entry(row, task), e.get("hyperparameters")
    if have is None:
        return (f"trained before the benchmark recorded its hyperparameters ({row}'s are "
                f"{entry_source(row, task)}): train it again")
    have = dict(have)
    if have.get("n_timesteps") != e.get("steps_asked"):  # trained for --steps: the file's budget was not used
        have.pop("n_timesteps", None)
        want.pop("n_timesteps", None)
    changed = [f"{k} {_shown(have, k)} -> {_shown(want, k)}" for k in sorted(set(have) | set(want))
               if have.get(k, _UNSET) != want.get(k, _UNSET)]
    if changed:
        return (f"trained with other hyperparameters than {row}'s ({entry_source(row, task)}; "
                f"{'; '.join(changed)}): train it again")
    return None


_UNSET = object()


def _shown(cfg: dict, key: str) -> str:
    """An entry's value of ``key`` as a message shows it (``unset`` where it has none)."""
    return repr(cfg[key]) if key in cfg else "unset"


def _other_task(e: dict, task: str) -> str:
    """Why a run of another fingerprint is not of ``task`` as it is now."""
    shape = e.get("observation_shape")
    if "task_fingerprint" not in e:
        return (f"trained before the benchmark recorded the task's fingerprint (observation of "
                f"{shape if shape is not None else 'unrecorded'} values; {task} observes "
                f"{observation_shape(task)}): train it again")
    if shape != observation_shape(task):
        return f"trained on an observation of {shape} values; {task} observes {observation_shape(task)}: train it again"
    return f"trained on another version of {task} (its reward, endings or dynamics changed since): train it again"


def current(e: dict, task: str, row: str | None = None) -> bool:
    """Whether a run's evaluation was of the task (and the row's hyperparameters) as it is now
    (``stale`` says why not)."""
    return stale(e, task, row) is None


def finished(d: Path, task: str, row: str, steps: int | None) -> bool:
    """A run of the task and the row's hyperparameters as they are now, evaluated on as many
    episodes as asked, trained as long as asked (``--steps``; without it, any budget the row's
    file gives)."""
    p = d / "eval.json"
    if not p.exists():
        return False
    e = json.loads(p.read_text())
    return (e.get("episodes") == EPISODES and current(e, task, row)
            and (steps is None or e.get("steps_asked", e.get("env_steps")) == steps))


#: What a run's training writes; cleared before it trains again (a stale run's statistics or
#: monitor files would otherwise be read with the new model's).
TRAINING_FILES = ("model.zip", "vecnormalize.pkl", "progress.csv", "eval.json", "*.monitor.csv")


def clear_run(d: Path) -> None:
    """Removes what an earlier training of run ``d`` wrote (``TRAINING_FILES``)."""
    for pattern in TRAINING_FILES:
        for f in d.glob(pattern):
            f.unlink()


def train_all(jobs: list[tuple[str, str, int]], out: Path, n_jobs: int, steps: int | None) -> list[tuple]:
    """Runs every learner not yet evaluated, ``n_jobs`` processes at once; returns the failed."""
    todo = [j for j in jobs if not finished(run_dir(out, *j), j[0], j[1], steps)]
    running: list[tuple[subprocess.Popen, tuple, object]] = []
    failed = []
    while todo or running:
        while todo and len(running) < n_jobs:
            task, row, seed = todo.pop(0)
            d = run_dir(out, task, row, seed)
            d.mkdir(parents=True, exist_ok=True)
            clear_run(d)
            cmd = [sys.executable, __file__, "--train", row, task, str(seed), str(d),
                   "--episodes", str(EPISODES)]
            if steps:
                cmd += ["--steps", str(steps)]
            log = open(d / "train.log", "w")
            running.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), (task, row, seed), log))
            print(f"started {task} {row} seed {seed}", flush=True)
        time.sleep(2)
        for p, j, log in list(running):
            if p.poll() is not None:
                running.remove((p, j, log))
                log.close()
                state = "done" if p.returncode == 0 else f"FAILED (exit {p.returncode}, {run_dir(out, *j) / 'train.log'})"
                if p.returncode != 0:
                    failed.append(j)
                print(f"{j[0]} {j[1]} seed {j[2]}: {state}", flush=True)
    return failed


def curve(d: Path, window: int = 20) -> tuple[np.ndarray, np.ndarray] | None:
    """Env steps and the success rate of the last ``window`` training episodes, from the
    envs' monitor files (SB3's own ``rollout/success_rate`` averages the last 100 episodes:
    on 1000-step episodes, a third of PPO's budget)."""
    episodes = []
    monitors = sorted(d.glob("*.monitor.csv"))
    for m in monitors:
        with open(m) as f:
            f.readline()  # Monitor's JSON header
            steps = 0
            for r in csv.DictReader(f):
                steps += int(r["l"])
                episodes.append((steps, r["is_success"] in ("True", "1", "1.0")))
    if len(episodes) < window:
        return None
    episodes.sort()
    # The envs step in lockstep: env steps in all = one env's steps times the number of envs.
    x = np.array([s for s, _ in episodes], float) * len(monitors)
    ok = np.array([o for _, o in episodes], float)
    rate = np.convolve(ok, np.ones(window) / window, mode="valid")
    return x[window - 1 :], rate


def seeds_of(out: Path, task: str, row: str, asked: list[int] | None) -> list[int]:
    """The seeds asked for, or every seed found."""
    if asked is not None:
        return list(asked)
    found = sorted(int(p.name[5:]) for p in (out / task.replace("/", "_") / row).glob("seed-*"))
    return found or list(range(LEARNERS[row][2]))


def learner_line(task: str, label: str, evals: list[dict], measure: str) -> str:
    """One learner row of the table: the mean ± std (sample) over the seeds' evaluations."""
    r = np.array([e["return"] for e in evals])
    s = np.array([e["success"] for e in evals])
    m = np.array([e[measure] for e in evals])
    sd = (lambda x: x.std(ddof=1)) if len(evals) > 1 else (lambda x: 0.0)  # noqa: E731
    pen = f", penetration {1e3 * np.mean([e['penetration'] for e in evals]):.2f} mm" if measure == "slid" else ""
    return (f"| {task} | {label} | {len(evals)} | {r.mean():.1f} ± {sd(r):.1f} | "
            f"{100 * s.mean():.0f} ± {100 * sd(s):.0f} % (per seed: {', '.join(f'{100 * x:.0f}' for x in s)}) | "
            f"{measure} {1e3 * m.mean():.1f} ± {1e3 * sd(m):.1f} mm{pen} |")


def report(tasks: list[str], rows: list[str], out: Path, baselines_by_task: dict,
           seeds: list[int] | None = None) -> None:
    md = ["| task | policy | seeds | return | success | measure |", "|---|---|---|---|---|---|"]
    flat = []
    for task in tasks:
        measure = "error" if "Circle" in task else "slid"
        unit = ("mm", 1e3)
        for b in baselines_by_task.get(task, []):
            md.append(f"| {task} | {b['row']} | – | {b['return']:.1f} ± {b['return_std']:.1f} | "
                      f"{100 * b['success']:.0f} % | {measure} {unit[1] * b[measure]:.1f} ± {unit[1] * b[measure + '_std']:.1f} {unit[0]}"
                      + (f", penetration {1e3 * b['penetration']:.2f} mm" if measure == "slid" else "") + " |")
            flat.append(dict(task=task, **b))
        for row in rows:
            if row not in LEARNERS:
                continue
            evals = []
            for seed in seeds_of(out, task, row, seeds):
                p = run_dir(out, task, row, seed) / "eval.json"
                if p.exists():
                    e = json.loads(p.read_text())
                    why = stale(e, task, row)
                    if why is not None:
                        print(f"left out of the table: {p}, {why}", flush=True)
                        continue
                    evals.append(e)
                    sampled = {f"sampled_{k}": v for k, v in e.get("sampled", {}).items()}
                    kept = {k: v for k, v in e.items() if k not in ("sampled", "hyperparameters")}
                    flat.append(dict(task=task, row=row, seed=seed, **kept, **sampled))
            if not evals:
                continue
            fps = np.mean([e["fps"] for e in evals])
            md.append(learner_line(task, f"{row} ({evals[0]['env_steps'] // 1000}k steps, {fps:.0f} steps/s)",
                                   evals, measure))
            if all("sampled" in e for e in evals):
                md.append(learner_line(task, f"{row}, sampled actions", [e["sampled"] for e in evals], measure))
    md.append("")
    md.append(f"Each row on the same {EPISODES} held-out seeds. Baseline rows: mean ± std over the "
              "episodes; learner rows: the mean ± std (sample) over the seeds of each seed's mean. "
              "The measure: the distance slid in soft contact (HapticWall; and the mean true "
              "penetration) or the fulcrum error at the end (FulcrumCircle).")
    (out / "results.md").write_text("\n".join(md) + "\n")
    keys = sorted({k for r in flat for k in r})
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(flat)
    print("\n".join(md))
    plot(tasks, rows, out)


def plot(tasks: list[str], rows: list[str], out: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no learning curves")
        return
    for task in tasks:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        drawn = False
        for row, color in zip(LEARNERS, ["tab:blue", "tab:green", "tab:red"]):
            if row not in rows:
                continue
            labelled = False
            for seed in seeds_of(out, task, row, None):
                c = curve(run_dir(out, task, row, seed))
                if c is not None:
                    ax.plot(*c, color=color, alpha=0.7, label=None if labelled else row)
                    labelled = drawn = True
        if not drawn:
            plt.close(fig)
            continue
        ax.set_xlabel("env steps (50 Hz)")
        ax.set_ylabel("success rate (last 20 training episodes)")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(task, fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"{task.replace('/', '_')}-learning.png", dpi=110)
        plt.close(fig)


def main() -> None:
    global EPISODES
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("out/benchmark"))
    ap.add_argument("--tasks", nargs="+", default=TASKS)
    ap.add_argument("--rows", nargs="+", default=["baselines", *LEARNERS],
                    help="baselines, ppo-default, ppo-tuned, sac-tuned")
    ap.add_argument("--seeds", nargs="+", type=int, help="the learners' seeds (default: 5 for PPO, 3 for SAC)")
    ap.add_argument("--steps", type=int, help="env steps per learner (default: PPO 300k, SAC 100k)")
    ap.add_argument("--episodes", type=int, default=EPISODES, help="held-out episodes per evaluation")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="learners trained at once")
    ap.add_argument("--no-train", action="store_true",
                    help="train nothing: report what is there (with --reevaluate, evaluated again)")
    ap.add_argument("--reevaluate", action="store_true",
                    help="evaluate the trained models of the task as it is now again (after a change of the "
                         "evaluation), then report")
    ap.add_argument("--train", nargs=4, metavar=("ROW", "TASK", "SEED", "DIR"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    EPISODES = args.episodes
    if args.train:
        row, task, seed, d = args.train
        if row not in LEARNERS:
            ap.error(f"--train: unknown row {row!r}; the rows are {', '.join(LEARNERS)}")
        learner(row, task, int(seed), args.steps, Path(d))
        return
    if args.jobs < 1 or args.episodes < 1:
        ap.error("--jobs and --episodes must be at least 1")
    unknown = [r for r in args.rows if r != "baselines" and r not in LEARNERS]
    if unknown:
        ap.error(f"--rows: unknown {unknown}; the rows are baselines, {', '.join(LEARNERS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    import fulcrum  # noqa: F401

    if args.reevaluate:
        reevaluate(args.out, args.tasks, args.rows)
        for t in args.tasks:  # the baselines of the changed task too
            (args.out / t.replace("/", "_") / "baselines.json").unlink(missing_ok=True)
    base = {t: baseline_rows(t, args.out) for t in args.tasks} if "baselines" in args.rows else {}
    jobs = [
        (task, row, seed)
        for row in args.rows if row in LEARNERS
        for task in args.tasks
        for seed in (args.seeds if args.seeds is not None else range(LEARNERS[row][2]))
    ]
    failed = [] if args.no_train else train_all(jobs, args.out, args.jobs, args.steps)
    report(args.tasks, args.rows, args.out, base, args.seeds)
    if failed:
        sys.exit(f"{len(failed)} learner runs failed: " + ", ".join(f"{t} {r} seed {s}" for t, r, s in failed))


if __name__ == "__main__":
    main()
