"""fulcrum: a physics-simulated training environment for robotic minimally invasive surgery.

Scenes and worlds (``Scene``, ``World``), the paper's estimators on their own (``Ekf``,
``DongLeastSquares``, ``Refinement``, ``tip_through_fulcrum``, ``estimate``) and Gymnasium
environments (``fulcrum.envs``: ``fulcrum/HapticWall-v1``, ``fulcrum/FulcrumCircle-v1``), on the
same Rust engine as the ``fulcrum`` command line; ``fulcrum.live`` is a client of a live scene's
UDP protocol (a haptic device's adapter) and a virtual person to close the loop with. ``fulcrum.wrappers``
holds the training-only wrappers a tuned recipe names in its RL Zoo entry (``DepthShaping``). Units are SI (m, s, N) and world frame
throughout; angles appear only as ``*_deg`` configuration keys.
"""

from ._fulcrum import (
    DongLeastSquares,
    Ekf,
    Perception,
    Refinement,
    Scene,
    SceneError,
    ShaftState,
    SimulationError,
    StepReport,
    World,
    __version__,
    bundled_scene,
    bundled_scenes,
    estimate,
    tip_through_fulcrum,
)

__all__ = [
    "DongLeastSquares",
    "Ekf",
    "Perception",
    "Refinement",
    "Scene",
    "SceneError",
    "ShaftState",
    "SimulationError",
    "StepReport",
    "World",
    "__version__",
    "bundled_scene",
    "bundled_scenes",
    "estimate",
    "tip_through_fulcrum",
]


def _register_envs() -> None:
    try:
        import gymnasium  # noqa: F401
    except ImportError:  # gymnasium is a dependency; a bare build may lack it
        return
    from . import envs

    envs.register()


_register_envs()
