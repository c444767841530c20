"""Sand from terramechanics: the ``rover_sim.soil`` MuJoCo engine plugin and its parameters.

- ``soil.c``: the plugin (Bekker / Wong-Reece normal stress, Janosi and hump shear, Ishigami
  lateral shear and bulldozing, rut memory in ``plugin_state``): its configuration, checked at
  creation, its callbacks and its state's advance; ``wheel.c``: one wheel's terramechanics;
  ``soil.h``: the named state and sensor slots and the soil parameters with their ranges (the
  C twins of ``attach.WHEEL_STATE_NAMES``, ``attach.SENSOR_COLUMNS`` and ``presets.PARAMETERS``,
  compared by tests/test_soil.py); ``soil_math.h``: the fast math with its accuracy bounds;
  ``rover_sim/plugin_config.h``, shared with the firmware plugin: reading a configuration's
  numbers, ranges and word lists (a value too long for its buffer is refused). Built
  by ``pip install`` into ``librover_soil.so`` beside this file and registered by ``import
  mujoco`` through the ``mujoco.plugins`` entry point (:func:`register`).
- :mod:`rover_sim.soil.presets`: ``SoilConfig`` and the named soils with their sources.
- :mod:`rover_sim.soil.attach`: adding the plugin, its grid and its sensor to an ``MjSpec``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

LIBRARY = Path(__file__).resolve().parent / "librover_soil.so"
PLUGIN_NAME = "rover_sim.soil"
_handle: ctypes.CDLL | None = None


def register() -> None:
    """Load the plugin library once (its constructor registers ``rover_sim.soil`` with MuJoCo).

    The ``mujoco.plugins`` entry point: ``import mujoco`` calls it, so that any model that uses
    the plugin (a run's ``model.xml``) loads with plain ``mujoco.MjModel.from_xml_path``.
    """
    global _handle
    if _handle is not None:
        return
    import mujoco  # noqa: F401  (libmujoco must be loaded before the plugin that links it)

    if _handle is not None:  # importing mujoco just ran this entry point itself
        return
    if not LIBRARY.is_file():
        raise ImportError(f"the soil plugin {LIBRARY} is not built: reinstall the project "
                          "(pip install -e .), which compiles it")
    _handle = ctypes.CDLL(str(LIBRARY))
