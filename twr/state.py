"""The plant state layout shared by every model, controller and result.

``z = [x, theta, phi, x_dot, theta_dot, phi_dot, omega]``:

- ``x``: horizontal axle position (m), positive forward;
- ``theta``: tilt of the body from vertical (rad), positive leaning forward;
- ``phi``: absolute wheel angle (rad), positive rolling forward (``x = r phi`` without slip);
- ``omega``: absolute RW speed (rad/s), same sense as ``theta`` (Eq. 11: ``omega_dot = T_R / I_R``).

The no-slip model uses the same layout and keeps ``phi = x / r``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "N_STATES",
    "X",
    "THETA",
    "PHI",
    "X_DOT",
    "THETA_DOT",
    "PHI_DOT",
    "OMEGA",
    "initial_state",
]

STATE_NAMES: tuple[str, ...] = ("x", "theta", "phi", "x_dot", "theta_dot", "phi_dot", "omega")
STATE_UNITS: tuple[str, ...] = ("m", "rad", "rad", "m/s", "rad/s", "rad/s", "rad/s")
N_STATES = len(STATE_NAMES)
X, THETA, PHI, X_DOT, THETA_DOT, PHI_DOT, OMEGA = range(N_STATES)


def initial_state(tilt_deg: float = 10.0) -> np.ndarray:
    """At rest with the given tilt (Sec. 3: 'starting at rest with an initial tilt angle of 10 deg')."""
    z = np.zeros(N_STATES)
    z[THETA] = np.deg2rad(tilt_deg)
    return z
