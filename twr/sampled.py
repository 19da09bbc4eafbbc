"""The real-time loop of Sec. 5: 50 Hz sampled control with a sensor model, compiled.

One control period ``k`` (zero-order hold, period ``dt``)::

    y_m[k]  = y_true[k - d] + e[k]                 (twr.sensors: delay line + errors)
    u[k]    = G [y_m[k]; xi[k]]                    (linear controller, twr.reduced_rw)
    xi[k+1] = xi[k] + dt y_m[k, omega]             (integral of the measured RW speed)
    z[k+1]  = F(z[k], u[k])                        (plant, RK4, currents held)

The delay line and the integrator are carried in the state of a CasADi
``mapaccum``; the errors ``e`` are a pre-drawn seeded input sequence.  The
whole loop runs as compiled code (:mod:`twr.codegen`), so a 10-minute run
(30,000 periods) takes well under a second once compiled.  After a fall
(``|theta| > fall_angle``) the state is frozen, as in :mod:`twr.simulate`.

The plant is :func:`twr.voltage_motor.limited_state_derivative`, which is
:func:`twr.dynamics.state_derivative` when no voltage-limited drive is given.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from twr.codegen import compiled
from twr.dynamics import contact_forces, relative_velocity
from twr.motor import motor_torques
from twr.params import PlantParams
from twr.sensors import MEASURED, N_MEASURED, SensorModel
from twr.simulate import SimConfig, SimResult
from twr.state import N_STATES, OMEGA, THETA
from twr.surfaces import Surface
from twr.voltage_motor import VoltageLimitedDrive, limited_currents, limited_state_derivative

__all__ = ["LoopConfig", "SampledRun", "LoopModes", "simulate_sampled", "closed_loop_step", "loop_modes"]

_CHUNK = 500


def LoopConfig(duration_s: float = 600.0, control_rate_hz: float = 50.0, substeps: int = 8,  # noqa: N802
               fall_angle_deg: float = 45.0, compile: bool = True) -> SimConfig:
    """Settings of one real-time run: a :class:`~twr.simulate.SimConfig` with the robot's defaults.

    ``control_rate_hz = 50``: Sec. 5, "using a sample rate of 50Hz".  RK4 with
    ``substeps`` steps per period (2.5 ms at 8; the fastest plant modes, the
    gear-friction time constants ``I_W / b`` and ``I_R / b``, are 64 and 71 ms).
    """
    return SimConfig(duration_s=duration_s, control_rate_hz=control_rate_hz, integrator="rk4", substeps=substeps,
                     fall_angle_deg=fall_angle_deg, compile=compile)


@dataclass(frozen=True)
class SampledRun:
    """A run of the real-time loop: the plant result plus what the controller saw."""

    result: SimResult
    measured: np.ndarray  # (n, 4): y_m[k], [theta, theta_dot, omega, phi_dot]
    errors: np.ndarray  # (n, 4): e[k]
    xi: np.ndarray  # (n,): integrator state
    u_demanded: np.ndarray  # (n, 2): before any limit
    seed: int
    sensor: SensorModel
    wall_s: float
    meta: dict[str, Any] = field(default_factory=dict)


def _plant_integrator(p: PlantParams, surface: Surface, drive: VoltageLimitedDrive | None, cfg: SimConfig) -> ca.Function:
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 2)
    dae = {"x": z, "u": u, "ode": limited_state_derivative(p, surface, z, u, drive)}
    opts = {"number_of_finite_elements": cfg.substeps, "simplify": True, "expand": True}
    F = ca.integrator("rig_rk4", "rk", dae, 0.0, cfg.dt, opts)
    zm, um = ca.MX.sym("z", N_STATES), ca.MX.sym("u", 2)
    return ca.Function("plant_step", [zm, um], [F(x0=zm, u=um)["xf"]]).expand()


def closed_loop_step(p: PlantParams, surface: Surface, delays: tuple[int, ...], drive: VoltageLimitedDrive | None,
                     cfg: SimConfig) -> ca.Function:
    """One period ``(X, e, G) -> (X_next, [y_m; u])`` with ``X = [z; delay line; xi]``."""
    step = _plant_integrator(p, surface, drive, cfg)
    D = max(delays)
    X = ca.SX.sym("X", N_STATES + N_MEASURED * D + 1)
    e = ca.SX.sym("e", N_MEASURED)
    G = ca.SX.sym("G", 2, N_MEASURED + 1)
    z = X[:N_STATES]
    buf = X[N_STATES:N_STATES + N_MEASURED * D]  # [y[k-1]; y[k-2]; ...; y[k-D]]
    xi = X[-1]
    y_true = ca.vertcat(*[z[i] for i in MEASURED])
    y_m = []
    for j, d in enumerate(delays):
        y_m.append((y_true[j] if d == 0 else buf[N_MEASURED * (d - 1) + j]) + e[j])
    y_m = ca.vertcat(*y_m)
    u = ca.mtimes(G, ca.vertcat(y_m, xi))
    fallen = ca.fabs(z[THETA]) > math.radians(cfg.fall_angle_deg)
    z_next = ca.if_else(fallen, z, step(z, u))
    parts = [z_next]
    if D > 0:
        parts += [y_true, buf[: N_MEASURED * (D - 1)]]
    parts.append(xi + cfg.dt * y_m[MEASURED.index(OMEGA)])
    return ca.Function("rt_step", [X, e, G], [ca.vertcat(*parts), ca.vertcat(y_m, u)])


@lru_cache(maxsize=32)
def _chunk(p: PlantParams, surface: Surface, delays: tuple[int, ...], drive: VoltageLimitedDrive | None, cfg: SimConfig) -> ca.Function:
    one = closed_loop_step(p, surface, delays, drive, cfg)
    return compiled(one.mapaccum("rt_chunk", _CHUNK, 1), enabled=cfg.compile)


def simulate_sampled(
    p: PlantParams,
    surface: Surface,
    gain: np.ndarray,
    z0: np.ndarray,
    sensor: SensorModel,
    seed: int,
    cfg: SimConfig | None = None,
    *,
    drive: VoltageLimitedDrive | None = None,
    name: str = "controller",
    meta: dict[str, Any] | None = None,
) -> SampledRun:
    """Run the 50 Hz loop with gain ``G`` (``2 x 5`` on ``[theta, theta_dot, omega, phi_dot, int omega]``).

    Parameters
    ----------
    p, surface
        The true plant (e.g. with ``com_offset``) and contact model (``rig``, ``no_slip``, ...).
    gain
        From :attr:`twr.reduced_rw.RigDesign.gain`.
    z0
        Initial plant state.
    sensor, seed
        Sensor model and the seed of its error sequence (recorded in the result).
    cfg
        Duration, rate, integrator substeps, fall angle (default :func:`LoopConfig`).
    drive
        Optional voltage-limited drive (:mod:`twr.voltage_motor`).
    """
    cfg = cfg or LoopConfig()
    G = np.asarray(gain, dtype=float).reshape(2, N_MEASURED + 1)
    z0 = np.asarray(z0, dtype=float).reshape(N_STATES)
    n = cfg.n_steps
    e_all = sensor.errors(n + 1, cfg.dt, seed)
    chunk = _chunk(p, surface, sensor.delay_steps, drive, cfg)
    D = sensor.max_delay
    y0 = z0[list(MEASURED)]
    X = np.concatenate([z0, np.tile(y0, D), [0.0]])
    t0 = time.perf_counter()
    states, outs = [X[None, :]], []
    done = 0
    fall = math.radians(cfg.fall_angle_deg)
    while done < n:
        e = np.zeros((N_MEASURED, _CHUNK))
        take = min(_CHUNK, n - done)
        e[:, :take] = e_all[done:done + take].T
        Xs, Os = chunk(X, e, G)
        Xs, Os = np.asarray(Xs).T[:take], np.asarray(Os).T[:take]
        states.append(Xs)
        outs.append(Os)
        done += take
        X = Xs[-1]
        if abs(X[THETA]) > fall:
            break
    wall = time.perf_counter() - t0
    Xs = np.concatenate(states)  # X[0..m]
    O = np.concatenate(outs)  # outputs of periods 0..m-1
    zs = Xs[:, :N_STATES]
    fallen = np.flatnonzero(np.abs(zs[:, THETA]) > fall)
    fell = fallen.size > 0
    m = int(fallen[0]) + 1 if fell else zs.shape[0]
    zs, Xs = zs[:m], Xs[:m]
    # Outputs at the last sample (no period follows it): repeat the last period's.
    O = np.vstack([O, O[-1:]])[:m]
    y_m, u_dem = O[:, :N_MEASURED], O[:, N_MEASURED:]
    if not np.all(np.isfinite(zs)):
        raise FloatingPointError(f"non-finite state in the real-time loop ({name} on {surface.name})")
    t = np.arange(m) * cfg.dt
    zT = zs.T
    u_d, u_r = limited_currents(p, drive, zT, u_dem.T)
    T_M, T_R = motor_torques(p, zT, u_d, u_r)
    _, N, mu = contact_forces(p, surface, zT, T_M, T_R)
    record = dict(meta or {})
    record.update(seed=seed, sensor=sensor.record(), drive=None if drive is None else drive.record(),
                  gain=G.tolist(), loop="twr.sampled (50 Hz ZOH, compiled mapaccum)", wall_s=wall)
    result = SimResult(
        t=t, z=zs, u=np.column_stack([u_d, u_r]), T_M=np.asarray(T_M, float), T_R=np.asarray(T_R, float),
        v_r=np.asarray(relative_velocity(p, zT), float), mu=np.asarray(mu, float), normal_force=np.asarray(N, float),
        fell=bool(fell), t_fall=float(t[-1]) if fell else None, controller=name, surface=surface.name,
        config=cfg, meta=record,
    )
    return SampledRun(result=result, measured=y_m, errors=e_all[:m], xi=Xs[:, -1], u_demanded=u_dem,
                      seed=seed, sensor=sensor, wall_s=wall, meta=record)


@dataclass(frozen=True)
class LoopModes:
    """Eigenvalues of the linearised 50 Hz loop and its least-damped oscillation."""

    eigenvalues: np.ndarray
    spectral_radius: float  # over the modes that are not neutral (|lambda - 1| > 1e-9)
    period_s: float | None  # of the least-damped oscillatory mode
    damping: float | None  # its damping ratio (negative: growing)
    dt: float = 0.02  # control period of the eigenvalues (s)

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def oscillatory_modes(self) -> list[tuple[float, float]]:
        """Every complex pair of the moving modes as ``(period_s, damping)``, sorted by period (shortest first).

        The least-damped pair (``period_s``) can switch between mode families (the fast delay mode and the
        slow tilt/RW mode) from one loop to the next; comparing the same family needs all of them.
        """
        ev = self.eigenvalues[(np.abs(self.eigenvalues - 1.0) > 1e-9) & (self.eigenvalues.imag > 1e-9)]
        s = np.log(ev) / self.dt
        return sorted((float(2 * np.pi / abs(x.imag)), float(-x.real / abs(x))) for x in s)


def loop_modes(p: PlantParams, surface: Surface, gain: np.ndarray, delays: tuple[int, ...], cfg: SimConfig | None = None,
               drive: VoltageLimitedDrive | None = None) -> LoopModes:
    """Linearise the very step function the simulator runs (:func:`closed_loop_step`) at rest, upright.

    Neutral modes (axle position, wheel angle, an unused integrator: eigenvalue
    exactly 1) are excluded from the spectral radius.  For each complex pair
    the continuous equivalent ``s = log(lambda) / dt`` gives the period
    ``2 pi / |Im s|`` and the damping ratio ``-Re s / |s|``; the reported pair
    is the one with the smallest damping ratio (the mode that rings).  Pass
    the nominal plant (``com_offset = 0``): upright at rest is then an
    equilibrium.
    """
    cfg = cfg or LoopConfig()
    step = closed_loop_step(p, surface, tuple(delays), drive, cfg)
    n = step.size1_in(0)
    X = ca.SX.sym("X", n)
    J = ca.Function("J", [X], [ca.jacobian(step(X, np.zeros(N_MEASURED), np.asarray(gain, float))[0], X)])
    ev = np.linalg.eigvals(np.asarray(J(np.zeros(n)), float))
    moving = ev[np.abs(ev - 1.0) > 1e-9]
    rho = float(np.max(np.abs(moving))) if moving.size else 0.0
    osc = moving[np.abs(moving.imag) > 1e-9]
    if osc.size == 0:
        return LoopModes(ev, rho, None, None, cfg.dt)
    s_all = np.log(osc) / cfg.dt
    s = s_all[np.argmin(-s_all.real / np.abs(s_all))]
    return LoopModes(ev, rho, float(2 * np.pi / abs(s.imag)), float(-s.real / abs(s)), cfg.dt)
