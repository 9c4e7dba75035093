"""How often a randomized HapticWall world can be solved at all, by sliding one way: the
ceiling behind the benchmark's HapticWall rows (numpy only, no learner).

Per held-out world (the benchmark's seeds), a scripted slide is tried at each of ``--headings``
headings spread round the skin's plane, at ``--speed`` (1 = 10 cm/s per axis), with feedback of
the true penetration (the task's ``info``: the truth a policy does not have): a lift in
proportion to its excess over 1.5 mm. A world is solved if some heading succeeds. Usage::

    python crates/fulcrum-py/examples/heading_ceiling.py --worlds 20
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

#: The true penetration the slide aims at, m, and the lift per m of penetration beyond it
#: (action units: 1 mm too deep lifts the tip at 2 mm/s).
TARGET_PENETRATION = 0.0015
LIFT_PER_M = 20.0


def slide(env, seed: int, heading_rad: float, speed: float) -> tuple[bool, str]:
    """One episode of the scripted slide at one heading: its success and its ending."""
    _, info = env.reset(seed=seed)
    while True:
        lift = np.clip(LIFT_PER_M * (info["penetration"] - TARGET_PENETRATION), -1.0, 1.0)
        action = np.array([speed * np.cos(heading_rad), speed * np.sin(heading_rad), lift], np.float32)
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            return bool(info["is_success"]), (info["ending"] if term else "time limit")


def ceiling(task: str, worlds: int, headings: int, speed: float) -> list[list[tuple[bool, str]]]:
    """Per held-out world, per heading (``2 pi j / headings``), the slide's success and ending."""
    import gymnasium as gym

    import fulcrum  # noqa: F401  (registers the tasks)
    from fulcrum.baselines import HELD_OUT

    env = gym.make(task)
    try:
        return [[slide(env, HELD_OUT + k, 2 * np.pi * j / headings, speed) for j in range(headings)]
                for k in range(worlds)]
    finally:
        env.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="fulcrum/HapticWall-v2")
    ap.add_argument("--worlds", type=int, default=20, help="held-out worlds (at most 1000)")
    ap.add_argument("--headings", type=int, default=12, help="headings tried per world (at most 72)")
    ap.add_argument("--speed", type=float, default=0.5, help="the slide's speed, in (0, 1] (1 = 10 cm/s)")
    args = ap.parse_args()
    if "HapticWall" not in args.task or "Hand" in args.task:
        ap.error(f"--task {args.task}: a tip-action HapticWall task (the slide aims the tip)")
    if not 1 <= args.worlds <= 1000:
        ap.error(f"--worlds {args.worlds}: a whole number in [1, 1000]")
    if not 1 <= args.headings <= 72:
        ap.error(f"--headings {args.headings}: a whole number in [1, 72]")
    if not 0 < args.speed <= 1:  # (False for NaN too)
        ap.error(f"--speed {args.speed}: in (0, 1]")
    endings: Counter = Counter()
    solved = 0
    for k, tries in enumerate(ceiling(args.task, args.worlds, args.headings, args.speed)):
        ok = sum(s for s, _ in tries)
        solved += ok > 0
        endings.update(e for _, e in tries)
        print(f"world {k}: {'solved' if ok else 'UNSOLVED'} at {ok} of {args.headings} headings: "
              + " ".join(e for _, e in tries), flush=True)
    print(f"worlds solved by some heading: {solved} of {args.worlds}; endings of every try: {dict(endings)}")


if __name__ == "__main__":
    main()
