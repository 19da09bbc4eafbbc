"""The plant over one control period and the closed-loop step, as CasADi functions (compiled where it pays).

- :func:`plant_step`: ``z_next = F(z, u[, f_push])`` over one period with the inputs held;
- :func:`closed_loop_step`: one period of the compiled loop (delay line, errors, linear controller, plant);
- :func:`closed_loop_chunk`: :data:`CHUNK` periods of it in one call, the plant's numbers (and a
  voltage-limited drive's) an input (:func:`parameter_vector`), so one compiled function serves every plant
  and every drive of a structure;
- :func:`contact_loop_chunk`: the same for the unilateral contact of :mod:`twr.contact` under a static
  gain, the drive's electrical numbers an input too (:func:`contact_parameter_vector`);
- :func:`buffered`: a CasADi function called on preallocated NumPy arrays.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from twr import contact as hybrid
from twr.codegen import compiled
from twr.contact import N_CONTACT_STATES, Contact
from twr.controller import LinearController, LinearStateFeedback
from twr.friction import PaperFriction
from twr.params import PlantParams
from twr.rig.voltage_motor import VoltageLimitedDrive, limited_state_derivative
from twr.simulate.result import SimConfig
from twr.state import N_STATES, THETA
from twr.surfaces import Surface
from twr.symbolic import LAW_FIELDS, assemble, parametric_law, symbolic_surface, values

__all__ = ["CHUNK", "PLANT_FIELDS", "LAW_FIELDS", "DRIVE_FIELDS", "step_config", "structure", "parameter_vector",
           "plant_step",
           "closed_loop_step", "closed_loop_chunk", "compiled_loops", "clear_compiled_loops", "Buffers", "buffered",
           "linear_matrices", "contact_parameter_vector", "contact_loop_chunk"]

CHUNK = 500
"""Control periods per compiled closed-loop call."""

def step_config(cfg: SimConfig) -> SimConfig:
    """``cfg`` without what does not change one period (the duration): one cache entry per step function."""
    return dataclasses.replace(cfg, duration_s=1.0)


PLANT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(PlantParams) if f.name != "friction_speed")
"""Numeric :class:`PlantParams` fields: the first entries of the compiled loop's parameter input ``par``."""

DRIVE_FIELDS: tuple[str, ...] = ("supply_V", "resistance_ohm", "k_e", "gear_ratio")
"""Numeric :class:`~twr.rig.voltage_motor.VoltageLimitedDrive` fields: the last entries of ``par`` for a loop with a
drive (so a sweep over supply voltages or motor constants compiles once)."""


def structure(p: PlantParams, surface: Surface) -> tuple[str, Surface]:
    """What the compiled loop is specialised to: the gear-friction speed and the surface without its law's numbers.

    A :class:`~twr.friction.PaperFriction` law's coefficients are inputs (``par``), so every such surface of one
    name shares the compiled code; any other law (frictionless, courses, linear traction) stays a constant of it.
    """
    if parametric_law(surface):
        surface = dataclasses.replace(surface, friction=PaperFriction(name=surface.friction.name))  # type: ignore
    return p.friction_speed, surface


def parameter_vector(p: PlantParams, surface: Surface, drive: VoltageLimitedDrive | None = None) -> np.ndarray:
    """The compiled loop's ``par``: :data:`PLANT_FIELDS`, then :data:`LAW_FIELDS` if any, then :data:`DRIVE_FIELDS`
    if the loop has a drive."""
    par = values(p, PLANT_FIELDS)
    if parametric_law(surface):
        par = np.concatenate([par, values(surface.friction, LAW_FIELDS)])
    if drive is not None:
        par = np.concatenate([par, values(drive, DRIVE_FIELDS)])
    return par


def _symbolic(friction_speed: str, surface: Surface, drive: bool = False
              ) -> tuple[PlantParams, Surface, VoltageLimitedDrive | None, ca.SX]:
    """Plant, surface and (if ``drive``) drive whose numbers are the entries of one symbol
    (:func:`twr.symbolic.assemble`)."""
    n = len(PLANT_FIELDS)
    n_law = len(LAW_FIELDS) if parametric_law(surface) else 0
    par = ca.SX.sym("par", n + n_law + (len(DRIVE_FIELDS) if drive else 0))
    p = assemble(PlantParams, {"friction_speed": friction_speed, **{f: par[i] for i, f in enumerate(PLANT_FIELDS)}})
    if n_law:
        surface = symbolic_surface(surface, par[n:n + n_law])
    sym_drive = None
    if drive:
        sym_drive = assemble(VoltageLimitedDrive, {"label": "", "reasons": {},
                                                   **{f: par[n + n_law + i] for i, f in enumerate(DRIVE_FIELDS)}})
    return p, surface, sym_drive, par


def _integrator(p: PlantParams, surface: Surface, cfg: SimConfig, drive: VoltageLimitedDrive | None,
                push: bool, par: ca.SX | None = None) -> ca.Function:
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 3 if push else 2)
    ode = limited_state_derivative(p, surface, z, u[:2], drive, u[2] if push else None)
    dae = {"x": z, "u": u, "ode": ode}
    if par is not None:
        dae["p"] = par
    if cfg.integrator == "rk4":
        opts = {"number_of_finite_elements": cfg.substeps, "simplify": True, "expand": True}
        return ca.integrator("plant_rk4", "rk", dae, 0.0, cfg.dt, opts)
    opts = {"reltol": cfg.rtol, "abstol": cfg.atol, "max_num_steps": 100000}
    return ca.integrator("plant_cvodes", "cvodes", dae, 0.0, cfg.dt, opts)


def _step_function(p: PlantParams, surface: Surface, cfg: SimConfig, drive: VoltageLimitedDrive | None,
                   push: bool, par: ca.SX | None = None) -> ca.Function:
    """``(z, u, [f_push], [par]) -> z_next`` (``par``: the symbol of a symbolic plant, see :func:`_symbolic`)."""
    F = _integrator(p, surface, cfg, drive, push, par)
    z = ca.MX.sym("z", N_STATES)
    u = ca.MX.sym("u", 2)
    ins, names = [z, u], ["z", "u"]
    uf = u
    if push:
        f = ca.MX.sym("f_push")
        ins.append(f)
        names.append("f_push")
        uf = ca.vertcat(u, f)
    args = {"x0": z, "u": uf}
    if par is not None:
        pm = ca.MX.sym("par", par.numel())
        ins.append(pm)
        names.append("par")
        args["p"] = pm
    step = ca.Function("plant_step", ins, [F(**args)["xf"]], names, ["z_next"])
    return step.expand() if cfg.integrator == "rk4" else step


@lru_cache(maxsize=64)
def _plant_step(p: PlantParams, surface: Surface, cfg: SimConfig, drive: VoltageLimitedDrive | None,
                push: bool) -> ca.Function:
    return _step_function(p, surface, cfg, drive, push)


def plant_step(p: PlantParams, surface: Surface, cfg: SimConfig, *, drive: VoltageLimitedDrive | None = None,
               push: bool = False) -> ca.Function:
    """``z_next = F(z, u)`` (or ``F(z, u, f_push)``): the plant over one control period with ``u`` held.

    Parameters
    ----------
    p, surface, cfg
        Plant, contact model and the period/integrator settings.
    drive
        Optional supply-voltage limit of the drive motors.
    push
        Take the push force (N, at the body's COM, held over the period) as a third input.
    """
    return _plant_step(p, surface, step_config(cfg), drive, bool(push))


def _loop_step(step: ca.Function, cfg: SimConfig, delays: tuple[int, ...] | None, n_xc: int, push: bool,
               n_par: int | None) -> ca.Function:
    """One period around the plant step ``step`` (taking ``par`` last if ``n_par`` is not ``None``)."""
    n_buf = sum(delays) if delays is not None else 0
    X = ca.SX.sym("X", N_STATES + n_buf + n_xc)
    z = X[:N_STATES]
    buf = X[N_STATES:N_STATES + n_buf]  # per channel j: [z_j[k-1], ..., z_j[k-d_j]]
    xc = X[N_STATES + n_buf:]
    ins, names = [X], ["X"]
    if delays is None:
        y = z
    else:
        e = ca.SX.sym("e", N_STATES)
        ins.append(e)
        names.append("e")
        chans, offset = [], 0
        for j, d in enumerate(delays):
            chans.append((z[j] if d == 0 else buf[offset + d - 1]) + e[j])
            offset += d
        y = ca.vertcat(*chans)
    if push:
        f = ca.SX.sym("f_push")
        ins.append(f)
        names.append("f_push")
    D = ca.SX.sym("D", 2, N_STATES)
    ins.append(D)
    names.append("D")
    u = ca.mtimes(D, y)
    if n_xc:
        A, B, C = ca.SX.sym("A", n_xc, n_xc), ca.SX.sym("B", n_xc, N_STATES), ca.SX.sym("C", 2, n_xc)
        ins += [A, B, C]
        names += ["A", "B", "C"]
        u = u + ca.mtimes(C, xc)
    plant_args = [z, u] + ([f] if push else [])
    if n_par is not None:
        par = ca.SX.sym("par", n_par)
        ins.append(par)
        names.append("par")
        plant_args.append(par)
    fallen = ca.fabs(z[THETA]) > math.radians(cfg.fall_angle_deg)
    z_next = ca.if_else(fallen, z, step(*plant_args))
    parts = [z_next]
    if delays is not None:
        offset = 0
        for j, d in enumerate(delays):
            if d:
                parts += [z[j], buf[offset:offset + d - 1]]
            offset += d
    if n_xc:
        parts.append(ca.mtimes(A, xc) + ca.mtimes(B, y))
    out = ca.vertcat(y, u) if delays is not None else u
    return ca.Function("cl_step", ins, [ca.vertcat(*parts), out], names, ["X_next", "out"])


@lru_cache(maxsize=64)
def _closed_loop_step(p: PlantParams, surface: Surface, cfg: SimConfig, delays: tuple[int, ...] | None, n_xc: int,
                      push: bool, drive: VoltageLimitedDrive | None) -> ca.Function:
    return _loop_step(plant_step(p, surface, cfg, drive=drive, push=push), cfg, delays, n_xc, push, None)


@lru_cache(maxsize=64)
def _parametric_step(friction_speed: str, surface: Surface, cfg: SimConfig, delays: tuple[int, ...] | None,
                     n_xc: int, push: bool, drive: bool) -> ca.Function:
    """:func:`closed_loop_step` with the plant's (and the drive's) numbers as the last input ``par``
    (:func:`parameter_vector`)."""
    p, s, sym_drive, par = _symbolic(friction_speed, surface, drive)
    step = _step_function(p, s, cfg, sym_drive, push, par)
    return _loop_step(step, cfg, delays, n_xc, push, par.numel())


def closed_loop_step(p: PlantParams, surface: Surface, cfg: SimConfig, *, delays: tuple[int, ...] | None = None,
                     n_xc: int = 0, push: bool = False, drive: VoltageLimitedDrive | None = None) -> ca.Function:
    """One control period of the compiled loop, ``(X, [e], [f_push], D, [A, B, C]) -> (X_next, out)``.

    ``X = [z; delay line; x_c]``: the plant state, per delayed channel ``j``
    its last ``d_j`` true values, and the controller state.  The linear
    controller is ``u = D y + C x_c``, ``x_c+ = A x_c + B y``
    (:class:`~twr.controller.LinearController`; ``n_xc = 0`` is
    :class:`~twr.controller.LinearStateFeedback` with ``D = G``).  ``out`` is
    ``[y; u]`` with a sensor (``delays`` not ``None``), else ``u``.  After a
    fall the plant state is frozen.  :func:`twr.rig.modes.loop_modes`
    linearises this very function.
    """
    d = None if delays is None else tuple(int(k) for k in delays)
    if d is not None and len(d) != N_STATES:
        raise ValueError(f"delays must have {N_STATES} entries (state order), got {len(d)}")
    return _closed_loop_step(p, surface, step_config(cfg), d, int(n_xc), bool(push), drive)


@lru_cache(maxsize=64)
def _closed_loop_chunk(friction_speed: str, surface: Surface, cfg: SimConfig, delays: tuple[int, ...] | None,
                       n_xc: int, push: bool, drive: bool) -> ca.Function:
    """``CHUNK`` periods: ``(X0, [E], [F], D, [A, B, C], par) -> (X_1..N, out_0..N-1)``, the matrices given once.

    The plant's numbers are the input ``par`` (:func:`parameter_vector`), and so are a drive's: one compiled
    function serves every plant and drive of a structure (:func:`structure`: gear-friction speed, contact model
    and law type; then sensor delays, whether there is a drive, controller size, push input, period, substeps and
    fall angle), so a campaign over perturbed plants or actuators compiles (or loads from the disk cache) once per
    structure.

    The controller matrices are repeated over the periods inside the function
    (``repmat`` in the generated code): passing them once per call instead of
    letting CasADi broadcast them to every period on each call makes a chunk
    of the Sec. 5 loop about 1.6 times faster.
    """
    one = _parametric_step(friction_speed, surface, cfg, delays, n_xc, push, drive)
    acc = one.mapaccum("closed_loop_periods", CHUNK)
    outer, inner = [], []
    for i in range(one.n_in()):
        name = one.name_in(i)
        if name in ("e", "f_push"):  # per-period sequences
            sym = ca.MX.sym(name, one.size1_in(i), CHUNK * one.size2_in(i))
            outer.append(sym)
            inner.append(sym)
        else:
            sym = ca.MX.sym(name, one.sparsity_in(i))
            outer.append(sym)
            inner.append(sym if name == "X" else ca.repmat(sym, 1, CHUNK))
    fn = ca.Function("closed_loop_chunk", outer, acc(*inner), [one.name_in(i) for i in range(one.n_in())],
                     ["X_traj", "out"])
    return compiled(fn, enabled=cfg.compile)



def closed_loop_chunk(p: PlantParams, surface: Surface, cfg: SimConfig, *, delays: tuple[int, ...] | None = None,
                      n_xc: int = 0, push: bool = False, drive: VoltageLimitedDrive | None = None) -> ca.Function:
    """:data:`CHUNK` periods of the compiled loop for ``p``'s structure (see :func:`_closed_loop_chunk`).

    Inputs ``(X0, [E], [F], D, [A, B, C], par)``: the loop state, the per-period errors and push forces, the
    controller matrices once, and ``par = parameter_vector(p, surface, drive)``.
    """
    d = None if delays is None else tuple(int(k) for k in delays)
    return _closed_loop_chunk(*structure(p, surface), step_config(cfg), d, int(n_xc), bool(push), drive is not None)


def contact_parameter_vector(p: PlantParams, surface: Surface, drive: VoltageLimitedDrive | None) -> np.ndarray:
    """The contact loop's ``par``: the same vector as the two-sided loop's (:func:`parameter_vector`)."""
    return parameter_vector(p, surface, drive)


@lru_cache(maxsize=32)
def _contact_loop_chunk(friction_speed: str, surface: Surface, contact: Contact, cfg: SimConfig,
                        with_drive: bool) -> ca.Function:
    p, s, drive, par = _symbolic(friction_speed, surface, with_drive)
    one = hybrid.period_function(p, s, contact, cfg.dt, cfg.substeps, drive, False, model=par)
    X = ca.SX.sym("X", N_CONTACT_STATES + 1)  # [q; mode]
    G = ca.SX.sym("G", 2, N_STATES)
    model = ca.SX.sym("par", par.numel())
    q, mode = X[:N_CONTACT_STATES], X[N_CONTACT_STATES]
    q_next, mode_next = one(q, mode, ca.mtimes(G, q[:N_STATES]), model)
    fallen = ca.fabs(q[THETA]) > math.radians(cfg.fall_angle_deg)
    step = ca.Function("contact_cl_step", [X, G, model], [ca.if_else(fallen, X, ca.vertcat(q_next, mode_next))],
                       ["X", "G", "par"], ["X_next"])
    acc = step.mapaccum("contact_closed_loop_periods", CHUNK)
    X0, Gm, pm = ca.MX.sym("X", X.numel()), ca.MX.sym("G", 2, N_STATES), ca.MX.sym("par", par.numel())
    fn = ca.Function("contact_closed_loop_chunk", [X0, Gm, pm],
                     [acc(X0, ca.repmat(Gm, 1, CHUNK), ca.repmat(pm, 1, CHUNK))], ["X", "G", "par"], ["X_traj"])
    return compiled(fn, enabled=cfg.compile)


def contact_loop_chunk(p: PlantParams, surface: Surface, contact: Contact, cfg: SimConfig,
                       drive: VoltageLimitedDrive | None = None) -> ca.Function:
    """:data:`CHUNK` periods of the unilateral-contact plant under ``u = G z``: ``(X0, G, par) -> X_1..N``.

    ``X = [q; mode]`` (:mod:`twr.contact`'s state and its carried mode); the period is
    :func:`twr.contact.period_function`, the demand ``G q[:7]`` of the state at the period's start, held, and the
    state frozen after a fall.  The plant's numbers (and the drive's, :data:`DRIVE_FIELDS`) are the input
    ``par = contact_parameter_vector(p, surface, drive)``: one compiled function per structure (gear-friction
    speed, surface without its law's numbers, contact, period and substeps, with or without a drive).
    """
    return _contact_loop_chunk(*structure(p, surface), contact, step_config(cfg), drive is not None)


def compiled_loops() -> int:
    """How many compiled closed-loop chunks this process holds: one per structure, whatever the plants."""
    return _closed_loop_chunk.cache_info().currsize + _contact_loop_chunk.cache_info().currsize


def clear_compiled_loops() -> None:
    """Forget the compiled closed-loop chunks (they are rebuilt, or loaded from the disk cache, on next use)."""
    _closed_loop_chunk.cache_clear()
    _contact_loop_chunk.cache_clear()


@dataclass
class Buffers:
    """A CasADi function called on preallocated (column-major) NumPy arrays, without DM conversions."""

    args: list[np.ndarray]
    res: list[np.ndarray]
    trigger: Any
    keep: Any

    def __call__(self) -> None:
        self.trigger()


def buffered(fn: ca.Function) -> Buffers:
    """:class:`Buffers` for ``fn``: converting a chunk's outputs through ``DM`` costs as much as computing them."""
    args = [np.zeros(fn.size_in(i), order="F") for i in range(fn.n_in())]
    res = [np.zeros(fn.size_out(i), order="F") for i in range(fn.n_out())]
    buf, trigger = fn.buffer()
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a.reshape(-1, order="F")))  # a view: the array is F-contiguous
    for i, r in enumerate(res):
        buf.set_res(i, memoryview(r.reshape(-1, order="F")))
    return Buffers(args, res, trigger, buf)


def linear_matrices(controller: LinearStateFeedback | LinearController) -> tuple[int, list[np.ndarray]]:
    if isinstance(controller, LinearStateFeedback):
        return 0, [controller.gain]
    if controller.n_states == 0:
        return 0, [controller.D]
    return controller.n_states, [controller.D, controller.A, controller.B, controller.C]
