"""Shared fixtures: where the real trials live (skipped when absent) and the sample data."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(__file__).resolve().parents[2] / "shared"
SHARED_DATA = SHARED / "data"
SAMPLE_DATA = REPO / "sample_data"


def shared_trials() -> list[Path]:
    """All real C3D trials of ../shared/data (empty when the folder is absent)."""
    return sorted(SHARED_DATA.glob("*.c3d")) if SHARED_DATA.is_dir() else []


@pytest.fixture
def shared_data() -> Path:
    """The ../shared/data folder; the test is skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent (real trials from other labs)")
    return SHARED_DATA


def unstated_outcome(path: Path, action) -> None:
    """The law for a real trial whose outcome no table states yet (a file newly added to
    ../shared/data): ``action(path)`` returns, or raises a one-line ComfusionError naming the file.
    Anything else (another exception, a traceback) fails; the table entry then says more."""
    from comfusion.errors import ComfusionError

    try:
        action(path)
    except ComfusionError as error:
        assert path.name in str(error) and "\n" not in str(error)


def shared_file(name: str) -> Path:
    """One real trial by file name; skip the test when it is absent."""
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"../shared/data/{name} is absent")
    return path
