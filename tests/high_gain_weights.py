"""High-gain LQR weights of ``motor_side`` that leave the model's validity: inputs of the validity and contact tests.

These are the weights ``nox -s tune`` stored before its search kept the loops physically valid (commit 2906690's
``twr/data/tuned_weights.json``, tuned on the box ``log10 w in [-3, 4]`` with no validity term).  From 10 deg on
no-slip ground the baseline loop slides at about 8 ms and lifts its wheels off at about 14 ms (N down to -302 N on
the two-sided model), and the RW loop spins its wheels past ``motor_side``'s 2 rad/s no-load speed on ice: the
tests need runs that do that, whatever the tuning now stores.
"""

from __future__ import annotations

from twr.lqr import LQRWeights

__all__ = ["HIGH_GAIN"]

HIGH_GAIN: dict[str, LQRWeights] = {
    "baseline": LQRWeights(q=(0.001020605086791162, 0.0055841005609154806, 9985.475286057479, 0.2632926300423451),
                           r=(1.0,)),
    "reaction_wheel": LQRWeights(q=(0.0012936643115587247, 9249.282051857625, 1.0134059594778895,
                                    0.0026658449542770494, 0.0022420844650572523), r=(1.0, 0.0014625004864968916)),
}
"""``motor_side``'s high-gain weights by controller."""
