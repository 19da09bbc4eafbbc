"""``nox -s bench``: speed figures of the plant library and the paper session.

Prints, from one process (compare ratios, the machines are noisy):

- the wall time of one closed-loop run (10 s simulated, LQR, slip model, ice,
  1 kHz) in compiled code, its real-time factor, and the same run in the CasADi
  virtual machine and through the generic Python loop, for comparison;
- the wall time of a 10-minute Section 5 run (30,000 periods at 50 Hz, rig,
  sensor model, augmented RW controller);
- the wall time of the whole ``reproduce_paper`` session (in a subprocess).

Targets: at most 50 ms per 10 s run and under 2 minutes for the session
(issue 2); seconds, not minutes, for a 10-minute Section 5 run (issue 5).
The NMPC solve times are measured by ``study.bench_mpc`` (run by ``nox -s bench`` too).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface


class _Loop:
    """Wraps a linear controller so the simulator takes its generic Python loop."""

    def __init__(self, inner):
        self.inner, self.name = inner, inner.name

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, t, z):
        return self.inner(t, z)


def _time_runs(p, surface, ctrl, cfg, repeats: int) -> list[float]:
    simulate(p, surface, ctrl, initial_state(10.0), cfg)  # warm-up: compile / load
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(p, surface, ctrl, initial_state(10.0), cfg)
        times.append(time.perf_counter() - t0)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--skip-session", action="store_true", help="do not time the reproduce_paper session")
    args = ap.parse_args(argv)

    p = resolve("geared")
    surface = get_surface("ice")
    ctrl = design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).feedback()
    cfg = SimConfig(duration_s=10.0, control_rate_hz=1000.0)
    fast = _time_runs(p, surface, ctrl, cfg, args.repeats)
    vm = _time_runs(p, surface, ctrl, SimConfig(duration_s=10.0, control_rate_hz=1000.0, compile=False), max(3, args.repeats // 4))
    loop = _time_runs(p, surface, _Loop(ctrl), cfg, 2)
    med = statistics.median(fast)
    print("closed-loop run: 10 s simulated, RW LQR, slip model (ice), 1 kHz, RK4 x4 per sample, geared")
    print(f"  compiled      median {1e3 * med:7.1f} ms  min {1e3 * min(fast):7.1f} ms  ({10.0 / med:6.0f} x real time; target <= 50 ms)")
    print(f"  CasADi VM     median {1e3 * statistics.median(vm):7.1f} ms  (x{statistics.median(vm) / med:.1f} of compiled)")
    print(f"  Python loop   median {1e3 * statistics.median(loop):7.1f} ms  (x{statistics.median(loop) / med:.1f} of compiled)")
    from study.section5 import benchmark as section5_benchmark

    s5 = section5_benchmark(repeats=3)
    print(f"Section 5: 10-minute run ({s5['control_periods']} periods at 50 Hz, rig, sensors, augmented RW): "
          f"best {s5['best_wall_s']:.3f} s, first call in this process {s5['first_call_s']:.2f} s (may hit the compile cache)")
    if not args.skip_session:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "study.reproduce_paper", "--out", out], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
        print(f"reproduce_paper session (full, warm cache): {wall:6.1f} s  (target < 120 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
