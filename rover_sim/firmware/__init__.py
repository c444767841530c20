"""The wheel firmware inside ``mj_step``: the ``rover_sim.firmware`` MuJoCo engine plugin.

- ``firmware.c``: the plugin: its configuration, checked at creation, the encoders quantized
  at the servo rate, the servo cycle every ``servo_steps`` physics steps, the motor duty written
  into the motors' ``ctrl``, and the record of the sensor readings at the end of each control
  period into an array the host lends it; ``laws.c`` and ``p2os.c``: one servo cycle of
  ``controllers/``' PID, CCC (four wheels and n a side) and the Pioneer's P2OS servo, in their
  arithmetic; ``firmware.h``: the configuration and the state layout (which the host reads
  from the plugin, ``rover_firmware_instance``); ``rover_sim/plugin_config.h``, shared with
  the soil plugin: reading a configuration's numbers, ranges and word lists. Built by
  ``pip install`` into ``librover_firmware.so`` beside this file and registered by ``import
  mujoco`` through the ``mujoco.plugins`` entry point (:func:`register`), so a saved
  ``model.xml`` loads and runs alone.
- :mod:`rover_sim.firmware.attach`: adding the plugin to an ``MjSpec`` for a run's controller,
  and :class:`~rover_sim.firmware.attach.Firmware`, the host's view of it (the command, the
  record, the stall counts).
- ``operator.c`` (``operator.h``) in the same library, not part of the plugin: the operator of
  ``rover_sim.driver`` and ``rover_sim.runner``'s loop around it, which call ``mj_step``
  themselves between decisions; :mod:`rover_sim.firmware.operator` is the host's side. A
  saved ``model.xml`` does not need it (its firmware keeps the last command).

The numpy controllers of ``controllers/`` stay the reference (and what ``RoverEnv`` users
replace); ``RunConfig.firmware`` chooses which one a run uses.
"""

from __future__ import annotations

import ctypes
from enum import StrEnum
from pathlib import Path

LIBRARY = Path(__file__).resolve().parent / "librover_firmware.so"
PLUGIN_NAME = "rover_sim.firmware"
_handle: ctypes.CDLL | None = None


class FirmwareMode(StrEnum):
    """Where a run's wheel servo runs (``RunConfig.firmware``)."""

    COMPILED = "compiled"  # the rover_sim.firmware plugin, inside mj_step
    PYTHON = "python"  # the numpy controller of controllers/, between mj_step calls


def register() -> ctypes.CDLL:
    """Load the plugin library once (its constructor registers ``rover_sim.firmware`` with
    MuJoCo) and return it. The ``mujoco.plugins`` entry point: ``import mujoco`` calls it."""
    global _handle
    if _handle is not None:
        return _handle
    import mujoco  # noqa: F401  (libmujoco must be loaded before the plugin that links it)

    if _handle is not None:  # importing mujoco just ran this entry point itself
        return _handle
    if not LIBRARY.is_file():
        raise ImportError(f"the firmware plugin {LIBRARY} is not built: reinstall the project "
                          "(pip install -e .), which compiles it")
    _handle = ctypes.CDLL(str(LIBRARY))
    return _handle
