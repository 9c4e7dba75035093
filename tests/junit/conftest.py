import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fulcrum_bin():
    """The CLI of the same build (tests/python sets FULCRUM_BIN)."""
    path = os.environ.get("FULCRUM_BIN")
    if not path or not pathlib.Path(path).exists():
        pytest.skip("FULCRUM_BIN is not set to the fulcrum binary (run through tests/python)")
    return path
