"""Gymnasium environments on the fulcrum engine.

The agent acts at ``control_hz`` env steps per second (default 50: 20 physics steps of the
1 kHz scene per env step); the physics, the haptic loop and the estimators run at the scene's
rate inside, in Rust. Actions are in ``[-1, 1]`` and scaled in Rust; observations are float32
within finite bounds (values beyond them are clipped). ``info`` on every step holds the truth,
each reward term (``reward_progress``, ``reward_penetration``, ``reward_vibration``,
``reward_force``, ``reward_ending``: their sum is the reward), ``ending`` and ``is_success``
(whether an episode ending on this step reached the task's goal, judged on the state, so the
same whoever truncates the episode: the env, Gymnasium's ``TimeLimit`` or the vector env; the
key Stable-Baselines3's ``Monitor`` reads at an episode's end). Through ``gym.make`` an episode's length is Gymnasium's ``max_episode_steps``
(1000 env steps for HapticWall, 500 for FulcrumCircle-v1, 150 for FulcrumCircle-v2); built directly, ``max_episode_steps``.

``fulcrum/HapticWall-v1`` (:class:`HapticWall`)
    The paper's haptic task (Sec. V-D): slide the true tip over the virtual wall (2000 N/m,
    7.5 cm below the fulcrum, rendered by the robot at an estimated tip) while keeping soft
    contact, inserting deeper through the fulcrum to follow it, until full insertion (3 cm of
    the 40 cm instrument left outside). The episode starts where the scene's scripted subject
    starts its slide (its warm-up and approach run first, ``warm_start=True``): the tip in soft
    contact, the instrument near perpendicular to the wall. The **action** moves the tip the
    hand aims at, up to ``max_speed`` (0.1 m/s) per axis (``action="tip"``, the default): the
    hand holds the handle where the shaft, through the incision, puts its tip there (as the
    scripted subject aims), with the subject's impedance (400 N/m, 20 N*s/m), at most
    ``max_force`` (20 N). ``action="hand"`` moves the handle's set point instead (the fulcrum's
    inversion and scaling are the agent's to learn); ``action="force"`` is the force on the
    handle, ``max_force`` per unit.

    ========================  ==================================================================
    term / ending             value
    ========================  ==================================================================
    progress                  +1 per cm of new ground slid (in the wall's plane, from the start
                              of the slide) while the true tip stays in soft contact (true
                              penetration in [0, 3] mm: touching; hovering is not); ground
                              crossed out of contact, or twice, pays nothing
    penetration               -1 per mm*s of true penetration deeper than 3 mm
    vibration                 -2 per N*s of the handle-force vibration (the subject's measure:
                              RMS over 0.2 s of the wall force felt at the handle, band-passed
                              to 5-100 Hz) above 0.5 N
    force                     -0.2 per N*s of hand force above 10 N
    success (terminates)      +20: fully inserted, in soft contact for at least 75 % of the
                              farthest reach, without unsafe vibration
    out-of-contact (term.)    -10: fully inserted, but in contact for less than 75 % of it
    withdrawn (terminates)    -10: the tip left the body (signed insertion depth along the
                              shaft <= 0), or the shaft the trocar
    inside-body (terminates)  -10: the wrist entered the body (below the skin plane through
                              the incision): the instrument turned over through it
    breakthrough (terminates) -10: more than 1 cm of true penetration
    unsafe (terminates)       -10: the vibration above 1 N after 0.5 s of contact (the paper's
                              subjects' stop)
    diverged (terminates)     -10: the simulation diverged
    time limit (truncates)    ``max_episode_steps`` (default 1000: 20 s at 50 Hz)
    ========================  ==================================================================

    ``rewards={...}`` changes the weights (keys: ``progress_per_m``, ``contact_low``,
    ``contact_high``, ``penetration_per_m_s``, ``vibration_free``, ``vibration_per_n_s``,
    ``force_free``, ``force_per_n_s``, ``breakthrough``, ``contact_share``, ``success``,
    ``failure``; SI). ``scripted=True`` lets the scene's scripted subject act (the action is
    ignored): the baseline scored by the same reward.

``fulcrum/FulcrumCircle-v1`` (:class:`FulcrumCircle`)
    Estimator-in-the-loop control in the circle scene: the **action** is the wrist target, an
    offset of up to ``max_offset`` (0.1 m) per axis from the wrist's start, held by the robot's
    impedance controller. Reward: +1 per mm by which the chosen fulcrum estimate's error shrinks
    (``estimator``, default the first, ``ekf``; counted from the estimate's first value, capped
    at 100 mm, a lost estimate counting as the cap), so the return is the first error less the
    last. Terminates (-10) if the tip leaves the body, the wrist enters it or the simulation
    diverges; truncated at ``max_episode_steps`` (default 500: 10 s at 50 Hz); a success if the
    error is then at most 2 mm (``rewards={"success_error": ...}``).

``fulcrum/HapticWall-v2``, ``fulcrum/HapticWallHand-v2``, ``fulcrum/FulcrumCircle-v2``
    The same tasks in the setting a surgeon meets (``randomize=True``): each episode draws from
    its seed the wall's depth (6-9 cm) and tilt (5-20 degrees, at a random heading), the
    incision's place (within 2 cm), the instrument's length (36-44 cm), the body wall's stiffness
    (1000-4000 N/m) and the start (the warm-up's phase); for FulcrumCircle the wrist's start (0-8
    cm off, 22-28 cm above the incision), a breathing incision (0-2 mm, 3-5 s) that drifts
    2-4 cm sideways over 1 s from 0.5-1 s (an estimate made once is lost), the
    potentiometers' noise (0.1-0.3 degrees) and tissue 1-3 cm below the tip's start, which the
    tip must not reach (``tissue``, -10): the estimate must converge within 3 s (150 env steps)
    without plunging the tip. A FulcrumCircle-v2 episode ended by any failure (the tissue, a
    withdrawal, the wrist inside the body, a diverged simulation) forfeits its progress (its last error counts as the 100 mm cap, so its
    return is -10 less what the first error fell short of the cap): ending an episode never
    pays; one that reaches the time limit keeps its progress. ``env.unwrapped.setting`` is what the episode drew;
    ``randomize={"wall_tilt_deg": [0, 10], ...}`` changes ranges (``fulcrum.envs.TASKS`` lists
    the registered arguments). Observations are in scaled units (``observation="scaled"``:
    positions in dm, velocities in dm/s, the estimated penetration in mm, the set point's
    offset in cm), and the hand answers the action with a response time of 0.2 s
    (``response_time``: a first-order lag, a hand's bandwidth of ~1 Hz) in the HapticWall tasks.
    ``HapticWallHand-v2`` is ``action="hand"``: the agent moves the handle and inverts the
    fulcrum itself, the paper's real problem. The ``-v1`` tasks are the scenes as written.

Observation (float32, world frame, SI; ``observation="scaled"``: in the units above): the measured wrist ``p~`` (3), the measured direction
``i~`` (3), each fulcrum estimate (3 each, in the scene's estimator order, e.g. ``ekf``,
``ekf+refined``, ``dong``, ``dong+refined``: ``env.unwrapped.estimator_labels``), each tip
estimate (3 each: ``raw``, ``filtered``, then one through each fulcrum estimate), a validity
mask (1 for the sample and each estimate when present, 0 when missing: its values are then 0),
then for HapticWall the wall force felt at the handle (3, N), the handle's velocity (3, m/s), the
estimated penetration at the tip the wall is rendered at (1, m) and the hand's set point less
the handle (3, m), and when randomized (the ``-v2`` tasks) the virtual wall's unit normal
(3: its tilt's heading is drawn, and the wall is the guidance system's own, so its plane is
known); for FulcrumCircle the commanded wrist offset (3, m), and when randomized the time since
the episode began (1, s, in either units, clipped at 100 s: success is judged at the end of
the 3 s budget).
Bounds: 2 m for positions, 1 for directions and the mask, 1000 N, 10 m/s, 1 m, 100 s.

``render_mode="rgb_array"``: a side view (the y-z plane) of the wall, the shaft, the true tip
and incision, the tip and fulcrum estimates. The rerun recording mode, ``record=folder``: every
episode recorded as ``<folder>/<scene>-episode-<k>.rrd`` (the next free ``k``: envs sharing a
folder never write over each other's episodes).

An env pickles through its scene's TOML and its arguments (``pickle.dumps(env)``: a fresh env,
reset it), so ``SubprocVecEnv``, ``AsyncVectorEnv`` and Ray work. Vector versions
(``gymnasium.make_vec("fulcrum/HapticWall-v1", num_envs=16)``) step every world inside Rust in
parallel, one numpy batch per call, with Gymnasium 1.x next-step autoreset; their ``info`` is
Gymnasium's dict of arrays (with ``_key`` masks). Same seed, same episode, bit for bit, through
autoresets too.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from . import _fulcrum

__all__ = [
    "FulcrumCircle",
    "FulcrumCircleVector",
    "HapticWall",
    "HapticWallVector",
    "register",
]


def _scene(scene: Any, default: str) -> Any:
    """The env's own copy of the scene (a later change to the caller's leaves the env as built)."""
    if scene is None:
        return _fulcrum.Scene.load(_fulcrum.bundled_scene(default))
    if isinstance(scene, _fulcrum.Scene):
        return _fulcrum.Scene.from_toml(scene.to_toml(), scene.path)
    if not isinstance(scene, (str, os.PathLike)):
        raise TypeError(f"scene must be a fulcrum.Scene or a path, not {type(scene).__name__}")
    return _fulcrum.Scene.load(scene)


_NUMBERS = ("control_hz", "max_speed", "max_force", "max_offset", "response_time")
_INTEGERS = ("max_episode_steps", "num_envs", "seed")
_FLAGS = ("warm_start", "scripted")
_TEXTS = ("action", "estimator", "observation")


def _checked(kwargs: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments with their types checked (TypeError naming the argument); their
    ranges are checked in Rust (ValueError naming the argument and the value)."""
    for name, v in kwargs.items():
        if v is None:
            continue
        kind = type(v).__name__
        if name in _NUMBERS and (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))):
            raise TypeError(f"{name} must be a number, not {kind} ({v!r})")
        if name in _INTEGERS:
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name} must be an int, not {kind} ({v!r})")
            if not 0 <= int(v) < 2**64:
                raise ValueError(f"{name} = {int(v)} is invalid: it must be in [0, 2^64)")
        if name in _FLAGS and not isinstance(v, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, not {kind} ({v!r})")
        if name in _TEXTS and not isinstance(v, str):
            raise TypeError(f"{name} must be a str, not {kind} ({v!r})")
        if name == "randomize" and not isinstance(v, (bool, np.bool_, dict)):
            raise TypeError(f"randomize must be True, False or a dict of ranges, not {kind} ({v!r})")
        if name == "rewards" and not isinstance(v, dict):
            raise TypeError(f"rewards must be a dict of names to numbers, not {kind}")
        if name == "record" and not isinstance(v, (str, os.PathLike)):
            raise TypeError(f"record must be a folder's path, not {kind} ({v!r})")
    return kwargs


def _spaces(desc: dict[str, Any]) -> tuple[spaces.Box, spaces.Box]:
    """The observation space (finite, float32) and the action space ([-1, 1]^3, float32)."""
    high = np.asarray(desc["bounds"], dtype=np.float32)
    low = -high
    start, end = desc["mask"]
    low[start:end] = 0.0
    return (
        spaces.Box(low, high, dtype=np.float32),
        spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32),
    )


# The side view of render(): y (the slide) to the right, z up, 2.2 mm per pixel.
_VIEW = {"y": (-0.1, 0.45), "z": (-0.14, 0.41), "size": 256}


def _pixel(p: np.ndarray) -> tuple[int, int]:
    (y0, y1), (z0, z1), n = _VIEW["y"], _VIEW["z"], _VIEW["size"]
    col = int(round((p[1] - y0) / (y1 - y0) * (n - 1)))
    row = int(round((z1 - p[2]) / (z1 - z0) * (n - 1)))
    return row, col


def _draw_line(img: np.ndarray, a: np.ndarray, b: np.ndarray, color, width: int = 1) -> None:
    (r0, c0), (r1, c1) = _pixel(a), _pixel(b)
    k = max(abs(r1 - r0), abs(c1 - c0), 1)
    rows = np.rint(np.linspace(r0, r1, k + 1)).astype(int)
    cols = np.rint(np.linspace(c0, c1, k + 1)).astype(int)
    n = img.shape[0]
    for dr in range(-(width // 2), width // 2 + 1):
        for dc in range(-(width // 2), width // 2 + 1):
            rr, cc = rows + dr, cols + dc
            ok = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
            img[rr[ok], cc[ok]] = color


def _draw_dot(img: np.ndarray, p: np.ndarray, color, radius: int = 2) -> None:
    r, c = _pixel(p)
    n = img.shape[0]
    img[max(r - radius, 0) : min(r + radius + 1, n), max(c - radius, 0) : min(c + radius + 1, n)] = color


class _TaskEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    _task = ""
    _default_scene = ""

    def __init__(self, scene: Any = None, *, render_mode: str | None = None,
                 record: Any = None, _outer_time_limit: bool = False, **kwargs: Any) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode = {render_mode!r} is invalid: it must be None, "
                + " or ".join(repr(m) for m in self.metadata["render_modes"])
            )
        _checked(dict(kwargs, record=record))
        self.scene = _scene(scene, self._default_scene)
        self.render_mode = render_mode
        self._kwargs = dict(kwargs, render_mode=render_mode, record=record,
                            _outer_time_limit=_outer_time_limit)
        if _outer_time_limit and kwargs.get("max_episode_steps") is None:
            # Made by gym.make: Gymnasium's TimeLimit ends the episode (its max_episode_steps).
            kwargs["max_episode_steps"] = 100_000_000
        self._core = _fulcrum._EnvCore(
            self.scene, self._task, record=None if record is None else os.fspath(record), **kwargs
        )
        desc = self._core.describe()
        self.observation_space, self.action_space = _spaces(desc)
        self.metadata = dict(self.metadata, render_fps=float(desc["control_hz"]))
        #: Labels of the fulcrum estimates in the observation.
        self.estimator_labels = list(desc["labels"])
        #: Env steps of an episode before truncation.
        self.max_steps = int(desc["max_steps"])
        #: Physics steps (of the scene's dt) per env step.
        self.physics_steps_per_action = int(desc["physics_steps_per_action"])
        self._mask = desc["mask"]
        # Each observation value's factor from SI (1 unless observation="scaled").
        self._scales = np.asarray(desc["scales"], dtype=np.float64)
        self._last: tuple[np.ndarray, dict[str, Any]] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            _checked({"seed": seed})
        world_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        obs, info = self._core.reset(world_seed)
        self._last = (obs, 0.0, False, False, info)
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        out = self._core.step(action)  # the action is converted in Rust
        self._last = out
        return out

    def render(self) -> np.ndarray | None:
        """``rgb_array``: a side view (y right, z up) of the wall (gray), the shaft (blue), the
        true tip (green) and incision (black), each tip estimate (orange) and fulcrum estimate
        (red, drawn over the incision they estimate). Without a render mode: None."""
        if self.render_mode != "rgb_array":
            return None
        n = _VIEW["size"]
        img = np.full((n, n, 3), 255, dtype=np.uint8)
        if self._last is None:
            return img
        obs, info = self._last[0], self._last[4]
        z_wall = self._wall_z()
        if z_wall is not None:
            y0, y1 = _VIEW["y"]
            _draw_line(img, np.array([0, y0, z_wall]), np.array([0, y1, z_wall]), (150, 150, 150), 3)
        _draw_line(img, info["true_wrist"], info["true_tip"], (40, 90, 200), 3)
        _draw_dot(img, info["true_fulcrum"], (0, 0, 0), 3)
        start, end = self._mask
        f = len(self.estimator_labels)
        for k in range(f + f + 2):
            if obs[start + 1 + k] > 0:
                p = obs[6 + 3 * k : 9 + 3 * k].astype(np.float64) / self._scales[6 + 3 * k : 9 + 3 * k]
                _draw_dot(img, p, (220, 30, 30) if k < f else (240, 150, 20), 1)
        _draw_dot(img, info["true_tip"], (20, 160, 40), 2)
        return img

    def _wall_z(self) -> float | None:
        return None

    @property
    def setting(self) -> dict[str, float] | None:
        """What this episode drew (a randomized task; SI values by name: ``wall_depth``,
        ``wall_tilt`` (rad), ``incision_x/y/z``, ``instrument_length``, ``body_wall_stiffness``,
        ``breathing_amplitude``, ``tissue_clearance``, ``drift``), or None."""
        return self._core.setting()

    def close(self) -> None:
        self._core.close()

    def __getstate__(self) -> dict[str, Any]:
        return {"scene": self.scene, "kwargs": self._kwargs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["scene"], **state["kwargs"])


class HapticWall(_TaskEnv):
    """``fulcrum/HapticWall-v1``: slide the tip over the virtual wall in soft contact to full
    insertion (the module's docstring has the reward table).

    ``scene``: a :class:`fulcrum.Scene` or a path (default: the bundled ``haptic-wall``);
    ``control_hz`` (50); ``max_episode_steps`` (1000; ``gym.make(..., max_episode_steps=n)``
    works too); ``action``: ``"tip"``, ``"hand"`` or ``"force"``;
    ``max_speed``, m/s (0.1); ``max_force``, N (20); ``warm_start`` (True); ``scripted``
    (False); ``rewards`` (None: the defaults); ``render_mode``; ``record``: a folder.
    """

    _task = "haptic-wall"
    _default_scene = "haptic-wall"

    def __init__(
        self,
        scene: Any = None,
        *,
        control_hz: float | None = None,
        max_episode_steps: int | None = None,
        action: str | None = None,
        max_speed: float | None = None,
        max_force: float | None = None,
        warm_start: bool | None = None,
        scripted: bool | None = None,
        rewards: dict[str, float] | None = None,
        randomize: bool | dict[str, Any] | None = None,
        observation: str | None = None,
        response_time: float | None = None,
        render_mode: str | None = None,
        record: Any = None,
        _outer_time_limit: bool = False,
    ) -> None:
        super().__init__(
            scene,
            render_mode=render_mode,
            record=record,
            _outer_time_limit=_outer_time_limit,
            randomize=randomize,
            observation=observation,
            response_time=response_time,
            control_hz=control_hz,
            max_episode_steps=max_episode_steps,
            action=action,
            max_speed=max_speed,
            max_force=max_force,
            warm_start=warm_start,
            scripted=scripted,
            rewards=rewards,
        )

    def _wall_z(self) -> float | None:
        # (A randomized wall is drawn at its depth, level: its tilt is not drawn.)
        setting = self.setting
        depth = setting["wall_depth"] if setting else self.scene.get("virtual_wall.depth_below_incision")
        return float(self._last[4]["true_fulcrum"][2]) - float(depth) if self._last else None


class FulcrumCircle(_TaskEnv):
    """``fulcrum/FulcrumCircle-v1``: move the wrist so that the fulcrum estimate converges.

    ``scene``: default the bundled ``circle``; ``control_hz`` (50); ``max_episode_steps``
    (500); ``max_offset``, m (0.1); ``estimator``: the fulcrum estimate scored (default the
    first); ``rewards``; ``render_mode``; ``record``.
    """

    _task = "circle"
    _default_scene = "circle"

    def __init__(
        self,
        scene: Any = None,
        *,
        control_hz: float | None = None,
        max_episode_steps: int | None = None,
        max_offset: float | None = None,
        estimator: str | None = None,
        rewards: dict[str, float] | None = None,
        randomize: bool | dict[str, Any] | None = None,
        observation: str | None = None,
        response_time: float | None = None,
        render_mode: str | None = None,
        record: Any = None,
        _outer_time_limit: bool = False,
    ) -> None:
        super().__init__(
            scene,
            render_mode=render_mode,
            record=record,
            _outer_time_limit=_outer_time_limit,
            randomize=randomize,
            observation=observation,
            response_time=response_time,
            control_hz=control_hz,
            max_episode_steps=max_episode_steps,
            max_offset=max_offset,
            estimator=estimator,
            rewards=rewards,
        )


class _TaskVectorEnv(VectorEnv):
    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    _task = ""
    _default_scene = ""

    def __init__(
        self,
        num_envs: int,
        scene: Any,
        seed: int | None,
        parallel: bool | int,
        **kwargs: Any,
    ) -> None:
        _checked(dict(kwargs, num_envs=num_envs, seed=seed))
        self.scene = _scene(scene, self._default_scene)
        self._kwargs = dict(kwargs, num_envs=num_envs, seed=seed, parallel=parallel)
        self._core = _fulcrum._VectorCore(
            self.scene, self._task, num_envs, seed=seed, parallel=parallel, **kwargs
        )
        desc = self._core.describe()
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(desc)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.estimator_labels = list(desc["labels"])
        self.max_steps = int(desc["max_steps"])
        self.physics_steps_per_action = int(desc["physics_steps_per_action"])
        #: The threads that step the worlds, the calling thread included.
        self.threads = self._core.threads
        self._scalars, self._vectors = _fulcrum._VectorCore.info_names()
        self._task_keys = {
            "haptic-wall": {"error"},
            "circle": {"penetration", "slid", "contact_share", "vibration"},
        }[self._task]

    def _infos(self, numbers: np.ndarray, endings: list[str | None], over: np.ndarray) -> dict[str, Any]:
        n = self.num_envs
        every = np.ones(n, dtype=bool)
        info: dict[str, Any] = {}
        for k, name in enumerate(self._scalars):
            if name in self._task_keys or name == "is_success":
                continue
            info[name], info["_" + name] = numbers[:, k], every
        at = len(self._scalars)
        for k, name in enumerate(self._vectors):
            info[name], info["_" + name] = numbers[:, at + 3 * k : at + 3 * k + 3], every
        info["ending"] = np.array(endings, dtype=object)
        info["_ending"] = every
        info["is_success"] = numbers[:, self._scalars.index("is_success")] > 0.5
        info["_is_success"] = every
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            _checked({"seed": seed})
        obs, numbers, endings = self._core.reset(seed)
        return obs, self._infos(numbers, endings, np.zeros(self.num_envs, dtype=bool))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3); got {a.shape}")
        obs, rewards, terminated, truncated, numbers, endings = self._core.step(a)
        return obs, rewards, terminated, truncated, self._infos(numbers, endings, terminated | truncated)

    def __getstate__(self) -> dict[str, Any]:
        return {"scene": self.scene, "kwargs": self._kwargs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        kwargs = dict(state["kwargs"])
        self.__init__(kwargs.pop("num_envs"), state["scene"], **kwargs)


class HapticWallVector(_TaskVectorEnv):
    """``num_envs`` :class:`HapticWall` worlds stepped in parallel inside Rust.

    ``parallel``: ``True`` (default) steps the worlds on a thread per core, the calling thread and
    helpers that spin between calls; a number, on that many threads; ``False``, on the calling
    thread alone: the choice when the cores are busy with other work (a policy's own threads),
    where spinning helpers cost more than they give. Which thread steps a world never changes
    its numbers. The other arguments are :class:`HapticWall`'s (no rendering).
    """

    _task = "haptic-wall"
    _default_scene = "haptic-wall"

    def __init__(
        self,
        num_envs: int = 1,
        scene: Any = None,
        seed: int | None = None,
        parallel: bool | int = True,
        *,
        control_hz: float | None = None,
        max_episode_steps: int | None = None,
        action: str | None = None,
        max_speed: float | None = None,
        max_force: float | None = None,
        warm_start: bool | None = None,
        scripted: bool | None = None,
        rewards: dict[str, float] | None = None,
        randomize: bool | dict[str, Any] | None = None,
        observation: str | None = None,
        response_time: float | None = None,
        _outer_time_limit: bool = False,
    ) -> None:
        # (_outer_time_limit is the single env's; the vector env ends its episodes itself.)
        super().__init__(
            num_envs,
            scene,
            seed,
            parallel,
            randomize=randomize,
            observation=observation,
            response_time=response_time,
            control_hz=control_hz,
            max_episode_steps=max_episode_steps,
            action=action,
            max_speed=max_speed,
            max_force=max_force,
            warm_start=warm_start,
            scripted=scripted,
            rewards=rewards,
        )


class FulcrumCircleVector(_TaskVectorEnv):
    """``num_envs`` :class:`FulcrumCircle` worlds stepped in parallel inside Rust (``parallel``:
    as for :class:`HapticWallVector`)."""

    _task = "circle"
    _default_scene = "circle"

    def __init__(
        self,
        num_envs: int = 1,
        scene: Any = None,
        seed: int | None = None,
        parallel: bool | int = True,
        *,
        control_hz: float | None = None,
        max_episode_steps: int | None = None,
        max_offset: float | None = None,
        estimator: str | None = None,
        rewards: dict[str, float] | None = None,
        randomize: bool | dict[str, Any] | None = None,
        observation: str | None = None,
        response_time: float | None = None,
        _outer_time_limit: bool = False,
    ) -> None:
        # (_outer_time_limit is the single env's; the vector env ends its episodes itself.)
        super().__init__(
            num_envs,
            scene,
            seed,
            parallel,
            randomize=randomize,
            observation=observation,
            response_time=response_time,
            control_hz=control_hz,
            max_episode_steps=max_episode_steps,
            max_offset=max_offset,
            estimator=estimator,
            rewards=rewards,
        )


#: The registered tasks: id, env class, vector class, episode length (env steps), keyword
#: arguments. The ``-v1`` tasks are the scenes as written (kept for comparison); the ``-v2``
#: tasks draw each episode's setting and observe in scaled units.
TASKS = [
    ("fulcrum/HapticWall-v1", "HapticWall", "HapticWallVector", 1000, {}),
    ("fulcrum/FulcrumCircle-v1", "FulcrumCircle", "FulcrumCircleVector", 500, {}),
    ("fulcrum/HapticWall-v2", "HapticWall", "HapticWallVector", 1000,
     {"randomize": True, "observation": "scaled", "response_time": 0.2}),
    ("fulcrum/HapticWallHand-v2", "HapticWall", "HapticWallVector", 1000,
     {"randomize": True, "observation": "scaled", "response_time": 0.2, "action": "hand"}),
    ("fulcrum/FulcrumCircle-v2", "FulcrumCircle", "FulcrumCircleVector", 150,
     {"randomize": True, "observation": "scaled"}),
]


def register() -> None:
    """Registers :data:`TASKS` (done on import)."""
    # Through gym.make, Gymnasium's TimeLimit ends the episodes (``max_episode_steps``, in env
    # steps whatever ``control_hz``; ``gym.make(id, max_episode_steps=n)`` changes it); built
    # directly, or as a vector env, the env ends them itself.
    for env_id, single, vector, steps, kwargs in TASKS:
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"fulcrum.envs:{single}",
            vector_entry_point=f"fulcrum.envs:{vector}",
            max_episode_steps=steps,
            kwargs={"_outer_time_limit": True, **kwargs},
            disable_env_checker=False,
        )
