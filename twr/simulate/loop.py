"""The closed loop itself: :func:`simulate`, its compiled loop for linear controllers and its Python loop."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from twr import contact as hybrid
from twr.codegen import compiled
from twr.contact import N_CONTACT_STATES, Contact, ContactSeries
from twr.controller import Controller, LinearController, LinearStateFeedback
from twr.disturbance import Push, check_pushes, period_forces
from twr.motor import motor_torques
from twr.params import PlantParams
from twr.rig.sensors import SensorModel
from twr.rig.voltage_motor import VoltageLimitedDrive, limited_currents
from twr.simulate.result import ControllerError, Loads, SimConfig, SimResult
from twr.simulate.step import (
    CHUNK,
    buffered,
    closed_loop_chunk,
    contact_loop_chunk,
    contact_parameter_vector,
    linear_matrices,
    parameter_vector,
    plant_step,
    step_config,
)
from twr.state import N_STATES, THETA
from twr.surfaces import Surface
from twr.validity import ValidityLimits

__all__ = ["simulate", "DEFAULT_CONFIG"]

DEFAULT_CONFIG = SimConfig()
"""10 s at 1 kHz, RK4 with 4 steps per period, fall at 45 deg."""

@dataclass
class _Trace:
    """What a loop returns: states at samples 0..M, and per applied period the measurement and the demand."""

    z: np.ndarray  # (M + 1, 7)
    y: np.ndarray  # (M', 7): measurement of each period that ran (M' >= M; the compiled loop runs on after a fall)
    u: np.ndarray  # (M', 2)
    info: list[Mapping[str, Any]]
    xc: np.ndarray | None = None  # controller state after each period (compiled LinearController only)
    contact: tuple[np.ndarray, np.ndarray] | None = None  # (h, h_dot) (M + 1, 2) and the carried mode (M + 1,)


def _run_compiled(p: PlantParams, surface: Surface, cfg: SimConfig, controller: LinearStateFeedback | LinearController,
                  z0: np.ndarray, delays: tuple[int, ...] | None, errors: np.ndarray | None, forces: np.ndarray | None,
                  drive: VoltageLimitedDrive | None) -> _Trace:
    n_xc, mats = linear_matrices(controller)
    chunk = closed_loop_chunk(p, surface, cfg, delays=delays, n_xc=n_xc, push=forces is not None, drive=drive)
    par = parameter_vector(p, surface, drive)
    n = cfg.n_steps
    fall = math.radians(cfg.fall_angle_deg)
    buf = [] if delays is None else [np.full(d, z0[j]) for j, d in enumerate(delays) if d]
    x0c = controller.x0 if n_xc else np.zeros(0)
    X = np.concatenate([z0, *buf, x0c])
    call = buffered(chunk)
    arg_X, *per_period = call.args[:1 + (errors is not None) + (forces is not None)]
    for a, m in zip(call.args[1 + len(per_period):], [*mats, par], strict=True):
        a[...] = np.asarray(m, float).reshape(a.shape)
    res_X, res_O = call.res
    Xs = np.empty((n + 1, X.size))  # written chunk by chunk (no per-chunk copies to concatenate)
    O = np.empty((n, res_O.shape[0]))
    Xs[0] = X
    seqs = ([errors.T] if errors is not None else []) + ([forces[None, :]] if forces is not None else [])
    done = 0
    while done < n:
        take = min(CHUNK, n - done)
        arg_X[:, 0] = Xs[done]
        for a, seq in zip(per_period, seqs, strict=True):
            a[:, take:] = 0.0
            a[:, :take] = seq[:, done:done + take]
        call()
        Xs[done + 1:done + 1 + take] = res_X.T[:take]
        O[done:done + take] = res_O.T[:take]
        done += take
        if abs(Xs[done, THETA]) > fall:
            break
    Xs, O = Xs[:done + 1], O[:done]
    if delays is None:
        # The controller saw the state.  The demand is recorded as G z (+ C x_c) in NumPy from the recorded states,
        # as the paper study always recorded it: it equals the compiled loop's own value O to rounding (an ulp),
        # and keeps the paper's metrics byte for byte.
        y = Xs[:-1, :N_STATES]
        u = y @ mats[0].T
        if n_xc:
            u = u + Xs[:-1, N_STATES:] @ mats[3].T
    else:
        y, u = O[:, :N_STATES], O[:, N_STATES:]
    return _Trace(z=Xs[:, :N_STATES], y=y, u=u, info=[], xc=Xs[:, N_STATES + sum(delays or ()):] if n_xc else None)


def _check_output(controller: Controller, out: Any, t: float) -> np.ndarray:
    name = getattr(controller, "name", type(controller).__name__)
    try:
        arr = np.asarray(out)
    except Exception as exc:  # noqa: BLE001 - anything that is not an array is the controller's error
        raise ControllerError(f"controller {name!r} returned {type(out).__name__} at t={t:.4f} s: {exc}") from None
    if np.iscomplexobj(arr):
        raise ControllerError(f"controller {name!r} returned complex currents {arr} at t={t:.4f} s")
    if arr.shape != (2,):
        raise ControllerError(f"controller {name!r} returned shape {arr.shape} at t={t:.4f} s; expected (2,) "
                              "[u_drive, u_rw]")
    try:
        u = arr.astype(float)
    except (TypeError, ValueError):
        raise ControllerError(f"controller {name!r} returned non-numeric currents {arr!r} at t={t:.4f} s") from None
    if not np.all(np.isfinite(u)):
        raise FloatingPointError(f"controller {name!r} returned non-finite currents {u} at t={t:.4f} s")
    return u


class _TwoSidedPlant:
    """The paper's plant over period ``k``: :func:`plant_step` with the currents (and push) held."""

    def __init__(self, step: ca.Function, forces: np.ndarray | None) -> None:
        self.step, self.forces = step, forces

    def __call__(self, k: int, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = self.step(z, u, self.forces[k]) if self.forces is not None else self.step(z, u)
        return np.asarray(out).ravel()

    def trace(self) -> None:
        return None


@lru_cache(maxsize=32)
def _contact_period(p: PlantParams, surface: Surface, contact: Contact, cfg: SimConfig,
                    drive: VoltageLimitedDrive | None, push: bool) -> ca.Function:
    fn = hybrid.period_function(p, surface, contact, cfg.dt, cfg.substeps, drive, push)
    return compiled(fn, enabled=cfg.compile)


def _run_compiled_contact(p: PlantParams, surface: Surface, cfg: SimConfig, controller: LinearStateFeedback,
                          z0: np.ndarray, drive: VoltageLimitedDrive | None, contact: Contact) -> _Trace:
    """The contact loop in compiled code for a static gain on the exact state (no sensor, no push).

    The same period function and feedback as :func:`_run_python` with ``contact``: only where ``G z`` is
    evaluated differs (compiled against NumPy), so the two agree to rounding (``tests/test_contact.py``).
    """
    call = buffered(contact_loop_chunk(p, surface, contact, cfg, drive))
    arg_X, arg_G, arg_par = call.args
    arg_G[...] = np.asarray(controller.gain, float)
    arg_par[:, 0] = contact_parameter_vector(p, surface, drive)
    (res_X,) = call.res
    q0 = np.concatenate([z0, [0.0, 0.0]])
    n = cfg.n_steps
    fall = math.radians(cfg.fall_angle_deg)
    Xs = np.empty((n + 1, N_CONTACT_STATES + 1))
    Xs[0] = np.concatenate([q0, [hybrid.initial_mode(p, surface, q0)]])
    done = 0
    while done < n:
        take = min(CHUNK, n - done)
        arg_X[:, 0] = Xs[done]
        call()
        Xs[done + 1:done + 1 + take] = res_X.T[:take]
        done += take
        if abs(Xs[done, THETA]) > fall:
            break
    Xs = Xs[:done + 1]
    y = Xs[:-1, :N_STATES]
    return _Trace(z=Xs[:, :N_STATES].copy(), y=y, u=y @ np.asarray(controller.gain, float).T, info=[],
                  contact=(Xs[:, N_STATES:N_CONTACT_STATES].copy(), Xs[:, N_CONTACT_STATES].copy()))


class _ContactPlant:
    """The unilateral-contact plant over period ``k``: it keeps ``h``, ``h_dot`` and the mode between periods.

    The loop sees the 7 states it returns; :meth:`trace` gives what it kept per sample.
    """

    def __init__(self, p: PlantParams, surface: Surface, contact: Contact, cfg: SimConfig,
                 drive: VoltageLimitedDrive | None, z0: np.ndarray, forces: np.ndarray | None) -> None:
        self.call = buffered(_contact_period(p, surface, contact, step_config(cfg), drive, forces is not None))
        self.forces = forces
        q0 = np.concatenate([z0, [0.0, 0.0]])
        self.call.args[0][:, 0] = q0  # the inputs carry (q, mode) from one period to the next
        self.call.args[1][0, 0] = hybrid.initial_mode(p, surface, q0)
        self.qs, self.modes = [q0], [float(self.call.args[1][0, 0])]

    def __call__(self, k: int, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        (q, mode, u_in, *f), (q_next, mode_next) = self.call.args, self.call.res
        u_in[:, 0] = u
        if f:
            f[0][0, 0] = self.forces[k]
        self.call()
        q[...] = q_next
        mode[...] = mode_next
        self.qs.append(q[:, 0].copy())
        self.modes.append(float(mode[0, 0]))
        return q[:N_STATES, 0].copy()

    def trace(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.qs)[:, N_STATES:], np.array(self.modes)


def _run_python(p: PlantParams, surface: Surface, cfg: SimConfig, controller: Controller, z0: np.ndarray,
                delays: tuple[int, ...] | None, errors: np.ndarray | None, forces: np.ndarray | None,
                drive: VoltageLimitedDrive | None, contact: Contact | None = None) -> _Trace:
    """States and what the controller saw and returned, one call per period (the plant two-sided or ``contact``)."""
    if contact is None:
        plant: _TwoSidedPlant | _ContactPlant = _TwoSidedPlant(
            plant_step(p, surface, cfg, drive=drive, push=forces is not None), forces)
    else:
        plant = _ContactPlant(p, surface, contact, cfg, drive, z0, forces)
    fall = math.radians(cfg.fall_angle_deg)
    info_fn = getattr(controller, "info", None)
    info_fn = info_fn if callable(info_fn) else None
    zs, ys, us, infos = [z0.copy()], [], [], []
    z = z0.copy()
    for k in range(cfg.n_steps):
        if delays is None:
            y = z.copy()
        else:
            y = np.array([zs[max(k - d, 0)][j] for j, d in enumerate(delays)]) + errors[k]
        if abs(z[THETA]) > fall:
            break
        t = k * cfg.dt
        try:
            out = controller(t, y.copy())
        except Exception as exc:
            exc.add_note(f"raised by controller {controller.name!r} at t = {t:.4f} s")
            raise
        u = _check_output(controller, out, t)
        if info_fn is not None:
            rec = info_fn()
            if not isinstance(rec, Mapping):
                raise ControllerError(f"controller {controller.name!r}: info() returned {type(rec).__name__}, "
                                      "expected a mapping")
            infos.append(dict(rec))
        z = plant(k, z, u)
        zs.append(z)
        ys.append(y)
        us.append(u)
    return _Trace(z=np.array(zs), y=np.array(ys).reshape(-1, N_STATES), u=np.array(us).reshape(-1, 2), info=infos,
                  contact=plant.trace())


def _collect_info(controller: Controller, records: list[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """One array per key of the first record: numbers (and booleans) as floats, strings as strings."""
    if not records:
        return {}
    out: dict[str, np.ndarray] = {}
    for key, first in records[0].items():
        if not isinstance(key, str):
            raise ControllerError(f"controller {controller.name!r}: info() key {key!r} is not a string")
        if isinstance(first, str):
            out[key] = np.array([str(r.get(key, "")) for r in records])
        elif isinstance(first, (bool, int, float, np.integer, np.floating, np.bool_)):
            vals = [r.get(key, math.nan) for r in records]
            try:
                out[key] = np.array(vals, dtype=float)
            except (TypeError, ValueError):
                raise ControllerError(f"controller {controller.name!r}: info()[{key!r}] mixes numbers and other "
                                      "values") from None
        else:
            raise ControllerError(f"controller {controller.name!r}: info()[{key!r}] is {type(first).__name__}; "
                                  "expected a number, bool or str")
    return out


# --------------------------------------------------------------------------- #
# simulate                                                                     #
# --------------------------------------------------------------------------- #


def _per_sample(per_period: np.ndarray, m: int, empty: np.ndarray) -> np.ndarray:
    """Rows for samples ``0..m-1`` from the periods ``0..m-2``: the last sample repeats the last period."""
    if m == 1:
        return empty
    return np.concatenate([per_period[:m - 1], per_period[m - 2:m - 1]])


def simulate(
    p: PlantParams,
    surface: Surface,
    controller: Controller,
    z0: np.ndarray,
    cfg: SimConfig = DEFAULT_CONFIG,
    *,
    sensor: SensorModel | None = None,
    seed: int | None = None,
    drive: VoltageLimitedDrive | None = None,
    pushes: Sequence[Push] = (),
    meta: dict[str, Any] | None = None,
    contact: Contact | None = None,
    limits: ValidityLimits | None = None,
) -> SimResult:
    """Run the closed loop from ``z0`` and return the sampled trajectory.

    Parameters
    ----------
    p, surface
        The plant and the ground.
    controller
        The sampled controller; its ``reset`` is called first.  It gets a copy
        of the measurement each period and must return two finite real currents.
    z0
        Initial plant state (see :func:`twr.state.initial_state`); not modified.
    cfg
        Duration, sample rate, integrator, fall threshold.
    sensor
        What the controller measures (:class:`twr.rig.sensors.SensorModel`):
        delays and seeded errors.  ``None``: the exact state.
    seed
        Seed of the sensor's error sequence; required if the sensor has random
        errors (noise or drift).  Recorded in ``meta``.
    drive
        Supply-voltage limit of the drive motors (:mod:`twr.rig.voltage_motor`).
    pushes
        Horizontal force pulses on the body (:class:`twr.disturbance.Push`).
    meta
        Extra metadata stored with the result.
    contact
        The unilateral frictional contact of :mod:`twr.contact` (stick, slide,
        flight) instead of the two-sided models; ``None``: the paper's models,
        unchanged.  Needs the ``rk4`` integrator and ground (not the rig).
    limits
        What the result's :attr:`~SimResult.validity` checks against (default
        :class:`~twr.validity.ValidityLimits`; :func:`twr.validity.limits_for` a reading's).

    Raises
    ------
    ValueError
        Bad input (shape or non-finite ``z0``, a random sensor without a seed, a
        push outside the run, a linear controller for another period, a contact
        with ``cvodes`` or on the rig), before any simulation.
    ControllerError, FloatingPointError
        The controller returned a wrong shape, complex or non-numeric values
        (``ControllerError``) or non-finite currents (``FloatingPointError``);
        the message names the controller and the time.
    """
    z0 = np.array(z0, dtype=float, copy=True)
    if z0.shape != (N_STATES,):
        raise ValueError(f"z0 must have shape ({N_STATES},), got {z0.shape}")
    if not np.all(np.isfinite(z0)):
        raise ValueError(f"z0 must be finite, got {z0}")
    if sensor is not None and not isinstance(sensor, SensorModel):
        raise TypeError(f"sensor must be a twr.rig.sensors.SensorModel or None, got {type(sensor).__name__}")
    if drive is not None and not isinstance(drive, VoltageLimitedDrive):
        raise TypeError(f"drive must be a twr.rig.voltage_motor.VoltageLimitedDrive or None, "
                        f"got {type(drive).__name__}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be an integer >= 0 or None, got {seed!r}")
    if sensor is not None and sensor.random and seed is None:
        raise ValueError("the sensor model has random errors (noise or drift): pass seed=... to simulate")
    if contact is not None:
        if not isinstance(contact, Contact):
            raise TypeError(f"contact must be a twr.contact.Contact or None, got {type(contact).__name__}")
        if cfg.integrator != "rk4":
            raise ValueError("the contact model is a fixed-step time-stepping scheme: it needs integrator='rk4'")
        if surface.model == "rig":
            raise ValueError(f"the contact model needs ground under the wheels; {surface.name!r} is the rig")
    limits = ValidityLimits() if limits is None else limits
    if not isinstance(limits, ValidityLimits):
        raise TypeError(f"limits must be a twr.validity.ValidityLimits or None, got {type(limits).__name__}")
    pushes = check_pushes(pushes, cfg.duration_s)
    if isinstance(controller, LinearController) and not math.isclose(controller.dt, cfg.dt, rel_tol=1e-12):
        raise ValueError(f"controller {controller.name!r} is discretised for dt = {controller.dt} s, "
                         f"the loop runs at dt = {cfg.dt} s")
    n = cfg.n_steps
    if n < 1:
        raise ValueError(f"the run has no control period (duration {cfg.duration_s} s at {cfg.control_rate_hz} Hz)")
    delays = sensor.state_delays if sensor is not None else None
    errors = sensor.errors(n + 1, cfg.dt, 0 if seed is None else int(seed)) if sensor is not None else None
    forces = period_forces(pushes, n, cfg.dt) if pushes else None

    controller.reset()
    # exactly these classes: a subclass may override __call__ or add info(), so it runs as written
    fast = type(controller) in (LinearStateFeedback, LinearController) and cfg.integrator == "rk4" and contact is None
    fast_contact = (contact is not None and type(controller) is LinearStateFeedback and sensor is None
                    and forces is None)
    if fast:
        trace = _run_compiled(p, surface, cfg, controller, z0, delays, errors, forces, drive)  # type: ignore[arg-type]
    elif fast_contact:
        trace = _run_compiled_contact(p, surface, cfg, controller, z0, drive, contact)  # type: ignore[arg-type]
        fast = True
    else:
        trace = _run_python(p, surface, cfg, controller, z0, delays, errors, forces, drive, contact)

    zs = trace.z
    fall = math.radians(cfg.fall_angle_deg)
    fallen = np.flatnonzero(np.abs(zs[:, THETA]) > fall)
    fell = fallen.size > 0
    m = int(fallen[0]) + 1 if fell else zs.shape[0]
    zs = zs[:m]
    if not np.all(np.isfinite(zs)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(zs), axis=1))[0])
        raise FloatingPointError(f"integration produced non-finite states at t={bad * cfg.dt:.4f} s "
                                 f"({controller.name} on {surface.name})")
    if isinstance(controller, LinearController) and trace.xc is not None:
        controller.state = trace.xc[m - 1].copy()  # the compiled loop ran the controller: leave it where it is
    u_dem = _per_sample(trace.u, m, np.zeros((1, 2)))
    y = None
    if sensor is not None:
        y = _per_sample(trace.y, m, (z0 + errors[0])[None, :] if trace.y.shape[0] == 0 else trace.y[:1])
    f_s = None if forces is None else _per_sample(forces[:, None], m, np.zeros((1, 1))).ravel()
    info = _collect_info(controller, trace.info[:m - 1])

    t = np.arange(m) * cfg.dt
    u_d, u_r = limited_currents(p, drive, zs.T, u_dem.T)
    u = np.column_stack([u_d, u_r])
    record = dict(meta or {})
    record["loop"] = "compiled" if fast else "python"
    if sensor is not None:
        record.update(sensor=sensor.record(), seed=None if seed is None else int(seed))
    if drive is not None:
        record["drive"] = drive.record()
    if pushes:
        record["pushes"] = [push.record() for push in pushes]
    series = None
    if contact is not None:
        record["contact"] = contact.record()
        series = _contact_series(p, surface, contact, trace.contact, zs, u, f_s)
    return SimResult(
        t=t, z=zs, u=u, fell=bool(fell), t_fall=float(t[-1]) if fell else None,
        controller=controller.name, surface=surface.name, config=cfg, meta=record, y=y, info=info, f_push=f_s,
        loads=Loads(p, surface, zs, u, f_s, series), surface_model=surface.model, contact=series, limits=limits,
    )


def _contact_series(p: PlantParams, surface: Surface, contact: Contact, kept: tuple[np.ndarray, np.ndarray],
                    zs: np.ndarray, u: np.ndarray, f_s: np.ndarray | None) -> ContactSeries:
    """Height and mode per sample: the mode each period started in (its carried mode, then :func:`select_mode`)."""
    m = zs.shape[0]
    hs, carried = kept[0][:m], kept[1][:m]
    T_M, T_R = motor_torques(p, zs.T, u[:, 0], u[:, 1])
    q = np.vstack([zs.T, hs.T])
    mode = hybrid.select_mode(p, surface, contact, q, carried, T_M, T_R, f_s)
    return ContactSeries(model=contact, h=hs[:, 0].copy(), h_dot=hs[:, 1].copy(),
                         mode=np.rint(np.asarray(mode, float)).astype(int))
