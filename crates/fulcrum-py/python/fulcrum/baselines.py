"""The policies a learner must beat, and the evaluation every row of the results table uses
(numpy only: no learner needed).

Each policy is ``policy(obs, k) -> actions``: ``obs`` a batch of observations (one row per
env), ``k`` the env step of the episode; it returns a batch of actions in ``[-1, 1]``.

- :func:`zero`: stands still (the set point held, the wrist target at its start).
- :func:`random_policy`: uniform in ``[-1, 1]^3`` every env step (seeded).
- :func:`constant`: the same action every step; :func:`best_constant` searches a grid of them
  on training seeds (the strongest policy that reads nothing).
- :func:`circle`: FulcrumCircle, the paper's excitation: the wrist target on a horizontal
  circle from its start (radius 5 cm, 2 s a turn).
- the scripted subject: ``scripted=True`` (HapticWall; the action is ignored).

:func:`evaluate` runs one episode per held-out seed in a vector env (every world stepped in
Rust) and reports, per episode, the return, ``is_success`` at its end and the task's own
measure: HapticWall the distance slid in soft contact (``slid``, m) and the mean true
penetration into the wall (m, over the episode's steps, 0 above the wall); FulcrumCircle the
fulcrum estimate's error at the end (``error``, m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

Policy = Callable[[np.ndarray, int], np.ndarray]

#: The first held-out seed of an evaluation (training uses other seeds: SB3 seeds its envs from
#: the run's seed, 0-4 in the benchmark).
HELD_OUT = 1_000_000


def zero(obs: np.ndarray, k: int) -> np.ndarray:
    return np.zeros((obs.shape[0], 3), np.float32)


def random_policy(seed: int = 0) -> Policy:
    rng = np.random.default_rng(seed)
    return lambda obs, k: rng.uniform(-1.0, 1.0, (obs.shape[0], 3)).astype(np.float32)


def constant(action) -> Policy:
    a = np.asarray(action, np.float32)
    return lambda obs, k: np.broadcast_to(a, (obs.shape[0], 3)).copy()


def circle(radius: float = 0.05, period_s: float = 2.0, control_hz: float = 50.0,
           max_offset: float = 0.1) -> Policy:
    """The paper's excitation: the wrist target on a horizontal circle through its start."""
    def policy(obs: np.ndarray, k: int) -> np.ndarray:
        phase = 2.0 * np.pi * (k + 1) / (period_s * control_hz)
        off = radius * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0]) / max_offset
        return np.broadcast_to(off.astype(np.float32), (obs.shape[0], 3)).copy()
    return policy


@dataclass
class Result:
    """One policy's episodes: per episode the return, success, and the task's measures."""

    returns: list[float] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    measures: dict[str, list[float]] = field(default_factory=dict)
    endings: list[str | None] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        row = {
            "episodes": len(self.returns),
            "return": float(np.mean(self.returns)),
            "return_std": float(np.std(self.returns)),
            "success": float(np.mean(self.successes)),
        }
        for k, v in self.measures.items():
            row[k] = float(np.mean(v))
            row[k + "_std"] = float(np.std(v))
        return row


def evaluate(env_id: str, policy: Policy, episodes: int, seed: int = HELD_OUT,
             parallel: bool | int = True, **kwargs: Any) -> Result:
    """One episode per env of a vector env of ``episodes`` worlds (seeded ``seed``: world k's
    seed is derived from it and k), each run to its end; ``kwargs`` go to the env. ``parallel``:
    the vector env's threads (False beside other busy processes; the numbers are the same)."""
    env = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point",
                       parallel=parallel, **kwargs)
    obs, info = env.reset(seed=seed)
    n = episodes
    done = np.zeros(n, bool)
    total = np.zeros(n)
    pen_sum, pen_steps = np.zeros(n), np.zeros(n)
    out = Result()
    finals = [None] * n
    k = 0
    haptic = "penetration" in info
    while not done.all():
        obs, r, te, tr, info = env.step(policy(obs, k))
        k += 1
        live = ~done
        total[live] += r[live]
        if haptic:
            pen_sum[live] += np.maximum(info["penetration"][live], 0.0)
            pen_steps[live] += 1
        ended = live & (te | tr)
        for i in np.flatnonzero(ended):
            finals[i] = {key: (v[i] if isinstance(v, np.ndarray) else v) for key, v in info.items()
                         if not key.startswith("_")}
        done |= ended
    env.close()
    for i in range(n):
        f = finals[i]
        out.returns.append(float(total[i]))
        out.successes.append(bool(f["is_success"]))
        out.endings.append(f["ending"])
        if haptic:
            out.measures.setdefault("slid", []).append(float(f["slid"]))
            out.measures.setdefault("penetration", []).append(float(pen_sum[i] / max(pen_steps[i], 1)))
        else:
            out.measures.setdefault("error", []).append(float(f["error"]))
    return out


def best_constant(env_id: str, episodes: int = 4, seed: int = 0, finalists: int = 3,
                  **kwargs: Any) -> tuple[np.ndarray, dict[str, float]]:
    """The constant action of a grid with the highest mean return on training seeds (not the
    held-out ones), every action on the same ``episodes`` worlds; the ``finalists`` best scored
    again on three times as many. HapticWall: eight headings in the skin's plane at two speeds
    (7 and 10 cm/s: the v1 task's best was 7) and three slopes into or out of the wall;
    FulcrumCircle: the 27 corners, edges and centre of the action cube."""
    if "Circle" in env_id:
        grid = [np.array([x, y, z]) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)]
    else:
        grid = [
            np.array([s * np.cos(a), s * np.sin(a), dz])
            for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
            for s in (0.7, 1.0)
            for dz in (-0.06, 0.0, 0.06)
        ]
    grid = [g.astype(np.float32) for g in grid]

    def score(actions: list[np.ndarray], n: int) -> np.ndarray:
        # Every action on the same n worlds (common random numbers: the same settings).
        return np.array([np.mean(evaluate(env_id, constant(a), n, seed=seed, **kwargs).returns)
                         for a in actions])

    first = score(grid, episodes)
    top = [grid[i] for i in np.argsort(first)[::-1][:finalists]]
    again = score(top, 3 * episodes)
    best = int(np.argmax(again))
    return top[best], {"return": float(again[best])}
