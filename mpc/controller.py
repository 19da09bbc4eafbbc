"""NMPC controllers: the IPOPT reference and the real-time iteration (RTI).

Both re-solve the one :class:`~mpc.problem.OCP` every sample from a shifted
warm start and implement :class:`twr.controller.Controller`.

``method="ipopt"``
    Solve the NLP to convergence (IPOPT, exact Hessian, ``tol`` 1e-8): the
    reference.
``method="rti"``
    Real-time iteration (Diehl's scheme): one Gauss-Newton SQP step per
    sample.  *Preparation* linearises the dynamics along the shifted previous
    solution (natively compiled :attr:`~mpc.problem.OCP.qp_data`); *feedback*
    solves the QP for the measured state with a QP solver that CasADi ships
    (``hpipm``, structure-exploiting interior point, mode ``speed_abs``, by default; ``qrqp``,
    an active-set solver warm-started with the shifted active set, and
    ``osqp`` are options).  The first sample starts from a rollout of the
    terminal LQR; the solvers allocate their memory at construction.

Every step records its wall time, iterations, success and whether a fallback
was used (:class:`StepStats`).  A failed solve (solver status, non-finite
result, exception, or a time budget exceeded when ``enforce_deadline``) never
reaches the motors: the controller applies the next input of the last good
solution (shifted), and once that is used up, the terminal LQR.  Every command
is clipped to the current limits.

The simulator calls the controller exactly once per control period, so the
statistics are those of the run itself.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import asdict, dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np

from mpc.problem import OCP, MPCConfig, MPCWeights, build_ocp, terminal_lqr
from twr.params import PlantParams

__all__ = ["StepStats", "MPCController", "make_nmpc", "summarize_stats"]

log = logging.getLogger(__name__)

Method = Literal["ipopt", "rti"]
QPSolver = Literal["qrqp", "hpipm", "osqp"]

_OCP_CACHE: dict[tuple[MPCConfig, str], OCP] = {}


@dataclass(frozen=True)
class StepStats:
    """What one control step cost and how it ended."""

    t: float
    solve_ms: float  # whole step: preparation + feedback (+ fallback)
    feedback_ms: float  # RTI: QP solve only; IPOPT: equal to solve_ms
    iterations: int
    success: bool
    fallback: str  # "none", "shift" or "lqr"
    status: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


LATE = "deadline missed"
"""Status prefix of a solve that succeeded too late and was discarded (not a solver failure)."""


def summarize_stats(stats: list[StepStats], budget_ms: float = 20.0) -> dict[str, Any]:
    """Per-run solver statistics.

    ``solver_failures`` counts solves that failed (solver status, exception,
    non-finite result); ``late_discards`` counts solves that succeeded after the
    deadline and were discarded under ``enforce_deadline``.
    """
    if not stats:
        return {"solve_ms_median": None, "solve_ms_p95": None, "solve_ms_max": None, "solver_failures": 0,
                "late_discards": 0, "fallback_steps": 0, "deadline_misses": 0, "steps": 0}
    ms = np.array([s.solve_ms for s in stats])
    fb = np.array([s.feedback_ms for s in stats])
    return {
        "solve_ms_median": float(np.median(ms)),
        "solve_ms_p95": float(np.percentile(ms, 95)),
        "solve_ms_max": float(np.max(ms)),
        "feedback_ms_median": float(np.median(fb)),
        "solve_ms_first": float(ms[0]),
        "solver_failures": int(sum(not s.success and not s.status.startswith(LATE) for s in stats)),
        "late_discards": int(sum(s.status.startswith(LATE) for s in stats)),
        "fallback_steps": int(sum(s.fallback != "none" for s in stats)),
        "fallback_lqr_steps": int(sum(s.fallback == "lqr" for s in stats)),
        "deadline_misses": int(np.sum(ms > budget_ms)),
        "iterations_median": float(np.median([s.iterations for s in stats])),
        "steps": len(stats),
    }


class MPCController:
    """A nonlinear MPC on :class:`~mpc.problem.OCP` (see the module docstring).

    Parameters
    ----------
    name
        Controller name in results (e.g. ``"nmpc_rti"``).
    ocp
        The problem (built once; may be shared between controllers).
    model
        The prediction model's parameters (values of the problem's parameters).
    method
        ``"ipopt"`` or ``"rti"``.
    qpsol
        QP solver of the RTI.
    sqp_iterations
        Gauss-Newton steps per sample for ``"rti"`` (1 = real-time iteration).
    deadline_ms
        Time budget of a step; with ``enforce_deadline`` a later solution is
        discarded and the fallback applied (off by default: wall times on a
        shared machine would make the runs non-deterministic).  Misses are
        counted either way.
    ipopt_options
        Extra IPOPT options (e.g. ``{"max_iter": 0}`` to force failures in a test).
    weights
        Stage and terminal weights (default: ``ocp.cfg.weights``); parameters of the problem.
    """

    def __init__(
        self,
        name: str,
        ocp: OCP,
        model: PlantParams,
        method: Method = "rti",
        *,
        qpsol: QPSolver = "hpipm",
        sqp_iterations: int = 1,
        deadline_ms: float = 20.0,
        enforce_deadline: bool = False,
        ipopt_options: dict[str, Any] | None = None,
        weights: MPCWeights | None = None,
    ) -> None:
        if method not in ("ipopt", "rti"):
            raise ValueError(f"method must be 'ipopt' or 'rti', got {method!r}")
        if model.friction_speed != ocp.friction_speed:
            raise ValueError("the model's friction_speed differs from the one the problem was built with")
        self.name = name
        self.ocp = ocp
        self.model = model
        self.method = method
        self.qpsol = qpsol
        self.sqp_iterations = int(sqp_iterations)
        self.deadline_ms = float(deadline_ms)
        self.enforce_deadline = enforce_deadline
        self.weights = weights or ocp.cfg.weights
        self.P, self.K = terminal_lqr(ocp, model, self.weights)
        if self.weights.terminal == "none":
            self.P = np.zeros_like(self.P)
        self.limits = np.array([model.i_max_drive, model.i_max_rw])
        self.lbw, self.ubw = ocp.input_bounds(model)
        self._par_tail = ocp.parameters(np.zeros(ocp.nx), model, self.P, self.weights)[ocp.nx:]
        if method == "ipopt":
            opts = {"print_level": 0, "tol": 1e-8, "max_iter": 200, "sb": "yes",
                    "warm_start_init_point": "yes", "mu_init": 1e-3,
                    "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6}
            opts.update(ipopt_options or {})
            self._solver = ca.nlpsol(_casadi_name(name) + "_ipopt", "ipopt", ocp.nlp,
                                     {"ipopt": opts, "print_time": False, "error_on_fail": False})
            self._lbg = np.zeros(ocp.nx + ocp.n_gaps)
        else:
            self._qp_data = ocp.qp_data
            self._qp = _make_qp(ocp, qpsol)
        self.stats: list[StepStats] = []
        self._rollout = _lqr_rollout(ocp)
        self._step_fn = ocp.step
        self._model_vec = self._par_tail[: ocp.n_model]
        self.reset()
        try:  # allocate solver memory now, not in the first control step
            self._solve(np.zeros(ocp.nx))
        except Exception as exc:
            log.warning("%s: warm-up solve raised %s", name, exc)
        self.reset()

    # -- Controller protocol -------------------------------------------------
    def reset(self) -> None:
        """Start a new run: forget the warm start and the statistics of the last run."""
        self._ws: dict[str, Any] | None = None
        self._age = 0
        self._last_U: np.ndarray | None = None
        self._new_run = True

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float).ravel()
        if self._new_run:
            self.stats = []
            self._new_run = False
        return self._step(t, z)

    # -- one step --------------------------------------------------------------
    def _step(self, t: float, z: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        before = (self._ws, self._last_U)
        try:
            u, iters, ok, status, fb_ms = self._solve(z)
            if not np.all(np.isfinite(u)):
                ok, status = False, "non-finite solution"
        except Exception as exc:  # a solver exception must not stop the motors
            u, iters, ok, status, fb_ms = np.zeros(2), 0, False, f"exception: {exc}"[:200], 0.0
            self._ws = None
        elapsed = 1e3 * (time.perf_counter() - start)
        if ok and self.enforce_deadline and elapsed > self.deadline_ms:
            # too late to be applied: discard it entirely, keep flying the previous plan;
            # that plan is now one period older, so its warm start advances one stage
            ok, status = False, f"{LATE} ({elapsed:.1f} ms)"
            self._ws, self._last_U = (None if before[0] is None else self._advance(before[0])), before[1]
        fallback = "none"
        if ok:
            self._age = 0
        else:
            u, fallback = self._fallback(z)
            log.debug("%s: step at t=%.2f s failed (%s); fallback %s", self.name, t, status, fallback)
        u = np.clip(u, -self.limits, self.limits)
        total = 1e3 * (time.perf_counter() - start)
        self.stats.append(StepStats(float(t), total, fb_ms if self.method == "rti" else total, int(iters), bool(ok), fallback, status))
        return u

    def _advance(self, ws: dict[str, Any]) -> dict[str, Any]:
        """A stored warm start moved one stage forward in time (for a discarded late solve)."""
        ocp = self.ocp
        out = {"w": _shift_w(ocp, ws["w"])}
        if "lam_g" in ws:
            out.update(lam_g=_shift_lam_g(ocp, ws["lam_g"]), lam_x=_shift_w(ocp, ws["lam_x"]))
        if "lam" in ws:
            out["lam"] = (_shift_w(ocp, ws["lam"][0]), _shift_lam_a(ocp, ws["lam"][1]))
        return out

    def _fallback(self, z: np.ndarray) -> tuple[np.ndarray, str]:
        """Next input of the last good solution while there is one, else the terminal LQR."""
        self._age += 1
        if self._last_U is not None and self._age < self._last_U.shape[0]:
            return self._last_U[self._age].copy(), "shift"
        return -self.K @ z, "lqr"

    def _solve(self, z: np.ndarray) -> tuple[np.ndarray, int, bool, str, float]:
        ocp = self.ocp
        par = np.concatenate([z, self._par_tail])
        w0 = self._guess(z)
        if self.method == "ipopt":
            lbw, ubw = self.lbw, self.ubw
            args: dict[str, Any] = {"x0": w0, "p": par, "lbx": lbw, "ubx": ubw, "lbg": self._lbg, "ubg": self._lbg}
            if self._ws is not None and "lam_g" in self._ws:
                args["lam_g0"], args["lam_x0"] = self._ws["lam_g"], self._ws["lam_x"]
            sol = self._solver(**args)
            st = self._solver.stats()
            ok = bool(st["success"])
            w = np.asarray(sol["x"]).ravel()
            if ok:
                lam_g, lam_x = np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()
                self._ws = {"w": w, "lam_g": _shift_lam_g(ocp, lam_g), "lam_x": _shift_w(ocp, lam_x)}
                self._keep(w)
            else:
                self._ws = None  # restart from an LQR rollout rather than from a stale plan
            return w[ocp.u_idx[0]], int(st["iter_count"]), ok, str(st["return_status"]), 0.0
        # RTI: sqp_iterations Gauss-Newton steps from the shifted guess
        w = w0
        lam = self._ws.get("lam") if self._ws else None
        if lam is None:
            lam = _active_set_guess(ocp, w, self.limits)
        fb_ms, iters, ok, status = 0.0, 0, True, "ok"
        for _ in range(self.sqp_iterations):
            H, g, A, b = self._qp_data(w, par)
            lbx, ubx = self.lbw - w, self.ubw - w
            x0 = ocp.x_idx[0]
            lbx[x0] = ubx[x0] = z - w[x0]
            f0 = time.perf_counter()
            sol = self._qp(h=H, g=g, a=A, lba=-b, uba=-b, lbx=lbx, ubx=ubx, lam_x0=lam[0], lam_a0=lam[1])
            fb_ms += 1e3 * (time.perf_counter() - f0)
            st = self._qp.stats()
            iters += int(st.get("iter_count", 1) or 1)
            dw = np.asarray(sol["x"]).ravel()
            if not st["success"] or not np.all(np.isfinite(dw)):
                ok, status = False, f"QP: {st.get('return_status', 'failed')}"
                break
            w = w + dw
            lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_a"]).ravel())
        if ok:
            self._ws = {"w": w, "lam": (_shift_w(ocp, lam[0]), _shift_lam_a(ocp, lam[1]))}
            self._keep(w)
        else:
            self._ws = None
        return w[ocp.u_idx[0]], iters, ok, status, fb_ms

    def _keep(self, w: np.ndarray) -> None:
        self._last_U = np.clip(w[self.ocp.u_idx], -self.limits, self.limits)

    def _guess(self, z: np.ndarray) -> np.ndarray:
        """Shifted previous solution, or an LQR rollout from ``z`` at the first step."""
        if self._ws is None:
            X, U = self._rollout(z, self.K, self.limits, self._par_tail[: self.ocp.n_model])
            return self.ocp.join(np.asarray(X).T, np.asarray(U).T)
        ocp = self.ocp
        w = _shift_w(ocp, self._ws["w"])
        x_last = w[ocp.x_idx[-1]]
        u_last = np.clip(-self.K @ x_last, -self.limits, self.limits)
        w[ocp.u_idx[-1]] = u_last
        w[ocp.x_idx[-1]] = np.asarray(self._step_fn(x_last, u_last, self._model_vec)).ravel()
        return w

    def summary(self) -> dict[str, Any]:
        return summarize_stats(self.stats, self.deadline_ms)


def _casadi_name(name: str) -> str:
    """``name`` made a valid CasADi function name (letters, digits, single underscores)."""
    out = "".join(c if c.isalnum() else "_" for c in name)
    while "__" in out:
        out = out.replace("__", "_")
    return "c_" + out.strip("_") if not out[:1].isalpha() else out.strip("_")


def _shift_indices(ocp: OCP) -> dict[str, np.ndarray]:
    """Index arrays that shift ``w``-like, gap-like and IPOPT ``g``-like vectors by one stage (last stage repeated)."""
    cached = getattr(ocp, "_shift_cache", None)
    if cached is not None:
        return cached
    N, nx = ocp.N, ocp.nx
    w = np.arange(ocp.nw)
    xs = np.vstack([ocp.x_idx[1:], ocp.x_idx[-1:]])
    us = np.vstack([ocp.u_idx[1:], ocp.u_idx[-1:]])
    w[ocp.x_idx] = xs
    w[ocp.u_idx] = us
    gaps = np.arange(N * nx).reshape(N, nx)
    a = np.vstack([gaps[1:], gaps[-1:]]).ravel()
    g = np.concatenate([nx + gaps[0], nx + a])
    cached = {"w": w, "a": a, "g": g}
    ocp._shift_cache = cached  # type: ignore[attr-defined]
    return cached


def _shift_w(ocp: OCP, v: np.ndarray) -> np.ndarray:
    """Shift a vector laid out like ``w`` by one stage (repeat the last stage)."""
    return v[_shift_indices(ocp)["w"]]


def _shift_lam_g(ocp: OCP, lam_g: np.ndarray) -> np.ndarray:
    """IPOPT's ``g = [x_0 - z, gaps]`` multipliers shifted by one stage.

    The new ``x_0 - z`` takes the multiplier of the old first gap
    ``F(x_0, u_0) - x_1`` with the opposite sign: that gap has ``-I`` on ``x_1``
    where ``x_0 - z`` has ``+I``.
    """
    out = lam_g[_shift_indices(ocp)["g"]]
    out[: ocp.nx] *= -1.0
    return out


def _shift_lam_a(ocp: OCP, lam_a: np.ndarray) -> np.ndarray:
    """The QP's gap multipliers shifted by one stage."""
    return lam_a[_shift_indices(ocp)["a"]]


def _active_set_guess(ocp: OCP, w: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bound multipliers whose signs mark the inputs at a limit in ``w`` (an active-set warm start)."""
    lam_x = np.zeros(ocp.nw)
    U = w[ocp.u_idx]
    lam_x[ocp.u_idx] = np.where(np.abs(U) >= limits - 1e-9, np.sign(U), 0.0)
    return lam_x, np.zeros(ocp.n_gaps)


def _make_qp(ocp: OCP, qpsol: str) -> ca.Function:
    sp = {"h": ocp.H_sparsity, "a": ocp.A_sparsity}
    if qpsol == "qrqp":
        opts: dict[str, Any] = {"print_iter": False, "print_header": False, "print_info": False,
                                "error_on_fail": False, "max_iter": 100}
    elif qpsol == "hpipm":
        tol = 1e-8
        opts = {"error_on_fail": False, "inf": 1e3,
                "hpipm": {"mode": "speed_abs", "iter_max": 50, "res_g_max": tol, "res_b_max": tol,
                          "res_d_max": tol, "res_m_max": tol}}
    elif qpsol == "osqp":
        opts = {"error_on_fail": False, "warm_start_primal": True, "warm_start_dual": True,
                "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000, "polish": True}}
    else:
        raise ValueError(f"unknown QP solver {qpsol!r}; use 'qrqp', 'hpipm' or 'osqp'")
    return ca.conic(f"mpc_qp_{qpsol}", qpsol, sp, opts)


def _lqr_rollout(ocp: OCP) -> ca.Function:
    """``(z, K, limits, model) -> (X, U)``: the model under ``u = clip(-K x)`` over the horizon."""
    x = ca.MX.sym("x", ocp.nx)
    K = ca.MX.sym("K", ocp.nu, ocp.nx)
    lim = ca.MX.sym("lim", ocp.nu)
    m = ca.MX.sym("m", ocp.n_model)
    u = ca.fmin(ca.fmax(-ca.mtimes(K, x), -lim), lim)
    one = ca.Function("lqr_step", [x, K, lim, m], [ocp.step(x, u, m), u])
    xs, us = [x], []
    xk = x
    for _ in range(ocp.N):
        xk, uk = one(xk, K, lim, m)
        xs.append(xk)
        us.append(uk)
    return ca.Function("lqr_rollout", [x, K, lim, m], [ca.horzcat(*xs), ca.horzcat(*us)]).expand()


def make_nmpc(
    name: str,
    cfg: MPCConfig,
    model: PlantParams,
    method: Method = "rti",
    **kwargs: Any,
) -> MPCController:
    """An NMPC controller with ``cfg.weights``.

    Problems are built once per structure (horizon, interval, integrator,
    prediction model, ``friction_speed``) and shared: weights and model
    parameters are parameters of the problem.
    """
    return MPCController(name, shared_ocp(cfg, model), model, method, weights=cfg.weights, **kwargs)


def shared_ocp(cfg: MPCConfig, model: PlantParams) -> OCP:
    """The problem of this structure, built once per process (weights and model values are parameters)."""
    structure = dataclasses.replace(cfg, weights=MPCWeights())
    key = (structure, model.friction_speed)
    if key not in _OCP_CACHE:
        _OCP_CACHE[key] = build_ocp(structure, model)
    return _OCP_CACHE[key]
