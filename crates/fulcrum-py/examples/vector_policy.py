"""A simple policy in the vector environment: 16 haptic-wall worlds stepped in parallel in Rust.

The policy slides the tip along the wall (+y) at a constant speed, pressing lightly: the
action ``[0, slide, -0.05]`` moves the tip the hand aims at (1 = 0.1 m/s). Each environment runs its
own slide speed, so the output shows the first episode's return, how it ended and how far the
tip slid in soft contact against it. Usage::

    python crates/fulcrum-py/examples/vector_policy.py --steps 1000 --plot returns.png
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import fulcrum  # noqa: F401  (registers the environments)


def run(num_envs: int = 16, steps: int = 1000, seed: int = 0):
    envs = gym.make_vec("fulcrum/HapticWall-v1", num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=seed)
    slide = np.linspace(0.0, 0.75, num_envs)  # set-point speed along y, 1 = 0.1 m/s
    actions = np.stack([np.zeros(num_envs), slide, np.full(num_envs, -0.05)], axis=1)
    episode = np.zeros(num_envs)
    first: list[tuple[float, str, float] | None] = [None] * num_envs
    for _ in range(steps):
        obs, rewards, terminated, truncated, info = envs.step(actions)
        episode += rewards
        for k in np.flatnonzero(terminated | truncated):
            if first[k] is None:
                first[k] = (episode[k], info["ending"][k] or "time limit", info["slid"][k])
            episode[k] = 0.0
    envs.close()
    return slide, [f if f is not None else (episode[k], "running", float("nan")) for k, f in enumerate(first)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", default=None, help="PNG file of the return against the slide action")
    args = ap.parse_args()
    slide, returns = run(args.envs, args.steps, args.seed)
    for s, (r, ending, slid) in zip(slide, returns):
        print(f"slide {100 * s:5.1f} mm/s: return {r:8.2f}, {ending}, {1e3 * slid:6.1f} mm slid in contact")
    returns = [r for r, _, _ in returns]
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(slide, returns, "o-")
        ax.set_xlabel("slide action (1 = 0.1 m/s)")
        ax.set_ylabel("return of the first episode")
        ax.set_title("fulcrum/HapticWall-v1, 16 worlds in parallel")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"-> {args.plot}")


if __name__ == "__main__":
    main()
