"""A closed-loop simulator whose plant parameters are inputs, compiled once per structure.

:func:`twr.simulate.simulate` builds (and compiles) its closed loop per plant:
its functions are cached by the :class:`~twr.params.PlantParams` value, which
is right for studies of one robot and ruinous for a campaign in which every
run has its own masses, motor constants and friction law.  Here the same
equations (:func:`twr.dynamics.state_derivative`, the same CasADi RK4
integrator with the same substeps) are built with the parameters as CasADi
symbols, once per *structure* (contact model, gear-friction speed, sample
rate, substeps, fall angle, delay-line length), compiled by
:func:`twr.codegen.compiled` and cached per process.  A worker therefore
compiles (or loads from the disk cache) each structure once and then runs any
number of perturbed plants through it.

One control period ``k`` (zero-order hold)::

    y[k]   = z[k] with  theta, theta_dot  <- delayed by d periods + e[k, 0:2]
                         omega, phi_dot    <- + e[k, 2:4]            (twr.rig.sensors errors)
    u[k]   = G y[k]                                                    (linear state feedback)
    z[k+1] = F(z[k], u[k], f[k]; params)     (frozen once |theta| > fall angle)

``f[k]`` is the push force on the body's centre of mass held over the period
(:func:`twr.disturbance.period_forces`, the simulator's own convention), the
5th row of the per-period input.

The IMU channels (tilt, tilt rate) share the delay ``d`` (Sec. 5's sensor
model delays the IMU, not the encoders); ``x``, ``phi``, ``x_dot`` are not
measured by that model and are fed back exactly.  ``d`` is a run input (a
one-hot selection from a delay line of fixed length), so one compiled kernel
serves every delay up to the line's length.  Controllers other than linear
state feedback (the NMPC) run through :func:`run_loop`: the same compiled
plant step and sensor model, one controller call per period in Python.

``tests/test_robustness.py`` checks both paths against :func:`twr.simulate.simulate`
on perturbed plants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from twr.codegen import compiled
from twr.controller import Controller
from twr.dynamics import state_derivative
from twr.friction import PaperFriction
from twr.params import PlantParams
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT
from twr.surfaces import Surface
from twr.symbolic import assemble

__all__ = [
    "PLANT_FIELDS",
    "FRICTION_FIELDS",
    "Structure",
    "RunInputs",
    "Trajectory",
    "run_linear",
    "run_linear_batch",
    "run_loop",
    "param_vector",
]

PLANT_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(PlantParams) if f.name != "friction_speed")
"""Numeric :class:`PlantParams` fields, in the order of the kernel's parameter vector."""
FRICTION_FIELDS: tuple[str, ...] = ("C1", "C2", "A1", "A2")
"""Coefficients of the ice law (:class:`twr.friction.PaperFriction`), after the plant fields."""
N_PAR = len(PLANT_FIELDS) + len(FRICTION_FIELDS)
CHUNK = 2000
"""Control periods per compiled call."""
N_IN = 5
"""Per-period inputs: errors on theta, theta_dot, omega, phi_dot, and the push force (N)."""
IMU = (THETA, THETA_DOT)
ENCODERS = (OMEGA, PHI_DOT)


@dataclass(frozen=True)
class Structure:
    """What a compiled kernel is specialised to (everything else is a run input)."""

    contact: str  # "no_slip", "ice" (PaperFriction law) or "frictionless"
    friction_speed: str
    control_rate_hz: float
    substeps: int
    fall_angle_deg: float
    max_delay_steps: int
    compile: bool = True

    def __post_init__(self) -> None:
        if self.contact not in ("no_slip", "ice", "frictionless"):
            raise ValueError(f"kernel contact must be 'no_slip', 'ice' or 'frictionless', got {self.contact!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def n_state(self) -> int:
        return N_STATES + 2 * self.max_delay_steps


def param_vector(p: PlantParams, friction: PaperFriction | None) -> np.ndarray:
    """The kernel's parameter vector: :data:`PLANT_FIELDS` then :data:`FRICTION_FIELDS` (zeros without a law)."""
    law = (
        [float(getattr(friction, f)) for f in FRICTION_FIELDS] if friction is not None else [0.0] * len(FRICTION_FIELDS)
    )
    return np.array([float(getattr(p, f)) for f in PLANT_FIELDS] + law)


def _symbolic(st: Structure) -> tuple[PlantParams, Surface, ca.SX]:
    """Plant and surface whose numbers are the entries of one symbol (:func:`twr.symbolic.assemble`)."""
    sym = ca.SX.sym("par", N_PAR)
    p = assemble(PlantParams, {"friction_speed": st.friction_speed, **{f: sym[i] for i, f in enumerate(PLANT_FIELDS)}})
    if st.contact == "no_slip":
        surface = Surface("no_slip", "no_slip")
    elif st.contact == "frictionless":
        from twr.friction import Frictionless

        surface = Surface("frictionless", "slip", Frictionless())
    else:
        n = len(PLANT_FIELDS)
        law = assemble(PaperFriction, {"name": "ice", **{f: sym[n + i] for i, f in enumerate(FRICTION_FIELDS)}})
        surface = Surface("ice", "slip", law)
    return p, surface, sym


@lru_cache(maxsize=16)
def plant_step(st: Structure) -> ca.Function:
    """``z_next = F(z, u, par, f)``: one control period with ``u`` and the push force ``f`` held (CasADi RK4)."""
    p, surface, par = _symbolic(st)
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 2)
    f = ca.SX.sym("f_push")
    dae = {"x": z, "u": ca.vertcat(u, f), "p": par, "ode": state_derivative(p, surface, z, u, f_push=f)}
    opts = {"number_of_finite_elements": st.substeps, "simplify": True, "expand": True}
    F = ca.integrator("campaign_rk4", "rk", dae, 0.0, st.dt, opts)
    zm, um, pm, fm = ca.MX.sym("z", N_STATES), ca.MX.sym("u", 2), ca.MX.sym("par", N_PAR), ca.MX.sym("f_push")
    return ca.Function("campaign_plant_step", [zm, um, pm, fm], [F(x0=zm, u=ca.vertcat(um, fm), p=pm)["xf"]]).expand()


def _measure(st: Structure, X: ca.SX, e: ca.SX, w: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Measured state ``y`` and the shifted delay line, from ``X = [z; imu history]`` and errors ``e``."""
    z = X[:N_STATES]
    cur = ca.vertcat(z[THETA], z[THETA_DOT])
    D = st.max_delay_steps
    hist = [cur] + [X[N_STATES + 2 * k : N_STATES + 2 * k + 2] for k in range(D)]
    delayed = sum((w[k] * hist[k] for k in range(D + 1)), ca.SX.zeros(2))
    y = ca.vertcat(*[z[i] for i in range(N_STATES)])
    y[THETA] = delayed[0] + e[0]
    y[THETA_DOT] = delayed[1] + e[1]
    y[OMEGA] = z[OMEGA] + e[2]
    y[PHI_DOT] = z[PHI_DOT] + e[3]
    shifted = ca.vertcat(cur, *hist[1:D]) if D > 0 else ca.SX(0, 1)
    return y, shifted


@lru_cache(maxsize=16)
def _linear_step(st: Structure) -> ca.Function:
    """``(X, e, G, par, w) -> (X_next, u)``: one period of ``u = G y`` (``w``: one-hot delay selection)."""
    step = plant_step(st)
    X = ca.SX.sym("X", st.n_state)
    e = ca.SX.sym("e", N_IN)
    G = ca.SX.sym("G", 2, N_STATES)
    par = ca.SX.sym("par", N_PAR)
    w = ca.SX.sym("w", st.max_delay_steps + 1)
    z = X[:N_STATES]
    y, shifted = _measure(st, X, e, w)
    u = ca.mtimes(G, y)
    fallen = ca.fabs(z[THETA]) > math.radians(st.fall_angle_deg)
    z_next = ca.if_else(fallen, z, step(z, u, par, e[4]))
    return ca.Function("campaign_cl_step", [X, e, G, par, w], [ca.vertcat(z_next, shifted), u])


@lru_cache(maxsize=16)
def linear_chunk(st: Structure, batch: int = 1) -> ca.Function:
    """:data:`CHUNK` periods of the linear loop for ``batch`` runs side by side (compiled)."""
    acc = _linear_step(st).mapaccum("campaign_steps", CHUNK, 1)
    # G, par and w are per-run constants: repeated here, so that a map over runs sees one column block per run
    X = ca.MX.sym("X", st.n_state)
    E = ca.MX.sym("E", N_IN, CHUNK)
    G = ca.MX.sym("G", 2, N_STATES)
    par = ca.MX.sym("par", N_PAR)
    w = ca.MX.sym("w", st.max_delay_steps + 1)
    Xs, Us = acc(X, E, ca.repmat(G, 1, CHUNK), ca.repmat(par, 1, CHUNK), ca.repmat(w, 1, CHUNK))
    # only the plant states leave the compiled code (and the full state at the end, to continue from)
    chunk = ca.Function("campaign_chunk", [X, E, G, par, w], [Xs[:N_STATES, :], Us, Xs[:, CHUNK - 1]])
    if batch > 1:
        chunk = chunk.map(batch, "serial")
    return compiled(chunk, enabled=st.compile)


@lru_cache(maxsize=16)
def _measure_fn(st: Structure) -> ca.Function:
    X = ca.SX.sym("X", st.n_state)
    e = ca.SX.sym("e", N_IN)
    w = ca.SX.sym("w", st.max_delay_steps + 1)
    y, shifted = _measure(st, X, e, w)
    return ca.Function("campaign_measure", [X, e, w], [y, shifted])


@dataclass(frozen=True)
class RunInputs:
    """Everything one run needs besides the structure."""

    par: np.ndarray  # (N_PAR,)
    z0: np.ndarray  # (7,)
    errors: np.ndarray  # (n_steps, 4): errors on theta, theta_dot, omega, phi_dot per period (twr.rig.sensors)
    delay_steps: int  # IMU delay in control periods
    forces: np.ndarray | None = None  # (n_steps,): push force per period (twr.disturbance.period_forces), N

    def per_period(self, start: int, stop: int) -> np.ndarray:
        """The per-period inputs ``[errors, force]`` of periods ``start .. stop - 1`` (``stop - start`` x 5)."""
        f = np.zeros(stop - start) if self.forces is None else self.forces[start:stop]
        return np.column_stack([self.errors[start:stop], f])

    def one_hot(self, st: Structure) -> np.ndarray:
        if not (0 <= self.delay_steps <= st.max_delay_steps):
            raise ValueError(f"delay of {self.delay_steps} periods exceeds the kernel's line of {st.max_delay_steps}")
        w = np.zeros(st.max_delay_steps + 1)
        w[self.delay_steps] = 1.0
        return w

    def initial(self, st: Structure) -> np.ndarray:
        """``X0``: the delay line holds the initial IMU values (the sensor holds ``y(0)`` before the first sample)."""
        z0 = np.asarray(self.z0, float).reshape(N_STATES)
        return np.concatenate([z0, np.tile(z0[list(IMU)], st.max_delay_steps)])


@dataclass(frozen=True)
class Trajectory:
    """States ``z[0..m]`` and the demanded currents ``u[0..m-1]`` of one run (cut at the fall)."""

    z: np.ndarray
    u: np.ndarray
    fell: bool
    info: dict[str, Any] | None = None


def _cut(st: Structure, zs: np.ndarray, us: np.ndarray, n_steps: int) -> Trajectory:
    fall = math.radians(st.fall_angle_deg)
    zs, us = zs[: n_steps + 1], us[:n_steps]
    fallen = np.flatnonzero(np.abs(zs[:, THETA]) > fall)
    if fallen.size:
        m = int(fallen[0])
        return Trajectory(zs[: m + 1], us[:m], True)
    if not np.all(np.isfinite(zs)):
        raise FloatingPointError("the campaign kernel produced non-finite states")
    return Trajectory(zs, us, False)


def run_linear(st: Structure, gain: np.ndarray, inp: RunInputs, n_steps: int) -> Trajectory:
    """One run of ``u = G y`` for ``n_steps`` periods (stops early after a fall)."""
    return run_linear_batch(st, [gain], [inp], n_steps, batch=1)[0]


def run_linear_batch(
    st: Structure, gains: list[np.ndarray], inputs: list[RunInputs], n_steps: int, batch: int = 1
) -> list[Trajectory]:
    """Runs of ``u = G y``, ``batch`` of them per compiled call (the last group padded with copies)."""
    if len(gains) != len(inputs):
        raise ValueError("one gain per run")
    out: list[Trajectory] = []
    call = _Buffered(linear_chunk(st, batch))
    fall = math.radians(st.fall_angle_deg)
    nx = st.n_state
    for start in range(0, len(inputs), batch):
        group = list(range(start, min(start + batch, len(inputs))))
        idx = group + [group[-1]] * (batch - len(group))
        X, E, G, P, W = call.args
        X[:] = np.column_stack([inputs[i].initial(st) for i in idx])
        G[:] = np.hstack([np.asarray(gains[i], float).reshape(2, N_STATES) for i in idx])
        P[:] = np.column_stack([inputs[i].par for i in idx])
        W[:] = np.column_stack([inputs[i].one_hot(st) for i in idx])
        Zs, Us, Xe = call.res
        zs = [np.empty((n_steps + 1, N_STATES)) for _ in range(batch)]
        us = [np.empty((n_steps, 2)) for _ in range(batch)]
        for j in range(batch):
            zs[j][0] = X[:N_STATES, j]
        done = 0
        while done < n_steps:
            take = min(CHUNK, n_steps - done)
            E[:] = 0.0
            for j, i in enumerate(idx):
                E[:, j * CHUNK : j * CHUNK + take] = inputs[i].per_period(done, done + take).T
            call()
            for j in range(batch):
                zs[j][done + 1 : done + 1 + take] = Zs[:, j * CHUNK : j * CHUNK + take].T
                us[j][done : done + take] = Us[:, j * CHUNK : j * CHUNK + take].T
            X[:] = Xe.reshape(nx, batch)  # the last chunk may stop early (take < CHUNK); nothing continues from it
            done += take
            if np.all(np.abs(X[THETA]) > fall):
                break
        for j in range(len(group)):
            out.append(_cut(st, zs[j][: done + 1], us[j][:done], n_steps))
    return out


class _Buffered:
    """Call a CasADi function on preallocated NumPy arrays (column-major), without DM conversions.

    CasADi's buffer interface reads the inputs from, and writes the outputs to,
    the arrays' memory; converting the outputs to NumPy through ``DM`` costs a
    fifth of a run otherwise.
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self.args = [np.zeros(fn.size_in(i), order="F") for i in range(fn.n_in())]
        self.res = [np.zeros(fn.size_out(i), order="F") for i in range(fn.n_out())]
        self._buf, self._trigger = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a.reshape(-1, order="F")))  # a view: F-contiguous
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r.reshape(-1, order="F")))

    def __call__(self) -> None:
        self._trigger()


def run_loop(st: Structure, controller: Controller, inp: RunInputs, n_steps: int) -> Trajectory:
    """One run with any controller: one ``controller(t, y)`` call per period, the same plant and sensor model.

    A controller with an ``info()`` method (the Controller protocol's optional
    per-step record) is asked for it after every call; the records are
    returned as arrays in :attr:`Trajectory.info` (keys of the first step).
    """
    step = plant_step(st)
    measure = _measure_fn(st)
    fall = math.radians(st.fall_angle_deg)
    X = inp.initial(st)
    w = inp.one_hot(st)
    par = inp.par
    inputs = inp.per_period(0, n_steps)
    info_fn = getattr(controller, "info", None)
    records: list[Any] = []
    controller.reset()
    zs, us = [X[:N_STATES].copy()], []
    for k in range(n_steps):
        z = X[:N_STATES]
        if abs(z[THETA]) > fall:
            break
        y, shifted = measure(X, inputs[k], w)
        u = np.asarray(controller(k * st.dt, np.asarray(y).ravel().copy()), dtype=float).reshape(2)
        if not np.all(np.isfinite(u)):
            raise FloatingPointError(
                f"controller {controller.name!r} returned non-finite currents {u} at t={k * st.dt:.3f} s"
            )
        if callable(info_fn):
            records.append(dict(info_fn()))
        z_next = np.asarray(step(z, u, par, inputs[k, 4])).ravel()
        X = np.concatenate([z_next, np.asarray(shifted).ravel()])
        zs.append(z_next)
        us.append(u)
    tr = _cut(st, np.array(zs), np.array(us).reshape(-1, 2), n_steps)
    if records:
        keys = list(records[0])
        info = {key: np.array([r.get(key) for r in records]) for key in keys}
        tr = Trajectory(tr.z, tr.u, tr.fell, info)
    return tr
