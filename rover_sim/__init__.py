"""The simulator: a beltless Pioneer AT on a seeded sand track, with its sensors and driver.

- :mod:`rover_sim.config`: frozen run configuration, the home of every sweepable parameter.
- :mod:`rover_sim.track`: the seeded heightfield (footprints, roughness).
- :mod:`rover_sim.simulation`: MjSpec assembly of scene + track + drive train, stepping, read-outs.
- :mod:`rover_sim.sensors`: quantized encoders and the fibre-optic gyro model.
- :mod:`rover_sim.paths`, :mod:`rover_sim.driver`: the paper's trajectories and its operator.
- :mod:`rover_sim.runner`: the one loop that owns the rates; :mod:`rover_sim.run_files` on disk.
- :mod:`rover_sim.env`: a ``dm_env`` environment; :mod:`rover_sim.rerun_log`: the Rerun bridge.
- :mod:`rover_sim.cli`: the ``rover-sim`` command.
"""
