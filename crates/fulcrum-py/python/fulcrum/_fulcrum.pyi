"""Type stubs of the extension module (the Rust engine). World frame and SI units throughout."""

from os import PathLike
from typing import Any, Literal, Protocol, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

Vec3 = npt.NDArray[np.float64]
ArrayLike3 = Sequence[float] | npt.NDArray[np.float64]

class SceneError(ValueError):
    """A scene, its URDF or a value set on it is invalid; the message is the CLI's."""

    file: str
    """The scene (or URDF) file."""
    field: str | None
    """The field as written (``body_wall.lateral.stiffness``), when one is to blame."""
    value: str | None
    """The value as text."""

class SimulationError(RuntimeError):
    """The simulation diverged; every step before ``step`` was kept."""

    step: int
    t: float
    quantity: str

class Scene:
    """A validated scene file; relative paths in it resolve against its folder."""

    @staticmethod
    def load(path: str | PathLike[str]) -> Scene: ...
    @staticmethod
    def from_toml(text: str, path: str | PathLike[str]) -> Scene: ...
    def set(self, path: str, value: bool | int | float | str) -> None:
        """Sets a value by dotted path (as ``fulcrum sweep --set``); validated whole."""
    def get(self, path: str) -> bool | int | float | str: ...
    def to_toml(self) -> str: ...
    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        """Pickles through the TOML and the path (``Scene.from_toml``)."""
    @property
    def path(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @property
    def seed(self) -> int: ...

class ShaftState:
    """The shaft relative to the incision: what a body-wall model sees."""

    incision: Vec3
    incision_velocity: Vec3
    wrist: Vec3
    direction: Vec3
    crossing_velocity: Vec3
    angular_velocity: Vec3
    def crossing(self) -> Vec3: ...
    def lateral_offset(self) -> Vec3: ...
    def lateral_velocity(self) -> Vec3: ...
    def axial_velocity(self) -> float: ...
    def depth(self) -> float: ...

class Perception:
    """What a hand perceives at the start of a step."""

    t: float
    handle: Vec3
    handle_velocity: Vec3
    incision: Vec3
    haptic_force: Vec3
    tip: Vec3

class BodyWallModel(Protocol):
    """A body wall written in Python (``advance``, ``stored_energy``, ``reset`` optional)."""

    def wrench(self, s: ShaftState, dt: float) -> ArrayLike3 | tuple[ArrayLike3, ArrayLike3]: ...

class Hand(Protocol):
    """A hand written in Python: the force on the handle (N), or None to let go."""

    def act(self, p: Perception) -> ArrayLike3 | None: ...

class StepReport:
    step: int
    t: float
    wrist: Vec3
    direction: Vec3
    true_wrist: Vec3
    true_tip: Vec3
    true_fulcrum: Vec3
    body_wall_force: Vec3
    body_wall_deflection: float
    insertion_depth: float
    inserted: bool
    torques: Vec3
    target: Vec3 | None
    hand_force: Vec3 | None
    hand_phase: str | None
    hand_stop: str | None
    wall_penetration_true: float | None
    wall_penetration_estimated: float | None
    haptic_force: Vec3 | None
    fixture_penetration_true: dict[str, float]
    fixture_penetration_estimated: dict[str, float | None]
    fixture_haptic_force: dict[str, Vec3]
    fixture_contact_force: dict[str, Vec3]
    fulcrum: dict[str, Vec3 | None]
    tips: dict[str, Vec3 | None]

class World:
    def __init__(
        self,
        scene: Scene,
        seed: int | None = None,
        body_wall: BodyWallModel | None = None,
        hand: Hand | None = None,
    ) -> None: ...
    def step(
        self, hand_force: ArrayLike3 | None = None, wrist_target: ArrayLike3 | None = None
    ) -> StepReport: ...
    def run(
        self, seconds: float | None = None, record: str | PathLike[str] | None = None
    ) -> dict[str, npt.NDArray[np.float64] | list[str]]:
        """The CLI's per-step CSV columns, one call, the GIL released."""
    def reset(self, seed: int | None = None) -> None: ...
    @property
    def t(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def stop(self) -> str | None:
        """Why the last run() ended before its duration, or None."""
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def joint_positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def joint_velocities(self) -> npt.NDArray[np.float64]: ...
    @property
    def estimator_labels(self) -> list[str]: ...
    @property
    def tip_labels(self) -> list[str]: ...
    @property
    def columns(self) -> list[str]: ...

Outcome = Literal["updated", "unchanged", "rejected", "skipped"]

class Ekf:
    """The paper's EKF; keyword arguments are the ``[estimators.ekf]`` keys."""

    def __init__(self, **config: Any) -> None: ...
    def update(self, t: float, p: ArrayLike3, i: ArrayLike3) -> Outcome: ...
    @property
    def fulcrum(self) -> Vec3 | None: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64] | None: ...
    def reset(self) -> None: ...

class DongLeastSquares:
    """Dong & Morel's least squares; keyword arguments are a ``[[estimators.dong]]`` table's."""

    def __init__(self, **config: Any) -> None: ...
    def update(self, t: float, p: ArrayLike3, i: ArrayLike3) -> Outcome: ...
    @property
    def fulcrum(self) -> Vec3 | None: ...
    def reset(self) -> None: ...

class Refinement:
    """Eqs. 9-11: pulls a fulcrum estimate onto the measured axis."""

    def __init__(self, gain: float = 0.01) -> None: ...
    def update(self, fulcrum: ArrayLike3, t: float, p: ArrayLike3, i: ArrayLike3) -> Vec3 | None: ...
    def reset(self) -> None: ...

def tip_through_fulcrum(p: ArrayLike3, fulcrum: ArrayLike3, instrument_length: float) -> Vec3 | None: ...
def estimate(
    t: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64],
    i: npt.NDArray[np.float64],
    config: dict[str, Any] | str | PathLike[str] | None = None,
) -> dict[str, npt.NDArray[np.float64]]:
    """``fulcrum estimate`` over arrays: the same columns and numbers."""

def bundled_scene(name: str) -> str: ...
def bundled_scenes() -> list[str]: ...

class _EnvCore:
    """One task environment (``fulcrum.envs``' engine side)."""

    def __init__(
        self, scene: Scene, task: str, seed: int | None = None, control_hz: float | None = None,
        max_episode_steps: int | None = None, action: str | None = None,
        max_speed: float | None = None, max_force: float | None = None,
        max_offset: float | None = None, estimator: str | None = None,
        warm_start: bool | None = None, scripted: bool | None = None,
        rewards: dict[str, float] | None = None, record: str | None = None,
        randomize: bool | dict[str, Any] | None = None, observation: str | None = None,
        response_time: float | None = None,
    ) -> None:
        """None: the task's default, which lives in Rust (``TaskConfig``) alone."""
    def describe(self) -> dict[str, Any]: ...
    def setting(self) -> dict[str, float] | None: ...
    def reset(self, seed: int) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def set_max_steps(self, n: int) -> None: ...
    def close(self) -> None: ...

class _VectorCore:
    """N task environments stepped in parallel inside Rust."""

    def __init__(
        self, scene: Scene, task: str, num_envs: int, seed: int | None = None,
        parallel: bool | int | None = None, control_hz: float | None = None,
        max_episode_steps: int | None = None, action: str | None = None,
        max_speed: float | None = None, max_force: float | None = None,
        max_offset: float | None = None, estimator: str | None = None,
        warm_start: bool | None = None, scripted: bool | None = None,
        rewards: dict[str, float] | None = None,
        randomize: bool | dict[str, Any] | None = None, observation: str | None = None,
        response_time: float | None = None,
    ) -> None: ...
    threads: int
    def describe(self) -> dict[str, Any]: ...
    @staticmethod
    def info_names() -> tuple[list[str], list[str]]: ...
    def reset(
        self, seed: int | None = None
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64], list[str | None]]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.bool_],
        npt.NDArray[np.bool_], npt.NDArray[np.float64], list[str | None],
    ]: ...
