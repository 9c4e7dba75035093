"""Training-only wrappers for the fulcrum tasks: what a tuned recipe adds to a task while it
learns, named in the RL Zoo files' ``env_wrapper`` (``hyperparams/*.yml``), as the Zoo's own
entries name theirs. The task itself, and every evaluation of the results table, is unwrapped.

- :class:`DepthShaping`: a reward for the true tip's descent below the incision, paid as it
  happens (potential-based shaping). On a randomized HapticWall the wall is tilted, and which
  way the tip slides decides the episode: slid uphill, the instrument lies flat (the
  ``inside-body`` ending) before it is fully inserted. The task says so only at the episode's
  end, 5-9 s after the heading was chosen; this wrapper says it on every step.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np


class DepthShaping(gym.Wrapper):
    """Adds ``per_m`` times the change in the true tip's depth below the incision to each
    step's reward: ``F = per_m * (depth(s') - depth(s))``, with ``depth`` read from ``info``
    (``true_fulcrum`` z less ``true_tip`` z, m; the world's z is up).

    It is a shaping by the potential ``per_m * depth`` (after Ng, Harada and Russell, "Policy
    invariance under reward transformations", ICML 1999), undiscounted: over an episode it
    sums to ``per_m`` times the depth at the end less the depth at the start, whatever the path,
    so the undiscounted return of a slide down and up again gains nothing. It is not policy-
    invariant, and is not meant to be: the potential is not zero where an episode ends, so what
    it favours is ending deeper (sliding downhill, where full insertion comes before the
    instrument lies flat); and under a learner's discount γ, depth reached early is worth a
    little more than the same depth reached late (a step at depth d is worth ``(1 - γ) * per_m
    * d`` more than at the surface, 0.035 per step at 7 cm, γ = 0.995, per_m = 100). At the
    default 100 per m, a slide of 1 cm down a wall tilted 5-20 degrees earns 0.09-0.34 on top of
    the task's 1 per cm of progress, and up it, as much less.

    Observations, endings and ``info`` are the task's, unchanged (``info["is_success"]``
    included); only the reward differs. Use it for training: evaluate on the task itself.
    """

    def __init__(self, env: gym.Env, per_m: float = 100.0):
        super().__init__(env)
        per_m = float(per_m)
        if not math.isfinite(per_m) or not 0.0 <= per_m <= 1e4:
            raise ValueError(f"DepthShaping: per_m must be in [0, 1e4] (per m of depth), got {per_m!r}")
        self.per_m = per_m
        self._depth = math.nan  # the last finite depth; NaN before one

    @staticmethod
    def depth(info: dict[str, Any]) -> float:
        """The true tip's depth below the incision, m (positive below it), from ``info``
        (NaN where the state is not finite: a diverged step)."""
        return float(np.asarray(info["true_fulcrum"])[2] - np.asarray(info["true_tip"])[2])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._depth = self.depth(info)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        depth = self.depth(info)
        if not math.isfinite(depth):  # a diverged step: no shaping, the task's reward alone
            return obs, reward, terminated, truncated, info
        if not math.isfinite(self._depth):  # no finite depth before: this one is the first
            self._depth = depth
            return obs, reward, terminated, truncated, info
        shaped = float(reward) + self.per_m * (depth - self._depth)
        self._depth = depth
        return obs, shaped, terminated, truncated, info
