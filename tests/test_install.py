"""The package without its source tree: the wheel, and Ray workers that have only it.

A wheel holds the MJCF models (as ``rover_sim/models/``), the paper's tables and the compiled soil
plugin; installed into a fresh venv outside the tree it runs ``rover-sim run``, ``odometry``,
``wheel-rig``, ``reproduce --smoke`` and a Ray sweep whose workers have only the package.

The wheel is built the way ``python -m build`` builds one, from the files a clone has: an sdist
(setuptools' PEP 517 hook), then ``pip wheel`` of that sdist in pip's isolated build environment
(pyproject's build requirements, mujoco-core's headers; ~10 s). The venv tests install the wheel
with its dependencies from the package index (a minute or two): they run when
ROVER_SIM_TEST_WHEEL=1, as .ci/run sets, and are skipped otherwise.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import textwrap
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

VENV_TESTS = os.environ.get("ROVER_SIM_TEST_WHEEL") == "1"
needs_venv = pytest.mark.skipif(
    not VENV_TESTS, reason="installs the wheel into a fresh venv from the package index (~2 min): "
                           "set ROVER_SIM_TEST_WHEEL=1 (.ci/run does)")
SPEC = """
[grid]
seed = [3, 4]

[fixed]
path = "straight"
speed_mm_s = 1500

[calibration]
speed_mm_s = 1500
"""


def _clone_files(dest: Path) -> Path:
    """The files a fresh clone of the tree has (tracked, or new and not ignored), copied."""
    listing = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], cwd=ROOT, capture_output=True)
    if listing.returncode != 0:  # not a git checkout: the tree without build products
        shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(
            ".git", "build", "*.egg-info", "*.so", "__pycache__"))
        return dest
    for name in filter(None, listing.stdout.decode().split("\0")):
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    return dest


def _run(*args, **kwargs) -> subprocess.CompletedProcess:
    res = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=1800,
                         **kwargs)
    assert res.returncode == 0, res.stderr[-3000:]
    return res


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, Path]:
    """{"clone", "sdist", "wheel"}: a clone's files, their sdist, the wheel built from it."""
    tmp = tmp_path_factory.mktemp("dist")
    clone = _clone_files(tmp / "clone")
    code = "import sys, setuptools.build_meta as b; print(b.build_sdist(sys.argv[1]))"
    res = _run(sys.executable, "-c", code, tmp, cwd=clone)
    sdist = tmp / res.stdout.strip().splitlines()[-1]
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--disable-pip-version-check", "-q",
         "--wheel-dir", tmp / "wheel", sdist)
    (wheel,) = (tmp / "wheel").glob("rover_sim-*.whl")
    return {"clone": clone, "sdist": sdist, "wheel": wheel}


def test_the_wheel_holds_the_models_the_papers_tables_and_the_plugin(dist):
    names = set(zipfile.ZipFile(dist["wheel"]).namelist())
    models = sorted(p.relative_to(dist["clone"] / "models").as_posix()
                    for p in (dist["clone"] / "models").rglob("*") if p.is_file())
    assert {"pioneer_at/scene.xml", "pioneer_at/pioneer_at.xml", "wheel_rig/scene.xml"} <= set(
        models)
    missing = [f"rover_sim/models/{m}" for m in models if f"rover_sim/models/{m}" not in names]
    assert not missing, f"the wheel lacks {missing}"
    assert {"rover_sim/models/__init__.py", "experiments/paper/table1.csv",
            "experiments/paper/table2.csv", "rover_sim/soil/librover_soil.so"} <= names
    assert not [n for n in names if n.startswith("models/")], "a top-level models package"


def test_the_sdist_carries_the_sources_and_no_built_plugin(dist):
    names = {n.split("/", 1)[-1] for n in tarfile.open(dist["sdist"]).getnames()}
    assert {"models/pioneer_at/scene.xml", "models/wheel_rig/scene.xml", "models/__init__.py",
            "experiments/paper/table1.csv", "rover_sim/soil/soil.c", "MANIFEST.in",
            "rover_sim/plugin_config.h", "rover_sim/firmware/laws.c"} <= names
    assert not [n for n in names if n.endswith(".so")]


@pytest.fixture(scope="module")
def venv(dist, tmp_path_factory):
    """A fresh venv outside the source tree with the wheel (and its Ray extra) installed, a
    working directory outside the tree and an environment without PYTHONPATH; the venv (1.6 GB)
    is removed afterwards."""
    if not VENV_TESTS:
        pytest.skip("ROVER_SIM_TEST_WHEEL is not 1")
    root = tmp_path_factory.mktemp("venv")
    assert ROOT not in root.parents
    subprocess.run([sys.executable, "-m", "venv", str(root / "env")], check=True, timeout=300)
    python = root / "env" / "bin" / "python"
    _run(python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
         f"{dist['wheel']}[ray]")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MUJOCO_GL"] = "disable"
    (root / "work").mkdir()
    yield {"python": python, "bin": python.parent, "prefix": root / "env", "env": env,
           "cwd": root / "work"}
    shutil.rmtree(root / "env", ignore_errors=True)


def _in_venv(venv: dict, *args, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], cwd=venv["cwd"], env=venv["env"],
                          capture_output=True, text=True, timeout=timeout)


@needs_venv
def test_the_installed_package_reads_its_files_from_the_venv(venv):
    code = ("import json, experiments.paper as p, rover_sim, rover_sim.model as m, "
            "rover_sim.soil as s, rover_sim.wheel_rig as w\n"
            "print(json.dumps([rover_sim.__file__, str(m.SCENE_XML), str(w.RIG_XML), "
            "str(p.PAPER_DIR), str(s.LIBRARY), len(p.load_table1())]))")
    res = _in_venv(venv, venv["python"], "-c", code)
    assert res.returncode == 0, res.stderr
    *paths, rows = json.loads(res.stdout)
    for path in paths:
        assert Path(path).is_relative_to(venv["prefix"]), path
        assert Path(path).exists(), path
    assert rows == 21


@needs_venv
def test_run_then_odometry_from_the_wheel(venv):
    run = _in_venv(venv, venv["bin"] / "rover-sim", "run", "--path", "straight", "--speed",
                   "1500", "--seed", "1", "--out", "run1", "--quiet")
    assert run.returncode == 0, run.stderr
    info = json.loads((venv["cwd"] / "run1" / "run.json").read_text())
    odo = _in_venv(venv, venv["bin"] / "rover-sim", "odometry", "run1/log.csv", "--rule", "er2",
                   "--metres-per-count", info["metres_per_count"], "--track-width",
                   info["track_width_m"])
    assert odo.returncode == 0, odo.stderr
    assert 9.0 < json.loads(odo.stdout)["x"] < 11.0  # the straight path is 10 m


@needs_venv
def test_wheel_rig_from_the_wheel(venv):
    res = _in_venv(venv, venv["bin"] / "rover-sim", "wheel-rig", "--soil", "lll-dry-sand",
                   "--load-n", "64", "--slip", "0.2", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1])["sinkage_m"] > 0


@needs_venv
def test_reproduce_smoke_from_the_wheel(venv):
    res = _in_venv(venv, venv["bin"] / "rover-sim", "reproduce", "--smoke", "--jobs", "2",
                   "--out", "repro", "--quiet")
    assert res.returncode == 0, res.stderr
    results = json.loads((venv["cwd"] / "repro" / "results.json").read_text())
    assert len(results["table1"]) == 2 and len(results["table2_runs"]) == 2


RAY_DRIVER = textwrap.dedent("""
    import json, os, sys
    import ray
    from cli.main import main

    @ray.remote
    def where():
        import rover_sim.model
        return {"module": rover_sim.model.__file__, "scene": str(rover_sim.model.SCENE_XML),
                "sys_path": sys.path, "cwd": os.getcwd()}

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        print(json.dumps(ray.get(where.remote())), flush=True)
        status = main(["sweep", "spec.toml", "--out", "sweep", "--executor", "ray",
                       "--jobs", "2"])
    finally:
        ray.shutdown()
    sys.exit(status)
""")


@needs_venv
def test_ray_sweep_whose_workers_have_only_the_package(venv):
    """A local Ray instance started from the venv: its workers run the venv's interpreter in a
    directory outside the tree, so they see nothing but the installed package."""
    (venv["cwd"] / "spec.toml").write_text(SPEC)
    (venv["cwd"] / "driver.py").write_text(RAY_DRIVER)
    res = _in_venv(venv, venv["python"], "driver.py")
    assert res.returncode == 0, res.stderr[-3000:]
    worker = json.loads(res.stdout.splitlines()[0])
    assert Path(worker["module"]).is_relative_to(venv["prefix"])
    assert Path(worker["scene"]).is_relative_to(venv["prefix"])
    assert not [p for p in worker["sys_path"] if Path(p) == ROOT or ROOT in Path(p).parents]
    with open(venv["cwd"] / "sweep" / "results.csv") as f:
        rows = f.read().splitlines()[1:]
    assert len(rows) == 2 * 5  # two runs, five rules each
    runs = [json.loads(p.read_text()) for p in (venv["cwd"] / "sweep" / "runs").glob("*.json")]
    assert len(runs) == 2 and all(r["status"] == "stopped" for r in runs), runs
