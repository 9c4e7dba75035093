"""Shared fixtures: the repository's scenes and the `fulcrum` CLI for cross-checks."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
SCENES = REPO / "scenes"


@pytest.fixture(scope="session")
def fulcrum_bin() -> Path:
    """The CLI of the same build: $FULCRUM_BIN (set by tests/python), else the release binary in
    the cargo target dir. A missing binary fails the test (no silent skip)."""
    candidates = []
    if os.environ.get("FULCRUM_BIN"):
        candidates.append(Path(os.environ["FULCRUM_BIN"]))
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    candidates.append(target / "release" / "fulcrum")
    found = shutil.which("fulcrum")
    if found:
        candidates.append(Path(found))
    for c in candidates:
        if c.is_file():
            return c
    pytest.fail(f"no fulcrum CLI found (tried {candidates}); run bash tests/python or set FULCRUM_BIN")


def run_cli(binary: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=600, cwd=cwd)


def read_csv(path: Path) -> dict[str, np.ndarray | list[str]]:
    """A CSV as columns: numbers as float64 (an empty field is NaN), text kept as text."""
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray | list[str]] = {}
    for k, name in enumerate(header):
        col = [r[k] for r in body]
        try:
            out[name] = np.array([float(v) if v != "" else np.nan for v in col])
        except ValueError:
            out[name] = col
    return out


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal as IEEE bit patterns, NaN included (the CLI writes NaN as an empty field)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return False
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(nan | (a.view(np.uint64) == b.view(np.uint64))))
