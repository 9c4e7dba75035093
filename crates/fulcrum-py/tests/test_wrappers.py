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
    endings and every value of ``info`` are the task's, bit for bit, and each step's reward
    differs by exactly ``per_m`` times the change in the true tip's depth below the incision
    (read from the task's own info), on steps that go down and on steps that go up."""
    per_m = 100.0
    plain = gym.make("fulcrum/HapticWall-v2")
    shaped = DepthShaping(gym.make("fulcrum/HapticWall-v2"), per_m=per_m)
    o1, i1 = plain.reset(seed=7)
    o2, i2 = shaped.reset(seed=7)
    assert np.array_equal(o1, o2)
    previous = depth(i1)
    rng = np.random.default_rng(0)
    moved_down = moved_up = False
    for k in range(400):
        # A slide with a random wobble in depth: the tip goes down and up on the way.
        a = np.array([-0.5, 0.5, 0.3 * math.sin(k / 5.0)], np.float32) + rng.normal(0, 0.1, 3).astype(np.float32)
        a = np.clip(a, -1, 1)
        o1, r1, te1, tr1, i1 = plain.step(a)
        o2, r2, te2, tr2, i2 = shaped.step(a)
        assert np.array_equal(o1, o2) and (te1, tr1) == (te2, tr2)
        assert i1.keys() == i2.keys()
        for key in i1:
            assert np.array_equal(np.asarray(i1[key]), np.asarray(i2[key])), key
        d = depth(i1)
        assert r2 - r1 == pytest.approx(per_m * (d - previous), abs=1e-9)
        moved_down |= d > previous + 1e-4
        moved_up |= d < previous - 1e-4
        previous = d
        if te1 or tr1:
            break
    assert moved_down and moved_up, "the episode should test both signs of the shaping"


class _Stub(gym.Env):
    """An env whose tip is NaN on its second step (a diverged state), and at its reset if
    ``nan_start``."""

    def __init__(self, nan_start: bool = False):
        self.nan_start = nan_start

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        self.k = 0
        z = math.nan if self.nan_start else -0.07
        return np.zeros(1, np.float32), {"true_fulcrum": [0, 0, 0], "true_tip": [0, 0, z]}

    def step(self, action):
        self.k += 1
        z = {1: math.nan, 2: -0.08}.get(self.k, -0.07)
        return np.zeros(1, np.float32), 1.0, False, False, {"true_fulcrum": [0, 0, 0], "true_tip": [0, 0, z]}


def test_depth_shaping_leaves_a_non_finite_step_unshaped_and_refuses_absurd_weights():
    env = DepthShaping(_Stub(), per_m=100.0)
    env.reset()
    assert env.step(np.zeros(1))[1] == 1.0  # NaN depth: the task's reward alone, never NaN
    assert env.step(np.zeros(1))[1] == pytest.approx(1.0 + 100.0 * 0.01)  # from the last finite depth
    env = DepthShaping(_Stub(nan_start=True), per_m=100.0)
    env.reset()
    assert env.step(np.zeros(1))[1] == 1.0  # NaN again: no shaping
    assert env.step(np.zeros(1))[1] == 1.0  # the first finite depth (8 cm): nothing to compare with, not 0 -> 8 cm
    assert env.step(np.zeros(1))[1] == pytest.approx(1.0 - 100.0 * 0.01)  # 8 -> 7 cm
    for bad in (math.nan, math.inf, -1.0, 1e5):
        with pytest.raises(ValueError, match="per_m"):
            DepthShaping(_Stub(), per_m=bad)
