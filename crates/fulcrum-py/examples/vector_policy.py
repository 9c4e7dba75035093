"""A simple policy in the vector environment: 16 haptic-wall worlds stepped in parallel in Rust.

The policy pushes the tip gently onto the wall and slides it along x: a force
``[slide, 0, -press]`` on the handle, with the pressing force backed off as the rendered wall
force (observed through the tip estimates) builds up. Each environment runs its own slide
force, so the plot shows the return against it. Usage::

    python crates/fulcrum-py/examples/vector_policy.py --steps 5000 --plot returns.png
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import fulcrum  # noqa: F401  (registers the environments)


def run(num_envs: int = 16, steps: int = 5000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    envs = gym.make_vec("fulcrum/HapticWall-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=seed)
    slide = np.linspace(0.0, 3.0, num_envs)  # N along x, one per environment
    returns = np.zeros(num_envs)
    episode = np.zeros(num_envs)
    finished: list[list[float]] = [[] for _ in range(num_envs)]
    for _ in range(steps):
        # Press 2 N downwards; the wall pushes back through the handle, the hand keeps pressing.
        actions = np.stack([slide, np.zeros(num_envs), np.full(num_envs, -2.0)], axis=1)
        obs, rewards, terminated, truncated, _ = envs.step(actions)
        episode += rewards
        for k in np.flatnonzero(terminated | truncated):
            finished[k].append(episode[k])
            episode[k] = 0.0
    for k in range(num_envs):
        returns[k] = finished[k][0] if finished[k] else episode[k]
    envs.close()
    return slide, returns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", default=None, help="PNG file of the return against the slide force")
    args = ap.parse_args()
    slide, returns = run(args.envs, args.steps, args.seed)
    for s, r in zip(slide, returns):
        print(f"slide force {s:4.2f} N: return {r:9.2f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(slide, returns, "o-")
        ax.set_xlabel("slide force on the handle [N]")
        ax.set_ylabel(f"return over {args.steps} steps (first episode)")
        ax.set_title("fulcrum/HapticWall-v0, 16 worlds in parallel")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"-> {args.plot}")


if __name__ == "__main__":
    main()
