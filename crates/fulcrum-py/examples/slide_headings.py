"""Which way a trained HapticWall policy slides, world by world: the diagnosis behind the
benchmark's HapticWall rows.

On a randomized HapticWall (``-v2``) the wall is tilted 5-20 degrees at a random heading, and
which way the tip slides decides the episode: slid uphill, the instrument lies flat (90 degrees,
the ``inside-body`` ending) before it is fully inserted. This script runs a model the benchmark
trained (its ``model.zip``, and ``vecnormalize.pkl`` where there is one) on the held-out seeds
with its mean action and prints, per world, the heading the tip slid (from the true tip's start
to its end, in the horizontal plane, degrees), the wall's downhill heading (from the wall's
normal, the observation's last three values), the cosine between the two, and the ending; then
the spread of the slide headings and the success rate uphill and downhill. A policy that reads
the wall turns its slide with the wall; one that does not slides at one heading whatever the
wall, and succeeds where that heading happens to suit it. Usage (the ``rl`` extra)::

    python crates/fulcrum-py/examples/slide_headings.py out/benchmark/fulcrum_HapticWall-v2/ppo-tuned/seed-0
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def resultant_length(angles_rad: np.ndarray) -> float:
    """The mean resultant length of angles: 1 if they are all one, near 0 if spread all round
    (about 1/sqrt(n) for n uniform ones)."""
    return float(np.hypot(np.mean(np.cos(angles_rad)), np.mean(np.sin(angles_rad))))


def slides(task: str, act, episodes: int) -> dict[str, np.ndarray]:
    """Runs ``act`` (a batch of observations to a batch of actions) on the benchmark's held-out
    worlds of ``task`` (one vector env seeded ``HELD_OUT``, as ``fulcrum.baselines.evaluate``):
    per world the heading the true tip slid (start to end, horizontal, rad), the wall's downhill
    heading (the horizontal part of its normal, the observation's last three values), the cosine
    between them, the success and the ending; and the slide's horizontal length and rise, m."""
    import gymnasium as gym

    from fulcrum.baselines import HELD_OUT

    n = episodes
    env = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point", parallel=False)
    obs, info = env.reset(seed=HELD_OUT)
    normal = obs[:, -3:].astype(float)
    down = np.arctan2(normal[:, 1], normal[:, 0])
    start = np.asarray(info["true_tip"], float)
    end = start.copy()
    ending = np.array([""] * n, dtype=object)
    success = np.zeros(n, bool)
    done = np.zeros(n, bool)
    while not done.all():
        obs, _, terminated, truncated, info = env.step(act(obs))
        for i in np.flatnonzero(~done & (terminated | truncated)):
            end[i] = info["true_tip"][i]
            ending[i] = info["ending"][i] if terminated[i] else "time limit"
            success[i] = bool(info["is_success"][i])
            done[i] = True
    env.close()
    d = end - start
    slide = np.arctan2(d[:, 1], d[:, 0])
    return {"slide": slide, "downhill": down, "cos": np.cos(slide - down), "success": success,
            "ending": ending, "distance": np.hypot(d[:, 0], d[:, 1]), "rise": d[:, 2]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a benchmark run's folder (with model.zip)")
    ap.add_argument("--task", default="fulcrum/HapticWall-v2")
    ap.add_argument("--episodes", type=int, default=50)
    args = ap.parse_args()

    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import fulcrum  # noqa: F401  (registers the tasks)

    torch.set_num_threads(1)
    if not 1 <= args.episodes <= 10_000:
        ap.error(f"--episodes {args.episodes}: must be in [1, 10000]")
    try:
        spec = gym.spec(args.task)
    except gym.error.Error as e:
        ap.error(f"--task {args.task}: {e}")
    if "HapticWall" not in str(spec.entry_point) or not spec.kwargs.get("randomize"):
        ap.error(f"--task {args.task}: not a randomized HapticWall (its wall is not drawn)")
    model_path = args.run / "model.zip"
    if not model_path.is_file():
        ap.error(f"{model_path}: no such file (a benchmark run's folder holds model.zip)")
    # The benchmark's folders name the row (`ppo-default`, `sac-tuned`, ...); either loads.
    first, second = (SAC, PPO) if "sac" in args.run.parent.name else (PPO, SAC)
    try:
        model = first.load(model_path, device="cpu")
    except (KeyError, TypeError, ValueError, RuntimeError):
        model = second.load(model_path, device="cpu")
    env = gym.make(args.task)
    if model.observation_space.shape != env.observation_space.shape:
        ap.error(f"{model_path}: the model reads {model.observation_space.shape[0]} values, {args.task} observes "
                 f"{env.observation_space.shape[0]} (trained on another version of the task?)")
    norm = None
    if (args.run / "vecnormalize.pkl").exists():
        norm = VecNormalize.load(str(args.run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(args.task)]))
        norm.training = False

    def act(obs):
        o = norm.normalize_obs(obs) if norm is not None else obs
        return model.predict(o, deterministic=True)[0]

    r = slides(args.task, act, args.episodes)
    slide, down, cos, success, ending = r["slide"], r["downhill"], r["cos"], r["success"], r["ending"]
    print(f"{'world':>5} {'slid to':>8} {'downhill':>9} {'cos':>6}  ending")
    for i in range(len(slide)):
        print(f"{i:>5} {np.degrees(slide[i]):>7.0f}° {np.degrees(down[i]):>8.0f}° {cos[i]:>+6.2f}  {ending[i]}")
    print(f"\nmean resultant length (1: one heading; ~{1 / np.sqrt(len(slide)):.2f}: spread all round): "
          f"slide headings {resultant_length(slide):.2f}, downhill headings {resultant_length(down):.2f}")
    for name, m in [("uphill (cos < 0)", cos < 0), ("downhill (cos >= 0)", cos >= 0)]:
        rate = f"{100 * success[m].mean():.0f} %" if m.any() else "–"
        print(f"{name}: {m.sum()} worlds, success {rate}")
    print(f"all: success {100 * success.mean():.0f} %")


if __name__ == "__main__":
    main()
