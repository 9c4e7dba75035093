"""The "From Python" examples (docs/python.md, linked from the README), run as written (from a
folder laid out as the repository: `scenes/`, `urdf/`, and `out/circle.csv` as the main job writes
it), so that what a new user copies works."""

from __future__ import annotations

import os
import re

import numpy as np

from conftest import REPO, run_cli


DOC = REPO / "docs" / "python.md"


def python_blocks() -> list[str]:
    """Every Python block of docs/python.md, in order (the whole file is the "From Python" section)."""
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_from_python_examples_run_as_written(tmp_path, fulcrum_bin, monkeypatch):
    blocks = python_blocks()
    assert len(blocks) == 4, "one example each: scenes and worlds, models, estimators, Gymnasium"
    for d in ("scenes", "urdf"):
        os.symlink(REPO / d, tmp_path / d)
    r = run_cli(fulcrum_bin, "run", "scenes/circle.toml", "--duration", "2", "--no-rrd", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(DOC.relative_to(REPO)), "exec"), namespace)
    # What the examples leave behind is what they say.
    assert (tmp_path / "out" / "py.rrd").stat().st_size > 0
    # The hand lets go on the first step it perceives t > 2 s (a step of 1 ms): the run ends there
    # rather than at the 5 s asked for.
    assert abs(namespace["cols"]["t"][-1] - 2.0) < 0.005, "the Python hand lets go at 2 s"
    assert np.isfinite(namespace["tip"]).all()
    assert set(namespace["est"]) >= {"ekf_x", "dong50_x"}
    assert namespace["obs"].shape == (16, namespace["envs"].single_observation_space.shape[0])
    assert namespace["picture"].shape == (256, 256, 3)
    # The Gymnasium example works on its own, in a fresh interpreter's namespace.
    alone: dict = {}
    exec(compile(blocks[3], str(DOC.relative_to(REPO)), "exec"), alone)
    assert alone["rewards"].shape == (16,)
