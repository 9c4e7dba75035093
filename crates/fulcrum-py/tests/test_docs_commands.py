"""Every shell command in README.md and docs/*.md runs as written: each `fulcrum …` line of a
`sh` block (and the README's main job, `cargo run --release -p fulcrum-cli -- …`, through the same
build's binary), in the order of its page, from a folder laid out as the repository (`scenes/`,
`urdf/`), exits 0. A page's steps that the reader does by hand (bringing
one's own log) are done here the way the page says. The commands that are not the
CLI's (installing, the test command itself, opening the viewer) are listed with why they are not
run here; a new kind of command fails the test until it is run or listed."""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, run_cli

PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
MAIN_JOB = "cargo run --release -p fulcrum-cli -- "

# Commands of the pages that are not run here, and why.
NOT_RUN = {
    "cargo test": "the test command itself: CI runs it (.ci/run)",
    "pip install": "installing the package: tests/python does it into its own venv before this test",
    "rerun ": "opens the viewer (a window); the recordings' contents are tested in tests/rrd",
    "export FULCRUM=": "sets the binary for the Slurm job scripts below",
    "crates/fulcrum-cli/slurm/": "submits to a Slurm cluster: tests/slurm/run runs the scripts on a real one (.ci/run)",
    "sbatch ": "submits to a Slurm cluster: tests/slurm/run runs the scripts on a real one (.ci/run)",
    "python -m rl_zoo3.train": "trains with the RL Zoo (the rl extra: torch, not installed by CI); "
    "the benchmark's tuned rows read the same files (test_learning.py reads them without torch)",
    "python crates/fulcrum-py/examples/train_rllib.py": "RLlib (the rllib extra): "
    "tests/test_rllib.py runs it wherever the extra is installed",
}


def commands(page: Path) -> list[str]:
    """The commands of a page's `sh`/`bash` blocks, continuations joined, comments dropped."""
    out = []
    for block in re.findall(r"```(?:sh|bash|shell)\n(.*?)```", page.read_text(), flags=re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                out.append(line)
    return out


def by_hand(page: Path, before: str, cwd: Path) -> None:
    """The steps a page leaves to the reader before `before`, done as the page says."""
    if "samples.csv" in before and not (cwd / "samples.csv").exists():
        # docs/own-logs.md: one's own log (t, p_*, i_*), and estimators.toml as the page shows it.
        t = np.arange(4000) * 1e-3
        fulcrum = np.array([0.0, 0.0, 0.0])
        wrist = np.stack([0.05 * np.cos(2 * np.pi * 0.5 * t), 0.05 * np.sin(2 * np.pi * 0.5 * t), 0.25 + 0 * t], 1)
        direction = fulcrum - wrist
        rows = ["t,p_x,p_y,p_z,i_x,i_y,i_z"] + [
            ",".join(repr(float(v)) for v in (t[k], *wrist[k], *direction[k])) for k in range(len(t))
        ]
        (cwd / "samples.csv").write_text("\n".join(rows) + "\n")
        toml = re.findall(r"```toml\n(.*?)```", page.read_text(), flags=re.S)
        assert toml, f"{page.name}: the estimators.toml the page shows"
        (cwd / "estimators.toml").write_text(toml[0])


def test_every_page_has_its_commands_run_or_listed():
    seen = 0
    for page in PAGES:
        for c in commands(page):
            seen += 1
            assert c.startswith(("fulcrum ", MAIN_JOB)) or any(c.startswith(p) for p in NOT_RUN), (
                f"{page.relative_to(REPO)}: `{c}` is neither run by this test nor listed in NOT_RUN"
            )
    assert seen >= 15, seen


@pytest.mark.parametrize("page", [p for p in PAGES if any(c.startswith(("fulcrum ", MAIN_JOB)) for c in commands(p))],
                         ids=lambda p: p.name)
def test_the_commands_of_a_page_run_as_written(page, tmp_path, fulcrum_bin):
    for d in ("scenes", "urdf"):
        os.symlink(REPO / d, tmp_path / d)
    ran = 0
    for c in commands(page):
        if c.startswith(MAIN_JOB):
            c = "fulcrum " + c[len(MAIN_JOB):]
        if not c.startswith("fulcrum "):
            continue
        by_hand(page, c, tmp_path)
        args = shlex.split(c)[1:]
        r = run_cli(fulcrum_bin, *args, cwd=tmp_path)
        assert r.returncode == 0, f"{page.relative_to(REPO)}: `{c}` exited {r.returncode}:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        ran += 1
        # What the command says it writes is there.
        for flag in ("--out", "--output", "--junit", "--summary-md", "--save-baseline"):
            if flag in args:
                target = tmp_path / args[args.index(flag) + 1]
                assert target.exists(), f"{page.relative_to(REPO)}: `{c}` did not write {target.name}"
    assert ran > 0
