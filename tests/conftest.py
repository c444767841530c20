"""Shared test helpers: the command line in a subprocess, and a noise-free gyro; and how the
suite splits over pytest-xdist's workers (``scripts/test.sh`` runs ``-n auto --dist
loadgroup``): the tests that share a fixture wider than one test, or a resource they name with
``@pytest.mark.shares(NAME)`` (a local Ray cluster), run on one worker, so such a fixture is
built once and such a resource is never used by two workers at once; every other test goes to
whichever worker is free."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rover_sim.sensors import GyroConfig

ROOT = Path(__file__).resolve().parents[1]
#: A gyro with every error term off but its 1 µrad angle quantum.
QUIET_GYRO = GyroConfig(arw_deg_per_sqrt_h=0.0, bias_instability_deg_per_h=0.0,
                        turn_on_bias_sigma_deg_per_h=0.0, scale_factor_sigma_ppm=0.0)


def rover_sim(*args: str, timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    """``rover-sim ARGS`` in a fresh interpreter (as a user runs it), text captured."""
    return subprocess.run([sys.executable, "-m", "cli", *map(str, args)], capture_output=True,
                          text=True, cwd=kwargs.pop("cwd", ROOT), timeout=timeout, **kwargs)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "shares(name): tests that use the resource NAME run on "
                            "one xdist worker, one at a time (tests/conftest.py)")


_WIDE_SCOPES = ("class", "module", "package", "session")


def _shared_keys(item: pytest.Item) -> list[str]:
    """What an item shares with other items: the suite's own fixtures wider than a test
    (a module's by module, the conftest's by name) and the names of its ``shares`` marks."""
    keys = [f"shares:{mark.args[0]}" for mark in item.iter_markers("shares")]
    info = getattr(item, "_fixtureinfo", None)
    for name in info.names_closure if info is not None else ():
        defs = info.name2fixturedefs.get(name)
        if not defs or defs[-1].scope not in _WIDE_SCOPES:
            continue
        home = Path(defs[-1].func.__code__.co_filename)
        if home.parent != ROOT / "tests":  # pytest's and plugins' own (tmp_path_factory, ...)
            continue
        keys.append(name if home.name == "conftest.py" else f"{home.name}::{name}")
    return keys


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Items joined by a shared key (transitively) get one ``xdist_group``: --dist loadgroup
    sends each group whole to one worker. Without xdist the marks do nothing."""
    parent: dict[str, str] = {}

    def root(key: str) -> str:
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    item_keys = [_shared_keys(item) for item in items]
    for keys in item_keys:
        for key in keys[1:]:
            parent[root(key)] = root(keys[0])
    for item, keys in zip(items, item_keys, strict=True):
        if keys:
            item.add_marker(pytest.mark.xdist_group(root(keys[0])))


@pytest.fixture(scope="session")
def smoke_reproduction(tmp_path_factory) -> tuple[Path, str]:
    """``rover-sim reproduce --smoke --seed 3`` run once for the suite: (its output directory,
    its stderr). Tests read it and never change it (the reproduction's own tests and the resumed
    reproduction's uninterrupted twin share it)."""
    out = tmp_path_factory.mktemp("reproduce") / "smoke"
    result = rover_sim("reproduce", "--smoke", "--out", str(out), "--seed", "3")
    assert result.returncode == 0, result.stderr
    return out, result.stderr


@pytest.fixture
def quiet_gyro() -> GyroConfig:
    return QUIET_GYRO


def floor_load_n(model, data) -> float:
    """The normal force the rigid floor under the sand carries (N): where a tyre sinks through
    the layer it bottoms out there (models/pioneer_at/README.md)."""
    from rover_sim.wheel_rig import floor_load_n as load_on

    return load_on(model, data, model.geom("floor").id)


def assert_same_tables(saved: dict, read: dict, parts=("log", "truth")) -> None:
    """``saved`` (a run as the evaluation gets it) holds ``read``'s tables (a run as read_run
    reads it): the same columns in the same order, each of the same dtype and values."""
    import numpy as np

    for part in parts:
        assert list(saved[part]) == list(read[part])
        for name, column in read[part].items():
            assert saved[part][name].dtype == column.dtype
            np.testing.assert_array_equal(saved[part][name], column)
