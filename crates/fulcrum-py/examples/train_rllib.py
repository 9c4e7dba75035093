"""Trains RLlib PPO (new API stack, torch on CPU) on a fulcrum task, with env runners that each
step a Gymnasium vector of worlds inside Rust.

Needs the optional extra ``pip install "ray[rllib]"`` (and torch; on a CPU-only machine install
torch's CPU build first, ``pip install torch --index-url https://download.pytorch.org/whl/cpu``).
Ray is never a dependency of the package.

How the work is split: ``--runners`` env runners (Ray actors, separate processes, one CPU each
unless ``--env-threads``) each build one ``fulcrum`` vector env of ``--envs-per-runner`` worlds
through ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``
(RLlib's ``gym_env_vectorize_mode=VECTOR_ENTRY_POINT``: RLlib does not wrap single envs in a
``SyncVectorEnv``), so one policy forward pass and one Rust call step all of a runner's worlds.
The PPO learner runs in this (the driver) process. Each runner imports ``fulcrum`` itself (the env
creator below does it), which registers the tasks in that process.

On a laptop (a local Ray instance, started and stopped by the script)::

    python crates/fulcrum-py/examples/train_rllib.py --iterations 20 --out out/rllib

On a Ray cluster: install the fulcrum package (and ``ray[rllib]``, torch, the same versions) on
every machine, then::

    ray start --head                       # on the head machine (prints its address)
    ray start --address=<head>:6379        # on each other machine
    python crates/fulcrum-py/examples/train_rllib.py --address auto --runners 16 --envs-per-runner 8

on the head (``--address ray://<head>:10001`` runs it from a machine outside the cluster through
Ray Client). ``--out`` writes a checkpoint (``algo.save``); restore it with
``ray.rllib.algorithms.algorithm.Algorithm.from_checkpoint(path)`` (with ``fulcrum`` importable,
the env registered again: ``register_fulcrum_env``). Each iteration prints the mean episode return
(RLlib's moving window over the last 100 episodes, not only the iteration's) and the env steps
sampled; the end, env steps per second.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: The name the env creator is registered under in Ray's registry.
RLLIB_ENV = "fulcrum-rllib"


def make_fulcrum_env(config: dict[str, Any]):
    """RLlib's env creator; runs inside each env runner process.

    ``config`` is the ``env_config`` (``env_id``, ``parallel`` and any task keyword), plus
    ``num_envs`` when RLlib asks for a vector env (``VECTOR_ENTRY_POINT``).
    """
    import gymnasium as gym
    import torch

    import fulcrum  # noqa: F401  (registers the fulcrum/* tasks in this process)

    # The runner's policy inference: one torch thread (a runner owns one core).
    torch.set_num_threads(1)
    cfg = dict(config)
    env_id = cfg.pop("env_id")
    parallel = cfg.pop("parallel", False)
    num_envs = cfg.pop("num_envs", None)
    if num_envs is None:  # a single env (RLlib's SYNC/ASYNC modes)
        return gym.make(env_id, **cfg)
    # The vector of worlds stepped in Rust. parallel=False: the runner's thread steps them all
    # (spinning helper threads only cost when each runner has a single core).
    return gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", parallel=parallel, **cfg
    )


def counting_env_runner_cls():
    """RLlib's ``SingleAgentEnvRunner``, counting the env steps it sampled and the time it spent
    sampling (its ``num_env_steps_sampled_lifetime`` is the algorithm's global count, synced to
    every runner, and RLlib's timers are moving averages)."""
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    class CountingEnvRunner(SingleAgentEnvRunner):
        fulcrum_env_steps = 0
        fulcrum_sample_s = 0.0

        def sample(self, *args, **kwargs):
            t = time.perf_counter()
            episodes = super().sample(*args, **kwargs)
            self.fulcrum_sample_s += time.perf_counter() - t
            self.fulcrum_env_steps += sum(len(e) for e in episodes)
            return episodes

    return CountingEnvRunner


def register_fulcrum_env() -> None:
    """Registers :func:`make_fulcrum_env` with Ray (after ``ray.init``)."""
    from ray.tune.registry import register_env

    module = sys.modules.get(make_fulcrum_env.__module__)
    if make_fulcrum_env.__module__ != "__main__" and module is not None:
        # Imported (a test, a notebook): the runners could not import this file by its module
        # name, so the creator is shipped to them by value.
        from ray import cloudpickle

        cloudpickle.register_pickle_by_value(module)
    register_env(RLLIB_ENV, make_fulcrum_env)


def build_config(args: argparse.Namespace):
    """The PPO config (new API stack: RLModule, Learner, EnvRunner)."""
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    threads = max(1, args.env_threads)
    return (
        PPOConfig()
        .environment(
            RLLIB_ENV,
            env_config={"env_id": args.env, "parallel": False if threads == 1 else threads},
        )
        .framework("torch")
        .env_runners(
            env_runner_cls=counting_env_runner_cls(),
            num_env_runners=args.runners,
            num_envs_per_env_runner=args.envs_per_runner,
            gym_env_vectorize_mode=gym.VectorizeMode.VECTOR_ENTRY_POINT,
            num_cpus_per_env_runner=threads,
            rollout_fragment_length="auto",  # train batch / (runners * envs per runner)
        )
        .learners(num_learners=0)  # the learner in the driver, torch on CPU
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.epochs,
            lr=args.lr,
            gamma=args.gamma,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
        .debugging(seed=args.seed)
    )


def policy_action(module, obs: np.ndarray) -> np.ndarray:
    """The deterministic action (the Gaussian's mean, mapped to the action bounds as RLlib's
    module-to-env connector does: [-1, 1] here, clipped) of an RLModule for one observation."""
    import torch

    with torch.no_grad():
        out = module.forward_inference({"obs": torch.as_tensor(obs[None], dtype=torch.float32)})
        dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
        raw = dist.to_deterministic().sample()[0].numpy()
    return np.clip(raw, -1.0, 1.0).astype(np.float32)


def _get(d: dict, *keys: str, default: Any = math.nan) -> Any:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def train(args: argparse.Namespace, algo=None) -> dict[str, Any]:
    """Runs ``args.iterations`` PPO iterations (Ray already initialized) of ``algo`` (default: a
    new one from :func:`build_config`; or one built or restored by the caller). Returns the
    per-iteration figures, the env steps each runner sampled, the throughput and the checkpoint
    path, and leaves the algorithm in ``summary["algo"]`` (stop it when done)."""
    import torch

    torch.set_num_threads(max(1, args.learner_threads))
    register_fulcrum_env()
    t0 = time.perf_counter()
    if algo is None:
        algo = build_config(args).build_algo()
    built_s = time.perf_counter() - t0

    history = []
    t_train = time.perf_counter()
    for it in range(1, args.iterations + 1):
        t_it = time.perf_counter()
        result = algo.train()
        row = {
            "iteration": it,
            "wall_s": time.perf_counter() - t_it,
            "episode_return_mean": float(_get(result, "env_runners", "episode_return_mean")),
            "episodes": int(_get(result, "env_runners", "num_episodes", default=0)),
            "env_steps": int(_get(result, "env_runners", "num_env_steps_sampled", default=0)),
            "env_steps_lifetime": int(
                _get(result, "env_runners", "num_env_steps_sampled_lifetime", default=0)
            ),
        }
        history.append(row)
        print(
            f"iter {it:4d}  return {row['episode_return_mean']:9.3f}  "
            f"({row['episodes']} episodes)  env steps {row['env_steps']:7d}  "
            f"(total {row['env_steps_lifetime']})  {row['wall_s']:.1f} s",
            flush=True,
        )
    train_s = time.perf_counter() - t_train

    # What each remote runner sampled over the run, and the vector env it steps.
    per_runner = algo.env_runner_group.foreach_env_runner(
        lambda r: {
            "worker_index": r.worker_index,
            "env_steps": int(r.fulcrum_env_steps),
            "sample_s": float(r.fulcrum_sample_s),
            "env": type(r.env.unwrapped).__name__,
            "num_envs": int(r.env.num_envs),
        },
        local_env_runner=False,
    )
    total = sum(r["env_steps"] for r in per_runner)
    summary = {
        "history": history,
        "runners": per_runner,
        "env_steps": total,
        "build_s": built_s,
        "train_s": train_s,
        "env_steps_per_s": total / train_s if train_s > 0 else math.nan,
        "checkpoint": None,
        "algo": algo,
    }
    for r in per_runner:
        rate = r["env_steps"] / r["sample_s"] if r["sample_s"] > 0 else math.nan
        print(
            f"runner {r['worker_index']}: {r['env_steps']} env steps on {r['env']} "
            f"(num_envs={r['num_envs']}), {rate:.0f} env steps/s while sampling"
        )
    print(
        f"{total} env steps in {train_s:.1f} s of training: {summary['env_steps_per_s']:.0f} "
        f"env steps/s (sampling and PPO updates; the algorithm built in {built_s:.1f} s)"
    )
    if args.out is not None:
        out = Path(args.out).resolve()
        out.mkdir(parents=True, exist_ok=True)
        saved = algo.save(str(out))
        summary["checkpoint"] = str(getattr(getattr(saved, "checkpoint", None), "path", out))
        print(f"checkpoint: {summary['checkpoint']}")
    return summary


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--env", default="fulcrum/FulcrumCircle-v2", help="a registered fulcrum task")
    ap.add_argument("--runners", type=int, default=2, help="env runners (Ray actors)")
    ap.add_argument("--envs-per-runner", type=int, default=8,
                    help="worlds in each runner's vector env")
    ap.add_argument("--env-threads", type=int, default=1,
                    help="threads (and CPUs reserved) per runner stepping its worlds "
                    "(1: the runner's own thread)")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--train-batch-size", type=int, default=4000, help="env steps per iteration")
    ap.add_argument("--minibatch-size", type=int, default=256)
    ap.add_argument("--epochs", type=int, default=10, help="passes over each batch")
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--learner-threads", type=int, default=1,
                    help="torch threads of the learner (in the driver)")
    ap.add_argument("--address", default=None,
                    help='Ray address: none, a new local instance; "auto", the running cluster '
                    "(on one of its machines); ray://<head>:10001, through Ray Client")
    ap.add_argument("--out", type=Path, default=None, help="write a checkpoint here (algo.save)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    import ray

    if args.address is None:
        ray.init(include_dashboard=False)
    else:
        ray.init(address=args.address)
    try:
        summary = train(args)
        summary["algo"].stop()
    finally:
        ray.shutdown()


if __name__ == "__main__":
    main()
