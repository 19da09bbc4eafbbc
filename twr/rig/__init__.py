"""The hardware of Sec. 5: the test rig's loop settings, sensors, voltage-limited drive, reduced controllers.

- :mod:`twr.rig.config`: the loop settings (50 Hz, RK4 x 8);
- :mod:`twr.rig.sensors`: the seeded sensor model (delays and errors per channel);
- :mod:`twr.rig.voltage_motor`: the back-EMF-limited drive;
- :mod:`twr.rig.designs`: the reduced controllers of Sec. 5.1 (specs and default weights, designed by
  :func:`twr.lqr.design`);
- :mod:`twr.rig.modes`: the modes of the linearised 50 Hz loop.

The loop itself is :func:`twr.simulate.simulate` with the ``sensor`` and ``drive`` options;
:func:`twr.rig.config.rig_config` gives its settings for the robot of Sec. 5.
"""
