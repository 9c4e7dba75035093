"""Gymnasium environments on the fulcrum engine.

``fulcrum/HapticWall-v0`` (:class:`HapticWall`)
    The paper's haptic task (Sec. V-D, Fig. 3e-f): the instrument passes through a compliant
    body wall and the robot renders a virtual wall (2000 N/m, 7.5 cm below the fulcrum) at the
    configured tip estimate. The **action** is the force of the hand on the handle, N, world
    frame, in a box of ``±max_force`` per axis (20 N by default). The **observation** is what the
    robot measures and estimates (see below); ``info`` holds the truth (``true_tip``,
    ``true_fulcrum``, ``true_wrist``, ``penetration``, ``progress``, ``stop``).

    Reward per step (1 kHz): ``+1`` per mm the true tip progresses over the wall (its distance
    from where it started, in the wall's plane) ``- 0.1`` per mm of true penetration below the
    wall. The episode **terminates** on full insertion (less than 3 cm of instrument left
    outside: the task's end), on an unsafe vibration (the RMS of the rendered handle force,
    band-passed to 5-100 Hz over 0.2 s, above 1 N after 0.5 s of contact: the paper's
    subjects' stop; ``-100``), on breaking through the wall (more than 1 cm of true penetration;
    ``-100``) and if the simulation diverges (``-100``). It is **truncated** at the scene's
    duration.

``fulcrum/FulcrumCircle-v0`` (:class:`FulcrumCircle`)
    The kinematic circle of Fig. 3a-d in the physics scene, for estimator-in-the-loop control:
    the **action** is the wrist target, m, as an offset (``±max_offset`` per axis, 0.1 m by
    default) from the wrist's start, held by the robot's impedance controller. Reward per step:
    ``-`` the error of the chosen fulcrum estimate (``estimator``, default the first: ``ekf``),
    mm, capped at 100 mm (also the value while there is no estimate). Truncated at the scene's
    duration; terminated only if the simulation diverges (``-100``).

Observation (both), world frame, SI, ``float64``: the measured wrist ``p~`` (3), the measured
instrument direction ``i~`` (3), each fulcrum estimate (3 each, in the scene's estimator order,
e.g. ``ekf``, ``ekf+refined``, ``dong20``, ``dong20+refined``), each tip estimate (3 each:
``raw``, ``filtered``, then one through each fulcrum estimate), then a validity mask: 1 for the
sample and for each estimate when present, 0 when missing (the values are then 0).
``env.unwrapped.estimator_labels`` names them.

Vector versions (``gymnasium.make_vec("fulcrum/HapticWall-v0", num_envs=16)``) step all worlds
inside Rust in parallel, one numpy batch per call, with Gymnasium 1.x next-step autoreset.
"""

from __future__ import annotations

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
    if scene is None:
        return _fulcrum.Scene.load(_fulcrum.bundled_scene(default))
    if isinstance(scene, _fulcrum.Scene):
        return scene
    return _fulcrum.Scene.load(scene)


def _spaces(dim: int, bound: float) -> tuple[spaces.Box, spaces.Box]:
    """The observation space (dim values, unbounded) and the action space (3, ±bound)."""
    return (
        spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64),
        spaces.Box(-bound, bound, shape=(3,), dtype=np.float64),
    )


class _TaskEnv(gym.Env):
    metadata = {"render_modes": []}
    _task = ""
    _default_scene = ""

    def __init__(self, scene: Any, bound: float, estimator: str | None) -> None:
        self.scene = _scene(scene, self._default_scene)
        self._core = _fulcrum._EnvCore(self.scene, self._task, bound, estimator)
        self.observation_space, self.action_space = _spaces(self._core.dim, bound)
        self.estimator_labels = self._core.estimator_labels
        self.max_steps = self._core.max_steps

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        world_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        obs = self._core.reset(world_seed)
        return obs, self._core.info()

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated = self._core.step(
            np.ascontiguousarray(action, dtype=np.float64)
        )
        return obs, reward, terminated, truncated, self._core.info()


class HapticWall(_TaskEnv):
    """``fulcrum/HapticWall-v0``: the hand's force on the handle against the virtual wall.

    ``scene``: a :class:`fulcrum.Scene` or a path (default: the bundled ``haptic-wall`` scene);
    ``max_force``: the action bound per axis, N.
    """

    _task = "haptic-wall"
    _default_scene = "haptic-wall"

    def __init__(self, scene: Any = None, max_force: float = 20.0) -> None:
        super().__init__(scene, max_force, None)


class FulcrumCircle(_TaskEnv):
    """``fulcrum/FulcrumCircle-v0``: the wrist target, for estimator-in-the-loop control.

    ``scene``: default the bundled ``circle`` scene; ``max_offset``: the action bound per axis,
    m; ``estimator``: the fulcrum estimate whose error is the reward (default the first).
    """

    _task = "circle"
    _default_scene = "circle"

    def __init__(
        self, scene: Any = None, max_offset: float = 0.1, estimator: str | None = None
    ) -> None:
        super().__init__(scene, max_offset, estimator)


class _TaskVectorEnv(VectorEnv):
    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    _task = ""
    _default_scene = ""

    def __init__(
        self,
        num_envs: int,
        scene: Any,
        bound: float,
        estimator: str | None,
        seed: int | None,
        parallel: bool | int,
    ) -> None:
        self.scene = _scene(scene, self._default_scene)
        self._core = _fulcrum._VectorCore(
            self.scene, self._task, num_envs, bound, estimator, seed, parallel
        )
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self._core.dim, bound)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.estimator_labels = self._core.estimator_labels
        self.max_steps = self._core.max_steps
        #: The threads that step the worlds, the calling thread included.
        self.threads = self._core.threads

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return self._core.reset(seed), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        obs, rewards, terminated, truncated = self._core.step(
            np.ascontiguousarray(actions, dtype=np.float64)
        )
        return obs, rewards, terminated, truncated, {}

    def info(self, index: int) -> dict[str, Any]:
        """The truth of environment ``index`` (what a single env's ``info`` holds)."""
        return self._core.info(index)


class HapticWallVector(_TaskVectorEnv):
    """``num_envs`` :class:`HapticWall` worlds stepped in parallel inside Rust.

    ``parallel``: ``True`` (default) steps the worlds on a thread per core, the calling thread and
    helpers that spin between calls (1.85-1.89x one world's steps per second on two idle cores);
    a number, on that many threads; ``False``, on the calling thread alone: the choice when the
    cores are busy with other work (a policy's own threads), where spinning helpers cost more
    than they give. Which thread steps a world never changes its numbers.
    """

    _task = "haptic-wall"
    _default_scene = "haptic-wall"

    def __init__(
        self,
        num_envs: int = 1,
        scene: Any = None,
        max_force: float = 20.0,
        seed: int | None = None,
        parallel: bool | int = True,
    ) -> None:
        super().__init__(num_envs, scene, max_force, None, seed, parallel)


class FulcrumCircleVector(_TaskVectorEnv):
    """``num_envs`` :class:`FulcrumCircle` worlds stepped in parallel inside Rust (``parallel``:
    as for :class:`HapticWallVector`)."""

    _task = "circle"
    _default_scene = "circle"

    def __init__(
        self,
        num_envs: int = 1,
        scene: Any = None,
        max_offset: float = 0.1,
        estimator: str | None = None,
        seed: int | None = None,
        parallel: bool | int = True,
    ) -> None:
        super().__init__(num_envs, scene, max_offset, estimator, seed, parallel)


def register() -> None:
    """Registers ``fulcrum/HapticWall-v0`` and ``fulcrum/FulcrumCircle-v0`` (done on import)."""
    for env_id, single, vector in [
        ("fulcrum/HapticWall-v0", "HapticWall", "HapticWallVector"),
        ("fulcrum/FulcrumCircle-v0", "FulcrumCircle", "FulcrumCircleVector"),
    ]:
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"fulcrum.envs:{single}",
            vector_entry_point=f"fulcrum.envs:{vector}",
            disable_env_checker=False,
        )
