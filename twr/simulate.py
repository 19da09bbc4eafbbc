"""Closed-loop simulation with a sampled controller, saturation and fall detection.

The plant is integrated by CasADi over each control period with the demanded
currents held (zero-order hold).  Two integrators are offered:

- ``"rk4"`` (default): CasADi's fixed-step ``rk`` integrator with ``substeps``
  classical Runge-Kutta steps per control period.  For a
  :class:`~twr.controller.LinearStateFeedback`, the whole closed loop runs in
  compiled code (:mod:`twr.codegen`), which makes a 10 s run take milliseconds.
- ``"cvodes"``: SUNDIALS CVODES (BDF, adaptive) with tolerances ``rtol``/``atol``,
  the reference against which ``rk4`` is checked (``tests/test_simulate.py``).

A run stops when ``|theta|`` exceeds ``fall_angle_deg``; it is reported as a
fall with its time, never as NaN.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any, Literal

import casadi as ca
import numpy as np

from twr.codegen import compiled
from twr.controller import Controller, LinearStateFeedback
from twr.dynamics import contact_forces, relative_velocity, state_derivative
from twr.motor import motor_torques, saturate
from twr.params import PlantParams
from twr.state import N_STATES, THETA
from twr.surfaces import Surface

__all__ = ["SimConfig", "SimResult", "simulate", "plant_step", "open_loop"]

log = logging.getLogger(__name__)

IntegratorName = Literal["rk4", "cvodes"]

_CHUNK = 250  # control periods per compiled closed-loop call


@dataclass(frozen=True)
class SimConfig:
    """Settings of one closed-loop run.

    Parameters
    ----------
    duration_s
        Simulated time.
    control_rate_hz
        Controller sample rate (zero-order hold).  The paper study uses
        1 kHz: Fig. 7 resolves torque within the first 0.02 s, so the paper's
        Simulink model ran far faster than the robot's 50 Hz, and at 1 kHz the
        response is within plotting accuracy of continuous-time control.
    integrator
        ``"rk4"`` or ``"cvodes"``.
    substeps
        RK4 steps per control period (``rk4`` only).
    rtol, atol
        CVODES tolerances (``cvodes`` only).
    fall_angle_deg
        ``|theta|`` beyond which the robot has fallen; the run stops there.
    compile
        Compile the closed loop to native code (``rk4`` with linear feedback).
    """

    duration_s: float = 10.0
    control_rate_hz: float = 1000.0
    integrator: IntegratorName = "rk4"
    substeps: int = 4
    rtol: float = 1e-10
    atol: float = 1e-12
    fall_angle_deg: float = 45.0
    compile: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"SimConfig.duration_s must be > 0, got {self.duration_s!r}")
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise ValueError(f"SimConfig.control_rate_hz must be > 0, got {self.control_rate_hz!r}")
        if self.integrator not in ("rk4", "cvodes"):
            raise ValueError(f"SimConfig.integrator must be 'rk4' or 'cvodes', got {self.integrator!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"SimConfig.substeps must be an integer >= 1, got {self.substeps!r}")
        if not (0 < self.fall_angle_deg < 90):
            raise ValueError(f"SimConfig.fall_angle_deg must be in (0, 90), got {self.fall_angle_deg!r}")

    @property
    def dt(self) -> float:
        """Control period in s."""
        return 1.0 / self.control_rate_hz

    @property
    def n_steps(self) -> int:
        """Number of control periods in the run."""
        return int(round(self.duration_s * self.control_rate_hz))

    def integrator_record(self) -> dict[str, Any]:
        """What was used to integrate, for result metadata."""
        if self.integrator == "rk4":
            return {"method": "casadi rk (classical RK4, fixed step)", "step_s": self.dt / self.substeps, "substeps": self.substeps}
        return {"method": "casadi cvodes (BDF, adaptive)", "rtol": self.rtol, "atol": self.atol}


@dataclass(frozen=True)
class SimResult:
    """Time series and outcome of one run (plain arrays; see :meth:`to_dict`).

    Arrays have one row per sample ``t_k = k dt`` up to the end of the run or
    the fall.  ``u`` are the saturated demanded currents applied on
    ``[t_k, t_k+1)`` (the last sample starts no interval and repeats the last
    applied input); torques, slip velocity and traction are evaluated at ``t_k``.
    The controller is called exactly once per control period.
    """

    t: np.ndarray
    z: np.ndarray
    u: np.ndarray
    T_M: np.ndarray
    T_R: np.ndarray
    v_r: np.ndarray
    mu: np.ndarray
    normal_force: np.ndarray
    fell: bool
    t_fall: float | None
    controller: str
    surface: str
    config: SimConfig
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def theta_deg(self) -> np.ndarray:
        """Tilt in degrees."""
        return np.rad2deg(self.z[:, THETA])

    def series(self) -> dict[str, np.ndarray]:
        """Named time series (for NPZ/CSV export)."""
        from twr.state import STATE_NAMES

        out = {"t": self.t}
        out.update({name: self.z[:, i] for i, name in enumerate(STATE_NAMES)})
        out.update(
            u_drive=self.u[:, 0], u_rw=self.u[:, 1], T_M=self.T_M, T_R=self.T_R,
            v_r=self.v_r, mu=self.mu, normal_force=self.normal_force,
        )
        return out

    def save_npz(self, path: str) -> None:
        """Write the time series and a JSON metadata block to ``path`` (``.npz``)."""
        import json

        meta = dict(self.meta, controller=self.controller, surface=self.surface, fell=self.fell,
                    t_fall=self.t_fall, sim_config=asdict(self.config), integrator=self.config.integrator_record())
        np.savez_compressed(path, metadata=np.array(json.dumps(meta, default=str)), **self.series())


def _integrator(p: PlantParams, surface: Surface, cfg: SimConfig) -> ca.Function:
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 2)
    dae = {"x": z, "u": u, "ode": state_derivative(p, surface, z, u)}
    if cfg.integrator == "rk4":
        opts = {"number_of_finite_elements": cfg.substeps, "simplify": True, "expand": True}
        return ca.integrator("plant_rk4", "rk", dae, 0.0, cfg.dt, opts)
    opts = {"reltol": cfg.rtol, "abstol": cfg.atol, "max_num_steps": 100000}
    return ca.integrator("plant_cvodes", "cvodes", dae, 0.0, cfg.dt, opts)


@lru_cache(maxsize=64)
def plant_step(p: PlantParams, surface: Surface, cfg: SimConfig) -> ca.Function:
    """``z_next = F(z, u)``: the plant over one control period with ``u`` held."""
    F = _integrator(p, surface, cfg)
    z = ca.MX.sym("z", N_STATES)
    u = ca.MX.sym("u", 2)
    step = ca.Function("plant_step", [z, u], [F(x0=z, u=u)["xf"]], ["z", "u"], ["z_next"])
    return step.expand() if cfg.integrator == "rk4" else step


def open_loop(p: PlantParams, surface: Surface, z0: np.ndarray, u: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """States at every sample of ``cfg`` with the demanded currents ``u`` held throughout (no controller, no fall stop)."""
    step = plant_step(p, surface, cfg)
    zs = [np.asarray(z0, dtype=float).reshape(N_STATES)]
    for _ in range(cfg.n_steps):
        zs.append(np.asarray(step(zs[-1], u)).ravel())
    return np.array(zs)


@lru_cache(maxsize=64)
def _closed_loop_chunk(p: PlantParams, surface: Surface, cfg: SimConfig) -> ca.Function:
    """``_CHUNK`` closed-loop periods of ``u = G z`` with a frozen state after a fall."""
    step = plant_step(p, surface, cfg)
    z = ca.SX.sym("z", N_STATES)
    G = ca.SX.sym("G", 2, N_STATES)
    fallen = ca.fabs(z[THETA]) > math.radians(cfg.fall_angle_deg)
    z_next = ca.if_else(fallen, z, step(z, ca.mtimes(G, z)))
    one = ca.Function("cl_step", [z, G], [z_next])
    chunk = one.mapaccum("closed_loop_chunk", _CHUNK)
    return compiled(chunk, enabled=cfg.compile)


def _run_linear(p: PlantParams, surface: Surface, cfg: SimConfig, gain: np.ndarray, z0: np.ndarray) -> np.ndarray:
    chunk = _closed_loop_chunk(p, surface, cfg)
    n = cfg.n_steps
    fall = math.radians(cfg.fall_angle_deg)
    out = [z0[None, :]]
    z = z0
    done = 0
    while done < n:
        block = np.asarray(chunk(z, gain)).T  # (_CHUNK, 7): states after each period
        take = min(_CHUNK, n - done)
        block = block[:take]
        out.append(block)
        done += take
        z = block[-1]
        if abs(z[THETA]) > fall:
            break
    return np.concatenate(out, axis=0)


def _run_loop(p: PlantParams, surface: Surface, cfg: SimConfig, controller: Controller, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States and the demanded currents the controller returned, one call per sample."""
    step = plant_step(p, surface, cfg)
    fall = math.radians(cfg.fall_angle_deg)
    zs, us = [z0], []
    z = z0
    for k in range(cfg.n_steps):
        if abs(z[THETA]) > fall:
            break
        u = np.asarray(controller(k * cfg.dt, z), dtype=float).reshape(2)
        if not np.all(np.isfinite(u)):
            raise FloatingPointError(f"controller {controller.name!r} returned non-finite currents {u} at t={k * cfg.dt:.3f} s")
        z = np.asarray(step(z, u)).ravel()
        zs.append(z)
        us.append(u)
    return np.array(zs), np.array(us).reshape(-1, 2)


def simulate(
    p: PlantParams,
    surface: Surface,
    controller: Controller,
    z0: np.ndarray,
    cfg: SimConfig = SimConfig(),
    *,
    meta: dict[str, Any] | None = None,
) -> SimResult:
    """Run the closed loop from ``z0`` and return the sampled trajectory.

    Parameters
    ----------
    p, surface
        The plant and the ground.
    controller
        The sampled controller; its ``reset`` is called first.
    z0
        Initial plant state (see :func:`twr.state.initial_state`).
    cfg
        Duration, sample rate, integrator, fall threshold.
    meta
        Extra metadata stored with the result.
    """
    z0 = np.asarray(z0, dtype=float).reshape(N_STATES)
    controller.reset()
    if isinstance(controller, LinearStateFeedback) and cfg.integrator == "rk4":
        zs = _run_linear(p, surface, cfg, controller.gain, z0)
        u_dem = zs[:-1] @ controller.gain.T
    else:
        zs, u_dem = _run_loop(p, surface, cfg, controller, z0)
    u_dem = np.vstack([u_dem, np.zeros((1, 2))])
    fall = math.radians(cfg.fall_angle_deg)
    fallen = np.flatnonzero(np.abs(zs[:, THETA]) > fall)
    fell = fallen.size > 0
    if fell:
        zs = zs[: fallen[0] + 1]
        u_dem = u_dem[: fallen[0] + 1]
    if len(u_dem) > 1:  # the last sample starts no interval: it shows the last applied input again
        u_dem[-1] = u_dem[-2]
    if not np.all(np.isfinite(zs)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(zs), axis=1))[0])
        raise FloatingPointError(f"integration produced non-finite states at t={bad * cfg.dt:.4f} s ({controller.name} on {surface.name})")
    t = np.arange(zs.shape[0]) * cfg.dt
    u_d, u_r = saturate(p, u_dem[:, 0], u_dem[:, 1])
    zT = zs.T
    T_M, T_R = motor_torques(p, zT, u_d, u_r)
    F, N, mu = contact_forces(p, surface, zT, T_M, T_R)
    return SimResult(
        t=t, z=zs, u=np.column_stack([u_d, u_r]), T_M=np.asarray(T_M), T_R=np.asarray(T_R),
        v_r=np.asarray(relative_velocity(p, zT)), mu=np.asarray(mu), normal_force=np.asarray(N),
        fell=bool(fell), t_fall=float(t[-1]) if fell else None,
        controller=controller.name, surface=surface.name, config=cfg, meta=dict(meta or {}),
    )
