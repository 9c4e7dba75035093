"""The randomized tasks (``-v2``): each episode draws its setting from its seed (the same seed,
the same setting and episode, bit for bit), the drawn setting is the world's, their arguments
are checked, ``is_success`` is the same through ``gym.make``, built directly and vectorised,
and what needs no learner does not solve them: the random policy fails FulcrumCircle-v2 (the
tissue below), no constant action keeps up with its drifting incision, and one constant action
does not fit the walls of HapticWall-v2."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fulcrum  # registers the tasks
from fulcrum import baselines
from fulcrum.envs import TASKS, FulcrumCircle, FulcrumCircleVector, HapticWall

V2 = [t[0] for t in TASKS if t[0].endswith("-v2")]


@pytest.mark.parametrize("env_id", V2)
def test_gymnasium_env_checker_passes_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize("entry", TASKS, ids=[t[0] for t in TASKS])
def test_a_registered_episode_is_as_long_as_the_task_built_directly(entry):
    # The registry's episode length (Gymnasium's TimeLimit through gym.make) and the core's own
    # default (built directly or vectorised) are written in two places; they must agree, or the
    # same task would end at two times (the randomized circle's 3 s budget: 150 env steps).
    env_id, single, vector, steps, kwargs = entry
    assert getattr(fulcrum.envs, single)(**kwargs).max_steps == steps, env_id
    assert getattr(fulcrum.envs, vector)(num_envs=2, **kwargs).max_steps == steps, env_id


@pytest.mark.parametrize("env_id", V2)
def test_the_same_seed_draws_the_same_episode_and_another_seed_another(env_id):
    def run(env, seed):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(30):
            obs, r, te, tr, info = env.step(rng.uniform(-0.3, 0.3, 3).astype(np.float32))
            out.append(np.append(obs, r))
            if te or tr:
                break
        setting = env.unwrapped.setting
        # The drawn values, bit for bit (what a task does not draw is NaN: NaN != NaN).
        return np.concatenate(out), (tuple(setting), np.array(list(setting.values())).tobytes())

    a, sa = run(gym.make(env_id), 5)
    b, sb = run(gym.make(env_id), 5)
    assert a.tobytes() == b.tobytes() and sa == sb
    # A pickled env (SubprocVecEnv, Ray) draws the same.
    c, sc = run(pickle.loads(pickle.dumps(gym.make(env_id).unwrapped)), 5)
    assert c.tobytes() == a.tobytes() and sc == sa
    _, other = run(gym.make(env_id), 6)
    assert other[0] == sa[0] and other[1] != sa[1]


def test_the_drawn_setting_is_the_worlds():
    env = HapticWall(randomize=True)
    depths, tilts = set(), set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        s = env.setting
        # The wall is where the setting puts it: the start's tip is in soft contact with it,
        # `wall_depth` below the incision along the tilted normal.
        assert s["incision_x"] == pytest.approx(info["true_fulcrum"][0], abs=1e-9)
        assert s["incision_y"] == pytest.approx(info["true_fulcrum"][1], abs=1e-9)
        assert np.hypot(s["incision_x"], s["incision_y"]) <= 0.02 + 1e-12
        assert 5.0 <= np.degrees(s["wall_tilt"]) <= 20.0
        assert 0.06 <= s["wall_depth"] <= 0.09 and 0.36 <= s["instrument_length"] <= 0.44
        assert 0.0 <= info["penetration"] <= 0.003, (seed, info["penetration"])
        # The instrument is as long as drawn: the wrist is that far from the tip.
        assert np.linalg.norm(info["true_tip"] - info["true_wrist"]) == pytest.approx(s["instrument_length"], abs=1e-6)
        depths.add(s["wall_depth"])
        tilts.add(s["wall_tilt"])
    assert len(depths) == 6 and len(tilts) == 6
    assert HapticWall().setting is None  # the scene as written


@pytest.mark.parametrize("env_id", ["fulcrum/HapticWall-v2", "fulcrum/HapticWallHand-v2"])
def test_a_randomized_haptic_wall_observes_its_wall_normal(env_id):
    """The drawn wall's unit normal is the observation's last three values: tilted from up by
    the drawn `wall_tilt`, at a heading of its own per seed, the same all episode long; the
    fixed task (-v1) keeps its layout without it."""
    env = gym.make(env_id)
    headings = set()
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        n = obs[-3:].astype(float)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-6)
        # float32 values: the angle within ~1e-6 rad.
        assert np.arccos(np.clip(n[2], -1, 1)) == pytest.approx(env.unwrapped.setting["wall_tilt"], abs=1e-5)
        for _ in range(3):
            obs, *_ = env.step(env.action_space.sample())
            assert obs[-3:].tobytes() == n.astype(np.float32).tobytes()
        headings.add(round(float(np.arctan2(n[1], n[0])), 6))
    assert len(headings) == 5
    assert env.observation_space.shape == (gym.make("fulcrum/HapticWall-v1").observation_space.shape[0] + 3,)


def test_fulcrum_circle_v2_observes_the_time_of_its_budget():
    """The last value is the time since the episode began, s (its success is judged at the end
    of 3 s): 0 at the reset, one control period more each step, through gym.make and in the
    vector env alike (whose reset worlds start again from 0); -v1 keeps its layout without it."""
    env = gym.make("fulcrum/FulcrumCircle-v2")
    obs, _ = env.reset(seed=2)
    assert obs[-1] == 0.0
    for k in range(1, 6):
        obs, *_ = env.step(np.zeros(3, dtype=np.float32))
        assert obs[-1] == pytest.approx(k / 50.0, abs=1e-7)
    vec = gym.make_vec("fulcrum/FulcrumCircle-v2", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=2)
    assert np.all(obs[:, -1] == 0.0)
    # Still (the zero action): no world ends before the 150-step budget, which truncates both.
    for k in range(1, 151):
        obs, _, terminated, truncated, _ = vec.step(np.zeros((2, 3), dtype=np.float32))
        assert obs[:, -1] == pytest.approx([k / 50.0] * 2, abs=1e-6) and not terminated.any()
    assert truncated.all()
    obs, *_ = vec.step(np.zeros((2, 3), dtype=np.float32))  # the autoreset: a new episode's time
    assert np.all(obs[:, -1] == 0.0)
    v1 = gym.make("fulcrum/FulcrumCircle-v1").observation_space.shape[0]
    assert env.observation_space.shape == (v1 + 1,)


def test_every_haptic_wall_v2_episode_starts_in_soft_contact():
    """The scripted approach along a wall tilted towards the robot's base stopped short of the
    tilt on about 5 % of the draws (seed 73: the tip 12 mm inside the wall, a breakthrough on the
    first step whatever the policy); such a start is drawn again from a seed derived from the
    episode's. 200 seeds, the reset's true penetration within the 0-3 mm contact band."""
    env = gym.make_vec("fulcrum/HapticWall-v2", num_envs=200, vectorization_mode="vector_entry_point")
    _, info = env.reset(seed=0)
    assert ((info["penetration"] >= 0.0) & (info["penetration"] <= 0.003)).all(), info["penetration"]
    single = HapticWall(randomize=True)
    _, info = single.reset(seed=73)
    assert 0.0 <= info["penetration"] <= 0.003


def test_randomize_and_response_time_arguments_are_checked():
    with pytest.raises(ValueError, match=r'randomize\["wall_tilt_deg"\] = \[0, 45\] is invalid'):
        HapticWall(randomize={"wall_tilt_deg": [0, 45]})
    with pytest.raises(ValueError, match="the keys are wall_depth, wall_tilt_deg"):
        HapticWall(randomize={"tilt": [0, 1]})
    with pytest.raises(TypeError, match=r'randomize\["wall_depth"\] must be a pair of numbers'):
        HapticWall(randomize={"wall_depth": 0.07})
    with pytest.raises(TypeError, match="randomize must be True, False or a dict"):
        HapticWall(randomize="yes")
    with pytest.raises(TypeError, match="randomize's keys must be names"):
        HapticWall(randomize={1: [0, 1]})
    assert HapticWall(randomize=np.True_).setting is not None  # numpy's bool is a bool
    with pytest.raises(ValueError, match="response_time = -1 is invalid"):
        HapticWall(response_time=-1.0)
    with pytest.raises(ValueError, match="observation = \"metric\" is invalid"):
        HapticWall(observation="metric")
    # Ranges valid alone but not together: one sentence naming them (the drift counts in the
    # farthest reach from the incision).
    with pytest.raises(ValueError) as e:
        FulcrumCircle(randomize={"drift": [0.05, 0.08], "start_offset": [0, 0.12]})
    msg = str(e.value)
    assert msg.startswith('randomize["start_height"], ["start_offset"] and ["drift"] reach 0.344'), msg
    assert msg.count("is invalid") == 1, msg
    # A range of one value fixes it.
    env = HapticWall(randomize={"wall_tilt_deg": [0, 0], "wall_depth": [0.07, 0.07]})
    env.reset(seed=3)
    assert env.setting["wall_tilt"] == 0.0 and env.setting["wall_depth"] == 0.07


def test_scaled_observations_are_the_si_ones_in_their_units():
    si = HapticWall(randomize=True)
    scaled = HapticWall(randomize=True, observation="scaled")
    a, _ = si.reset(seed=2)
    b, _ = scaled.reset(seed=2)
    start = si._mask[1]
    units = np.ones_like(a)
    units[:6] = [10, 10, 10, 1, 1, 1]  # the wrist in dm, the direction as it is
    units[6:si._mask[0]] = 10  # the estimates in dm
    units[start + 3 : start + 6] = 10  # the handle's velocity in dm/s
    units[start + 6] = 1000  # the estimated penetration in mm
    units[start + 7 : start + 10] = 100  # the set point's offset in cm
    np.testing.assert_allclose(b, a * units, rtol=1e-6, atol=1e-6)
    assert scaled.observation_space.contains(b)


def test_circle_v2_success_is_the_same_through_gym_make_built_directly_and_vectorised():
    """The verdict of an episode is the state's, whoever builds or truncates the env."""
    policy = baselines.circle()
    made = gym.make("fulcrum/FulcrumCircle-v2")
    direct = FulcrumCircle(randomize=True, observation="scaled")
    seed = 17  # (one the circle succeeds on: it succeeds on 10 % of the drifting incisions)
    runs = {}
    for name, env in (("gym.make", made), ("direct", direct)):
        obs, _ = env.reset(seed=seed)
        verdicts = []
        for k in range(10_000):
            obs, _, te, tr, info = env.step(policy(obs[None, :], k)[0])
            verdicts.append((info["is_success"], info["error"], info["ending"]))
            if te or tr:
                break
        assert k + 1 == 150 and tr and not te, (name, k, te, tr)
        runs[name] = verdicts
    assert runs["gym.make"] == runs["direct"]
    assert runs["direct"][-1][0] is True, runs["direct"][-1]
    # The vector env: world 0 of a vector seeded `base` is the single env with seed
    # splitmix(base) (test_envs.py's _splitmix); its verdicts are the same on every step.
    from test_envs import _splitmix

    base = 3
    single = FulcrumCircle(randomize=True, observation="scaled")
    obs, _ = single.reset(seed=_splitmix(base))
    expected = []
    for k in range(150):
        obs, _, te, tr, info = single.step(policy(obs[None, :], k)[0])
        expected.append((info["is_success"], info["error"]))
    venv = gym.make_vec("fulcrum/FulcrumCircle-v2", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, FulcrumCircleVector)
    obs, _ = venv.reset(seed=base)
    for k in range(150):
        obs, _, te, tr, infos = venv.step(policy(obs, k))
        assert (bool(infos["is_success"][0]), float(infos["error"][0])) == expected[k], k
    assert tr.all() and not te.any()


def test_random_motion_fails_fulcrum_circle_v2():
    """The random policy converges the estimate fast, but its wrist target jumps up to 10 cm
    along the shaft every 20 ms and the tip reaches the tissue 1-3 cm below it: at most 20 % may
    succeed (measured: 0 of 50, every one ended by the tissue)."""
    result = baselines.evaluate("fulcrum/FulcrumCircle-v2", baselines.random_policy(0), 30)
    assert np.mean(result.successes) <= 0.2, result.summary()
    assert result.endings.count("tissue") >= 24, result.endings


def test_ending_a_fulcrum_circle_v2_episode_on_the_tissue_never_pays():
    """The cash-out PPO found once the time was observed: excite until the estimate is good, then
    plunge the tip onto the tissue before the incision drifts. A failed episode forfeits its
    progress (its last error counts as the 100 mm cap), so its return is at most the -10
    penalty, below standing still (0) and below exciting on to the end."""
    circle = baselines.circle(period_s=1.0)
    dive = np.array([0.0, 0.0, -1.0], dtype=np.float32)
    for seed in range(4):
        env = gym.make("fulcrum/FulcrumCircle-v2")
        obs, _ = env.reset(seed=seed)
        total, k, ending = 0.0, 0, None
        while ending is None:
            obs, r, terminated, truncated, info = env.step(circle(obs[None], k)[0] if k < 40 else dive)
            total, k = total + r, k + 1
            ending = info["ending"] if terminated else ("time limit" if truncated else None)
        assert ending == "tissue", (seed, ending, k)
        assert total <= -10.0 + 1e-9 and info["error"] == pytest.approx(0.1), (seed, total, info["error"])
        assert not info["is_success"]


def test_no_constant_action_keeps_up_with_the_drifting_incision_of_fulcrum_circle_v2():
    """A single jump of the wrist target gave the EKF its two axes and succeeded on 82 % of
    the seeds before the incision drifted; with the drift (2-4 cm sideways, starting at
    0.5-1 s), an estimate made once is lost. The jump that succeeded then, and the best of
    the 27-action grid now (measured: 0 of 50 each), must succeed on at most 20 % of 20."""
    for action in ([1.0, 1.0, 0.0], [1.0, 1.0, -1.0]):
        result = baselines.evaluate("fulcrum/FulcrumCircle-v2", baselines.constant(action), 20)
        assert np.mean(result.successes) <= 0.2, (action, result.summary())


def test_no_single_constant_fits_every_wall_of_haptic_wall_v2():
    """The fixed task's best constant (the tip aimed along the wall at 7 cm/s) succeeded on
    9/10 held-out seeds of HapticWall-v1; on the tilted walls of -v2 it must succeed rarely
    (measured: 12 % of 50; the best of a 72-action grid, 16 %). 20 episodes: the bound 0.35
    is 3 standard errors of a 16 % rate above it."""
    result = baselines.evaluate("fulcrum/HapticWall-v2", baselines.constant([0.0, -0.7, 0.0]), 20)
    assert np.mean(result.successes) <= 0.35, result.summary()
