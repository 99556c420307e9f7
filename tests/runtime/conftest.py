"""Models for the runtime tests: built once per run (numba caches compile once)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WAGON = ROOT / "config" / "vehicles" / "manchester_vehicle1.toml"
SINGLE = ROOT / "config" / "vehicles" / "single_wheelset.toml"
TRACK = ROOT / "tracks" / "r1200_c40.toml"
LAYOUTS = ROOT / "config" / "rt"


@pytest.fixture(scope="session")
def wagon():
    """The Manchester wagon (8 wheels), online contact, 45 m/s on R 1200 m."""
    from simrt.sim import from_files

    return from_files(WAGON, TRACK, 45.0, contact="online")


@pytest.fixture(scope="session")
def single():
    """The single suspended wheelset (2 wheels), table contact, 10 m/s on straight track."""
    from simrt.sim import from_files

    return from_files(SINGLE, ROOT / "tracks" / "straight.toml", 10.0)


def layout(name, **update):
    from simrt.runtime.workers import load_layout

    lay = load_layout(LAYOUTS / f"{name}.toml")
    return lay.model_copy(update=update) if update else lay
