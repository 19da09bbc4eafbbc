"""Traction-aware balancing on courses (``nox -s traction_study``): scenarios, controllers (on the robot's sensor set
or the ideal one), metrics and the completion rule, the schedule's certificates, the NMPC variants, the sensor
ablation, and the traction campaign over randomized courses."""
