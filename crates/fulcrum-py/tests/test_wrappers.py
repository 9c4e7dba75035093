"""fulcrum.wrappers: the training-only wrappers of the tuned recipes (gymnasium only)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fulcrum  # noqa: F401  (registers the tasks)
from fulcrum.wrappers import DepthShaping


def depth(info) -> float:
    return float(info["true_fulcrum"][2] - info["true_tip"][2])


def test_depth_shaping_pays_the_tips_descent_and_changes_nothing_else():
    """The same seed and actions through the task and through the wrapper: the observations,
    endings and infos are the task's, bit for bit, and each step's reward differs by exactly
    ``per_m`` times the change in the true tip's depth below the incision, so that over the
    episode the shaping sums to ``per_m`` times the depth at the end less the depth at the start
    (a potential: nothing for going down and up again)."""
    per_m = 100.0
    plain = gym.make("fulcrum/HapticWall-v2")
    shaped = DepthShaping(gym.make("fulcrum/HapticWall-v2"), per_m=per_m)
    o1, i1 = plain.reset(seed=7)
    o2, i2 = shaped.reset(seed=7)
    assert np.array_equal(o1, o2)
    start = previous = depth(i1)
    rng = np.random.default_rng(0)
    total = 0.0
    moved_down = moved_up = False
    for k in range(400):
        # A slide with a random wobble in depth: the tip goes down and up on the way.
        a = np.array([-0.5, 0.5, 0.3 * math.sin(k / 5.0)], np.float32) + rng.normal(0, 0.1, 3).astype(np.float32)
        a = np.clip(a, -1, 1)
        o1, r1, te1, tr1, i1 = plain.step(a)
        o2, r2, te2, tr2, i2 = shaped.step(a)
        assert np.array_equal(o1, o2) and (te1, tr1) == (te2, tr2)
        assert i1["ending"] == i2["ending"] and i1["is_success"] == i2["is_success"]
        d = depth(i1)
        assert r2 - r1 == pytest.approx(per_m * (d - previous), abs=1e-9)
        moved_down |= d > previous + 1e-4
        moved_up |= d < previous - 1e-4
        total += r2 - r1
        previous = d
        if te1 or tr1:
            break
    assert moved_down and moved_up, "the episode should test both signs of the shaping"
    assert total == pytest.approx(per_m * (previous - start), abs=1e-8)


class _Stub(gym.Env):
    """An env whose tip is NaN on its second step (a diverged state)."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        self.k = 0
        return np.zeros(1, np.float32), {"true_fulcrum": [0, 0, 0], "true_tip": [0, 0, -0.07]}

    def step(self, action):
        self.k += 1
        z = {1: math.nan, 2: -0.08}.get(self.k, -0.07)
        return np.zeros(1, np.float32), 1.0, False, False, {"true_fulcrum": [0, 0, 0], "true_tip": [0, 0, z]}


def test_depth_shaping_leaves_a_non_finite_step_unshaped_and_refuses_absurd_weights():
    env = DepthShaping(_Stub(), per_m=100.0)
    env.reset()
    assert env.step(np.zeros(1))[1] == 1.0  # NaN depth: the task's reward alone, never NaN
    assert env.step(np.zeros(1))[1] == pytest.approx(1.0 + 100.0 * 0.01)  # from the last finite depth
    for bad in (math.nan, math.inf, -1.0, 1e5):
        with pytest.raises(ValueError, match="per_m"):
            DepthShaping(_Stub(), per_m=bad)
