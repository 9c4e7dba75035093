"""RLlib PPO (new API stack) through ``examples/train_rllib.py``: two env runners, each stepping a
fulcrum vector env, two iterations, a checkpoint written and restored.

Skipped unless the optional ``ray[rllib]`` (and torch) is installed. Takes about a minute on two
cores (most of it starting Ray and its actors, twice: once trained, once restored).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason='RLlib is an optional extra: pip install "ray[rllib]"')
pytest.importorskip("torch", reason="RLlib's PPO here needs torch")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "train_rllib.py"
BATCH = 400  # env steps per iteration: 100 per world (2 runners x 2 worlds)
ITERATIONS = 2


def _example():
    spec = importlib.util.spec_from_file_location("fulcrum_example_train_rllib", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (so the env creator can be shipped to the runners by value)
    spec.loader.exec_module(module)
    return module


def test_rllib_ppo_two_runners_checkpoint(tmp_path):
    import gymnasium as gym
    import ray
    from ray.rllib.algorithms.algorithm import Algorithm

    import fulcrum  # noqa: F401  (registers the tasks in this process too)

    ex = _example()
    args = ex.parse_args([
        "--env", "fulcrum/FulcrumCircle-v2",
        "--runners", "2",
        "--envs-per-runner", "2",
        "--iterations", str(ITERATIONS),
        "--train-batch-size", str(BATCH),
        "--minibatch-size", "100",
        "--epochs", "2",
        "--out", str(tmp_path / "checkpoint"),
    ])
    env = gym.make(args.env)
    obs, _ = env.reset(seed=123)
    env.close()

    # Two CPUs: one per runner (the learner runs in this process).
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        ex.register_fulcrum_env()
        algo = ex.build_config(args).build_algo()
        before = ex.policy_action(algo.get_module(), obs)
        summary = ex.train(args, algo)
        trained = ex.policy_action(algo.get_module(), obs)
        algo.stop()  # (frees its runners' CPUs for the restored algorithm's)

        # Both runners sampled, each through its vector env of two worlds.
        runners = sorted(summary["runners"], key=lambda r: r["worker_index"])
        assert [r["worker_index"] for r in runners] == [1, 2], runners
        for r in runners:
            assert r["env"] == "FulcrumCircleVector" and r["num_envs"] == 2, r
            assert r["env_steps"] >= BATCH // 2 and r["sample_s"] > 0, r
        assert summary["env_steps"] >= ITERATIONS * BATCH, summary["env_steps"]
        assert summary["env_steps_per_s"] > 0

        history = summary["history"]
        assert len(history) == ITERATIONS
        for row in history:
            assert row["env_steps"] >= BATCH, row
            # (the untrained Gaussian policy ends episodes early: several end every iteration)
            assert row["episodes"] > 0, row
            assert math.isfinite(row["episode_return_mean"]), row
        assert history[-1]["env_steps_lifetime"] == sum(row["env_steps"] for row in history)

        # The updates reached the policy, and the checkpoint restores exactly that policy.
        assert np.all(np.isfinite(trained)) and trained.shape == (3,)
        assert not np.array_equal(before, trained), (before, trained)
        checkpoint = Path(summary["checkpoint"])
        assert checkpoint.is_dir() and any(checkpoint.iterdir())
        restored = Algorithm.from_checkpoint(str(checkpoint))
        try:
            action = ex.policy_action(restored.get_module(), obs)
        finally:
            restored.stop()
        assert action.shape == (3,) and action.dtype == np.float32
        assert np.all(np.isfinite(action))
        assert np.all(action >= -1.0) and np.all(action <= 1.0)
        np.testing.assert_allclose(action, trained, rtol=0, atol=1e-6)
    finally:
        ray.shutdown()
