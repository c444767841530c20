"""Builds the soil plugin (rover_sim/soil/soil.c and wheel.c) into rover_sim/soil/librover_soil.so
and the wheel firmware plugin (rover_sim/firmware/*.c) into rover_sim/firmware/librover_firmware.so.

Each plugin is a plain shared library, not a Python extension module: it is compiled against the
headers of the mujoco wheel found at build time (``mujoco-core``, declared in pyproject.toml's
build requirements) and linked to its ``libmujoco.so.X.Y.Z`` by soname, which ``import mujoco``
has already loaded when ``rover_sim.soil.register`` (``rover_sim.firmware.register``) opens it.

What a wheel holds is listed here too (``PACKAGES``, ``PACKAGE_DIR``, ``PACKAGE_DATA``), because
the top-level ``models/`` of the source tree is installed as the package ``rover_sim.models``, a
mapping setuptools' package discovery cannot see. A wheel is thus self-contained: code, MJCF,
the paper's tables and the compiled plugin (``pip install .``, ``pip install git+URL`` and a Ray
worker's ``pip`` runtime_env all give a working package, no source tree needed). Everything else
about the package is in pyproject.toml; MANIFEST.in says what an sdist carries.
"""

import glob
import importlib.util
import os
import sys

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext


def mujoco_dir() -> str:
    """The installed mujoco package's directory (found without importing it)."""
    spec = importlib.util.find_spec("mujoco")
    for path in (spec.submodule_search_locations or []) if spec else []:
        if os.path.exists(os.path.join(path, "include", "mujoco", "mjplugin.h")):
            return path
    raise RuntimeError("building the plugins needs mujoco's headers: mujoco-core must be "
                       "installed in the build environment (pyproject.toml's build requires)")


class BuildPlugin(build_ext):
    """build_ext for a plain library: the name librover_soil.so, no PyInit_ symbol."""

    def get_ext_filename(self, ext_name):
        *package, name = ext_name.split(".")
        return os.path.join(*package, f"lib{name}.so")

    def get_export_symbols(self, ext):
        return []

    def build_extensions(self):
        root = mujoco_dir()
        libraries = sorted(glob.glob(os.path.join(root, "libmujoco.so.*")))
        if not libraries:
            raise RuntimeError(f"no libmujoco.so.* in {root}")
        for ext in self.extensions:
            ext.include_dirs.append(os.path.join(root, "include"))
            ext.library_dirs.append(root)
            ext.extra_link_args.append("-l:" + os.path.basename(libraries[0]))
        super().build_extensions()


#: The importable packages: the layers (tests/test_architecture.py) and the models.
PACKAGES = [*find_packages(include=["checks*", "odometry*", "controllers*", "rover_sim*",
                                    "experiments*", "cli*"]), "rover_sim.models"]
#: models/ stays at the top of the source tree (one folder per model) and installs inside
#: rover_sim, where it cannot clash with another distribution's top-level ``models``.
PACKAGE_DIR = {"rover_sim.models": "models"}
#: Data read at run time through importlib.resources (rover_sim.model, experiments.paper) and the
#: models' derivations; the plugin library is build_ext's output, added to the wheel by it.
MODEL_FILES = ["*.xml", "*.md", "*.stl", "*.obj", "*.msh", "*.png",  # MJCF and its assets
               "*.json", "*.jsonl", "*.csv",  # the calibration studies' records
               "*.toml"]  # the robot files (rover_sim.robots)
PACKAGE_DATA = {
    "rover_sim.models": [f"**/{pattern}" for pattern in MODEL_FILES],
    "experiments": ["paper/*.csv", "paper/README.md", "specs/*.toml"],
}

#: What both plugins include: reading a plugin's configuration (numbers, ranges, word lists).
SHARED_HEADERS = ["rover_sim/plugin_config.h"]
#: The soil plugin: soil.c (the MuJoCo plugin) and wheel.c (one wheel's terramechanics), with the
#: headers they share (MANIFEST.in puts all of them in the sdist).
PLUGIN_SOURCES = ["rover_sim/soil/soil.c", "rover_sim/soil/wheel.c"]
PLUGIN_HEADERS = ["rover_sim/soil/soil.h", "rover_sim/soil/soil_math.h", *SHARED_HEADERS]
#: The wheel firmware plugin (rover_sim/firmware): the servo laws of controllers/ in C, and the
#: operator's loop (operator.c), built without fused multiply-adds or the compiler's built-in
#: maths, so that its arithmetic is numpy's and Python's math's operation for operation.
FIRMWARE_SOURCES = ["rover_sim/firmware/firmware.c", "rover_sim/firmware/laws.c",
                    "rover_sim/firmware/p2os.c", "rover_sim/firmware/operator.c"]
FIRMWARE_HEADERS = ["rover_sim/firmware/firmware.h", "rover_sim/firmware/operator.h",
                    *SHARED_HEADERS]
C_FLAGS = ["-O2", "-std=c11", "-Wall", "-Wextra", "-fno-math-errno"]
#: The CSV tables' writer (rover_sim/tables): C++17's std::to_chars, which libstdc++ has from
#: GCC 11. Optional: a build without it leaves rover_sim.run_files.write_csv to Python's
#: formatting, to the same bytes. Linked as needed, so that the libmujoco BuildPlugin links every
#: library to stays out of it (it uses nothing of MuJoCo's and loads without it).
TABLES = Extension("rover_sim.tables.rover_tables", ["rover_sim/tables/rows.cc"],
                   extra_compile_args=["-O2", "-std=c++17", "-Wall", "-Wextra"],
                   extra_link_args=["-Wl,--as-needed"], optional=True)

if sys.platform != "linux":
    raise RuntimeError("the plugins are built for Linux (gcc, libmujoco.so)")

setup(
    packages=PACKAGES,
    package_dir=PACKAGE_DIR,
    package_data=PACKAGE_DATA,
    ext_modules=[Extension("rover_sim.soil.rover_soil", PLUGIN_SOURCES, depends=PLUGIN_HEADERS,
                           extra_compile_args=["-O2", "-std=c11", "-Wall", "-fno-math-errno"],
                           libraries=["m"]),
                 TABLES,
                 Extension("rover_sim.firmware.rover_firmware", FIRMWARE_SOURCES,
                           depends=FIRMWARE_HEADERS,
                           extra_compile_args=[*C_FLAGS, "-ffp-contract=off", "-fno-builtin"],
                           libraries=["m"])],
    cmdclass={"build_ext": BuildPlugin},
)
