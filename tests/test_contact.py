"""The unilateral frictional contact (twr.contact) as an option of the simulator.

1. The equations and impulses against an independent SymPy derivation solved as KKT
   systems (``tests/contact_reference.py``), and against the two-sided models where
   those apply.
2. A closed-loop run that slides and lifts off (``motor_side``'s high-gain baseline
   LQR, ``tests/high_gain_weights.py``, from 10 deg, 1 kHz, no-slip floor) against
   the event-driven reference; the switching
   error is first order in the substep.
3. Where contact holds, the contact run is the two-sided run to rounding.
4. Invariants: flight conserves horizontal momentum and is a free fall of the centre
   of mass; a plastic landing does not add energy; a push changes the momentum by
   its impulse through flight.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from contact_reference import FLIGHT as REF_FLIGHT
from contact_reference import STICK as REF_STICK
from contact_reference import Plant, run
from high_gain_weights import HIGH_GAIN

from twr import contact as hc
from twr.contact import FLIGHT, SLIDE, STICK, Contact, period_function
from twr.controller import LinearStateFeedback
from twr.disturbance import Push
from twr.dynamics import contact_forces, horizontal_momentum, slip_accelerations
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.rig.voltage_motor import current_window, drive_for
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, PHI_DOT, THETA, THETA_DOT, X_DOT, initial_state
from twr.surfaces import get_surface

MU = 1.0
REFERENCE_S = 0.3  # the events (slide 8 ms, lift-off 14 ms, landing 37 ms, stick 58 ms) and the damping after them


@pytest.fixture(scope="module")
def motor_side():
    return resolve("motor_side")


@pytest.fixture(scope="module")
def geared():
    return resolve("geared")


def _lqr(p, reading: str, name: str, weights=None):
    """The stored design, or one of ``weights`` (the high-gain ones for runs that must slide and lift off)."""
    return design(name, p, weights or tuned_weights(reading, name)).feedback()


def _random_q(rng, p, airborne: bool):
    q = rng.normal(size=hc.N_CONTACT_STATES)
    q[THETA] = rng.uniform(-0.8, 0.8)
    q[hc.H], q[hc.H_DOT] = (rng.uniform(0, 0.01), rng.normal()) if airborne else (0.0, 0.0)
    return q


# --------------------------------------------------------------------------- #
# 1. equations and impulses                                                    #
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("surface", ["no_slip", "ice"])
def test_accelerations_match_the_independent_derivation(motor_side, surface, rng):
    """Every mode (and a push) against the SymPy Lagrangian solved as a KKT system: rtol 1e-9."""
    surf = get_surface(surface)
    ref = Plant(motor_side, MU, law=None if surface == "no_slip" else surf.friction)
    modes = [(STICK, REF_STICK), (SLIDE, ("slide", 1.0)), (-SLIDE, ("slide", -1.0)), (FLIGHT, REF_FLIGHT)]
    if surface != "no_slip":
        modes = [(SLIDE, ("slide", 1.0)), (FLIGHT, REF_FLIGHT)]
    for _ in range(25):
        for code, ref_mode in modes:
            q = _random_q(rng, motor_side, airborne=code == FLIGHT)
            TM, TR, fp = rng.uniform(-300, 300), rng.uniform(-30, 30), rng.uniform(-200, 200)
            x_dd, th_dd, ph_dd, h_dd, F, N = hc.accelerations(motor_side, surf, Contact(MU), q, float(code), TM, TR,
                                                              fp)
            acc, F_ref, N_ref = ref.solve(q, None, ref_mode, fp, torques=(TM, TR))
            got = np.array([x_dd, h_dd, th_dd, ph_dd, F, N], float)
            want = np.array([acc[0], acc[1], acc[2], acc[3] if code != STICK else acc[0] / motor_side.r, F_ref, N_ref])
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-8, err_msg=f"mode {code}")


def test_contact_modes_are_the_two_sided_models(motor_side, rng):
    """STICK is dynamics.py's no-slip model (its N and F), SLIDE the slip model with mu = +-mu_max or the law."""
    ns, ice = get_surface("no_slip"), get_surface("ice")
    for _ in range(50):
        q = _random_q(rng, motor_side, airborne=False)
        TM, TR, fp = rng.uniform(-300, 300), rng.uniform(-30, 30), rng.uniform(-200, 200)
        F, N = hc.contact_forces(motor_side, ns, Contact(MU), q, float(STICK), TM, TR, fp)
        F_ref, N_ref, _ = contact_forces(motor_side, ns, q[:N_STATES], TM, TR, fp)
        np.testing.assert_allclose([F, N], [F_ref, N_ref], rtol=1e-10, atol=1e-8)
        for code, surf, mu in ((-SLIDE, ns, -MU), (SLIDE, ice, None)):
            mu = ice.friction(motor_side.r * q[PHI_DOT] - q[X_DOT]) if mu is None else mu
            x_dd, th_dd, ph_dd, h_dd, F, N = hc.accelerations(motor_side, surf, Contact(MU), q, float(code), TM, TR,
                                                              fp)
            want = slip_accelerations(motor_side, mu, q[THETA], q[THETA_DOT], TM, TR, fp)
            np.testing.assert_allclose([x_dd, th_dd, ph_dd, N], want, rtol=1e-10, atol=1e-8)
            assert h_dd == 0.0 and F == pytest.approx(mu * N, rel=1e-12)


def _pre_impact(rng, p):
    q = _random_q(rng, p, airborne=False)
    q[hc.H_DOT] = -rng.uniform(0.01, 0.5)
    q[PHI_DOT] = q[X_DOT] / p.r + rng.normal() * rng.choice([0.05, 50.0])  # small slip: sticks; large: slides
    return q


def test_impact_matches_the_independent_derivation(motor_side, rng):
    """The Coulomb impact's velocities and outcome (stick or slide, and its direction): rtol 1e-9."""
    ns = get_surface("no_slip")
    ref = Plant(motor_side, MU)
    outcomes = set()
    for _ in range(60):
        q = _pre_impact(rng, motor_side)
        q_plus, mode = hc.impact(motor_side, ns, Contact(MU), q)
        y_ref, mode_ref = ref.impact(q)
        np.testing.assert_allclose(np.asarray(q_plus, float), y_ref, rtol=1e-9, atol=1e-10)
        expected = STICK if mode_ref == REF_STICK else int(mode_ref[1])
        assert int(mode) == expected
        outcomes.add(int(mode))
    assert outcomes == {STICK, SLIDE, -SLIDE}  # every outcome was exercised


def test_a_plastic_landing_does_not_add_energy(motor_side, rng):
    """After the impulse the contact point does not move down and E has not grown; on the no-slip floor the wheel
    sticks (v_r = 0) or slides in the direction of its mode (friction opposes the slip after the impact)."""
    for surface in ("no_slip", "ice", "frictionless"):
        surf = get_surface(surface)
        for _ in range(40):
            q = _pre_impact(rng, motor_side)
            q_plus, mode = hc.impact(motor_side, surf, Contact(MU), q)
            q_plus = np.asarray(q_plus, float).ravel()
            e0, e1 = hc.energy(motor_side, q), hc.energy(motor_side, q_plus)
            assert e1 < e0  # a plastic impact at h_dot < 0 loses energy
            assert q_plus[hc.H] == 0.0 and abs(q_plus[hc.H_DOT]) < 1e-12
            v_r = motor_side.r * q_plus[PHI_DOT] - q_plus[X_DOT]
            if surface == "no_slip" and int(mode) == STICK:
                assert abs(v_r) < 1e-12
            elif surface == "no_slip":
                assert np.sign(v_r) == int(mode)
            else:
                assert int(mode) == SLIDE


def test_restitution_bounces(motor_side, rng):
    """e = 1 with a stick impulse returns the normal velocity and leaves the wheel in flight."""
    q = _pre_impact(rng, motor_side)
    q[PHI_DOT] = q[X_DOT] / motor_side.r
    q_plus, mode = hc.impact(motor_side, get_surface("no_slip"), Contact(MU, restitution=1.0), q)
    assert int(mode) == FLIGHT
    assert float(np.asarray(q_plus)[hc.H_DOT]) == pytest.approx(-q[hc.H_DOT], rel=1e-9)


# --------------------------------------------------------------------------- #
# 2. against the event-driven reference                                        #
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def reference(motor_side):
    ctrl = _lqr(motor_side, "motor_side", "baseline", HIGH_GAIN["baseline"])
    ys, events = run(Plant(motor_side, MU), ctrl.gain, initial_state(10.0), 1e-3, int(round(REFERENCE_S * 1000)))
    return ctrl, ys, events


def _contact_run(p, ctrl, surface="no_slip", duration=REFERENCE_S, substeps=4, **kw):
    cfg = SimConfig(duration_s=duration, substeps=substeps)
    return simulate(p, get_surface(surface), ctrl, initial_state(10.0), cfg, contact=Contact(MU), **kw)


def test_slides_and_lifts_off_as_the_event_driven_reference(motor_side, reference):
    """Tilt within 0.02 deg of the reference (the switching error: each event is detected up to one 0.25 ms
    substep late, and the measured sensitivity is about 0.045 deg of tilt per ms of delay of the landing, so at
    most 0.012 deg); the axle height within 1 um; the mode changes in the control period of the reference's
    events (up to one substep late)."""
    ctrl, ys, events = reference
    res = _contact_run(motor_side, ctrl)
    kinds = [e[1] for e in events]
    assert kinds[:4] == ["stick->slide+", "slide+->flight", "flight->slide-", "slide-->stick"]
    d_theta = np.rad2deg(np.abs(res.z[:, THETA] - ys[:, THETA]))
    assert d_theta.max() < 0.02
    assert np.max(np.abs(res.contact.h - ys[:, hc.H])) < 1e-6
    assert res.contact.h.max() > 1e-4  # a real flight, a few tenths of a mm
    dt, h_s = 1e-3, 0.25e-3
    changes = np.flatnonzero(np.diff(res.contact.mode)) + 1  # first sample of each new mode
    for (t_event, _), k in zip(events[:4], changes[:4], strict=True):
        assert t_event - 1e-12 <= res.t[k] <= t_event + dt + h_s
    assert [int(m) for m in res.contact.mode[changes[:4]]] == [SLIDE, FLIGHT, -SLIDE, STICK]


def test_the_switching_error_is_first_order_in_the_substep(motor_side, reference):
    """32 substeps instead of 4: the error to the reference falls by more than 3 (first order: 8 at best, less
    where an event happens to sit just before a coarse step's grid point)."""
    ctrl, ys, _ = reference
    errs = [np.max(np.abs(_contact_run(motor_side, ctrl, substeps=n).z[:, THETA] - ys[:, THETA])) for n in (4, 32)]
    assert errs[1] < errs[0] / 3


# --------------------------------------------------------------------------- #
# 3. where contact holds                                                       #
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("surface", ["no_slip", "ice"])
def test_where_contact_holds_the_contact_run_is_the_two_sided_run(geared, surface):
    """``geared`` RW LQR from 10 deg (N >= 440 N, |F|/N <= 0.08 on no-slip): the same trajectory and loads to
    rounding over 10 s (measured: 1e-14 in the states; tolerance 1e-11 absolute, 1e-11 relative on N; the two
    differ only in how the same equations are arranged)."""
    ctrl = _lqr(geared, "geared", "reaction_wheel")
    cfg = SimConfig(duration_s=10.0)
    a = simulate(geared, get_surface(surface), ctrl, initial_state(10.0), cfg)
    b = simulate(geared, get_surface(surface), ctrl, initial_state(10.0), cfg, contact=Contact(MU))
    assert a.meta["loop"] == "compiled" and b.meta["loop"] == "compiled"
    assert np.all(b.contact.mode == (STICK if surface == "no_slip" else SLIDE)) and np.all(b.contact.h == 0.0)
    np.testing.assert_allclose(b.z, a.z, rtol=0, atol=1e-11)
    np.testing.assert_allclose(b.normal_force, a.normal_force, rtol=1e-11)
    np.testing.assert_allclose(b.mu, a.mu, rtol=0, atol=1e-11)
    assert np.ptp(a.normal_force) > 10 and np.max(np.abs(a.z[:, THETA])) > 0.1  # the run does something


def test_contact_none_is_the_paper_model_unchanged(geared):
    """``contact=None`` (the default) takes the compiled two-sided loop: identical arrays."""
    ctrl = _lqr(geared, "geared", "baseline")
    cfg = SimConfig(duration_s=1.0)
    a = simulate(geared, get_surface("no_slip"), ctrl, initial_state(10.0), cfg)
    b = simulate(geared, get_surface("no_slip"), ctrl, initial_state(10.0), cfg, contact=None)
    np.testing.assert_array_equal(a.z, b.z)
    assert b.contact is None and "contact" not in b.meta


# --------------------------------------------------------------------------- #
# 4. invariants                                                                #
# --------------------------------------------------------------------------- #


def test_flight_conserves_horizontal_momentum_and_falls_freely(motor_side, rng):
    """In flight, with any currents: m_T x_dot + a c theta_dot constant, m_T h_dot - a s theta_dot falls at
    m_T g (RK4 on a nonlinear invariant: 1e-9 relative over a period)."""
    surf = get_surface("no_slip")
    step = period_function(motor_side, surf, Contact(MU), 1e-3, 4, None, False)
    for _ in range(20):
        q = _random_q(rng, motor_side, airborne=True)
        q[hc.H], q[hc.H_DOT] = 0.05, 1.0  # rises through the whole period
        u = rng.uniform(-5, 5, size=2)
        q1, mode = step(q, float(FLIGHT), u)
        q1 = np.asarray(q1, float).ravel()
        assert int(mode) == FLIGHT and q1[hc.H] > 0
        p0, p1 = horizontal_momentum(motor_side, q), horizontal_momentum(motor_side, q1)
        assert p1 == pytest.approx(p0, rel=1e-9, abs=1e-9)
        v0, v1 = hc.vertical_momentum(motor_side, q), hc.vertical_momentum(motor_side, q1)
        assert v1 - v0 == pytest.approx(-motor_side.m_T * motor_side.g * 1e-3, rel=1e-7)
        assert abs(q1[THETA_DOT] - q[THETA_DOT]) > 1e-3  # the motors act on the body


def test_flight_in_the_closed_loop(motor_side, reference):
    """The run's own flight periods: horizontal momentum unchanged, vertical momentum down by m_T g dt."""
    ctrl, _, _ = reference
    res = _contact_run(motor_side, ctrl, duration=0.06)
    q = np.vstack([res.z.T, res.contact.h, res.contact.h_dot])
    fly = np.flatnonzero((res.contact.mode[:-1] == FLIGHT) & (res.contact.mode[1:] == FLIGHT))
    assert fly.size >= 15
    ph, pv = horizontal_momentum(motor_side, q), hc.vertical_momentum(motor_side, q)
    np.testing.assert_allclose(ph[fly + 1] - ph[fly], 0.0, atol=1e-9)
    np.testing.assert_allclose(pv[fly + 1] - pv[fly], -motor_side.m_T * motor_side.g * 1e-3, rtol=1e-6)
    assert np.all(res.normal_force[res.contact.mode == FLIGHT] == 0.0)


def test_a_push_changes_the_momentum_by_its_impulse_through_flight(motor_side):
    """Frictionless ground with the contact: the only horizontal force is the push, wheels on the ground or not."""
    pushes = (Push(0.05, 8.0), Push(0.31, -3.0, 0.05))
    ctrl = _lqr(motor_side, "motor_side", "baseline", HIGH_GAIN["baseline"])
    res = _contact_run(motor_side, ctrl, "frictionless", 0.6, pushes=pushes)
    pm = horizontal_momentum(motor_side, res.z.T)
    assert np.any(res.contact.mode == FLIGHT) and np.any(res.f_push != 0)
    assert pm[-1] - pm[0] == pytest.approx(5.0, abs=1e-6)


def test_the_drive_limit_works_with_the_contact(motor_side, reference):
    """The supply-voltage window holds on the applied currents, and the back-EMF caps the wheel speed relative to
    the body near the no-load speed (2 rad/s under motor_side) where the run without it spins ten times faster."""
    ctrl, _, _ = reference
    drive = drive_for("motor_side")
    a = _contact_run(motor_side, ctrl, duration=0.5)
    b = _contact_run(motor_side, ctrl, duration=0.5, drive=drive)
    w_a, w_b = (np.abs(r.z[:, PHI_DOT] - r.z[:, THETA_DOT]) for r in (a, b))
    lo, hi = current_window(drive, b.z[:, PHI_DOT] - b.z[:, THETA_DOT])
    assert np.all(b.u[:, 0] <= hi + 1e-12) and np.all(b.u[:, 0] >= lo - 1e-12)
    assert w_b.max() < 1.01 * drive.no_load_speed() and w_a.max() > 5 * drive.no_load_speed()
    assert b.meta["drive"]["supply_V"] == drive.supply_V


# --------------------------------------------------------------------------- #
# records and errors                                                           #
# --------------------------------------------------------------------------- #


def test_a_contact_run_records_height_mode_and_its_loads(motor_side, reference, tmp_path):
    ctrl, _, _ = reference
    res = _contact_run(motor_side, ctrl, duration=0.2)
    assert set(np.unique(res.contact.mode)) <= {STICK, SLIDE, -SLIDE, FLIGHT}
    assert res.normal_force.min() >= 0.0 and np.all(np.abs(res.mu) <= MU * (1 + 1e-9))
    assert np.all(res.contact.h >= 0.0) and res.meta["contact"] == Contact(MU).record()
    path = tmp_path / "run.npz"
    res.save_npz(str(path))
    data = np.load(path)
    np.testing.assert_array_equal(data["contact_mode"], res.contact.mode)
    np.testing.assert_array_equal(data["contact_h_m"], res.contact.h)


def test_the_contact_needs_rk4_and_ground(geared):
    ctrl = _lqr(geared, "geared", "reaction_wheel")
    with pytest.raises(ValueError, match="rk4"):
        simulate(geared, get_surface("no_slip"), ctrl, initial_state(5.0), SimConfig(duration_s=0.1,
                 integrator="cvodes"), contact=Contact())
    with pytest.raises(ValueError, match="rig"):
        simulate(geared, get_surface("rig"), ctrl, initial_state(5.0), SimConfig(duration_s=0.1), contact=Contact())
    with pytest.raises(TypeError, match="Contact"):
        simulate(geared, get_surface("ice"), ctrl, initial_state(5.0), SimConfig(duration_s=0.1), contact=1.0)
    with pytest.raises(ValueError, match="mu_max"):
        Contact(mu_max=0.0)
    with pytest.raises(ValueError, match="restitution"):
        Contact(restitution=1.5)
    assert dataclasses.replace(Contact(), mu_max=0.5).mu_max == 0.5


# --------------------------------------------------------------------------- #
# 5. the compiled contact loop                                                 #
# --------------------------------------------------------------------------- #


class _AsWritten(LinearStateFeedback):
    """The same gain, run by the Python loop (a subclass of a linear controller runs as written)."""


def test_the_compiled_contact_loop_is_the_python_loop(motor_side):
    """``motor_side`` baseline from 10 deg on no-slip (it slides at 8 ms, flies 14-37 ms, sticks again): the compiled
    loop and the Python loop run the same period function; only where ``G z`` is evaluated differs, so they agree
    to rounding (measured 2e-14 in the states; tolerance 1e-9) with the same modes, sample for sample."""
    ctrl = _lqr(motor_side, "motor_side", "baseline", HIGH_GAIN["baseline"])
    cfg = SimConfig(duration_s=1.0)
    a = simulate(motor_side, get_surface("no_slip"), ctrl, initial_state(10.0), cfg, contact=Contact(MU))
    b = simulate(motor_side, get_surface("no_slip"), _AsWritten(ctrl.name, ctrl.gain), initial_state(10.0), cfg,
                 contact=Contact(MU))
    assert a.meta["loop"] == "compiled" and b.meta["loop"] == "python"
    np.testing.assert_allclose(a.z, b.z, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.contact.h, b.contact.h, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.contact.mode, b.contact.mode)
    assert set(np.unique(a.contact.mode)) >= {STICK, FLIGHT} and a.validity.flight_time_s > 0.01


def test_one_compiled_contact_loop_serves_every_plant_and_drive_of_a_structure(geared, motor_side):
    """The plant's and the drive's numbers are inputs: ``geared`` and ``motor_side`` with their own back-EMF share
    the compiled function, and each run is the Python loop's (with its own numbers, not the other's).  The RW
    controller: motor_side's low-friction design on frictionless ground with its back-EMF amplifies a rounding
    difference about tenfold per period (1e-15 to 1e-6 in ten periods), which would test the loop's stability, not
    the compiled function."""
    from twr.simulate.step import contact_loop_chunk

    cfg = SimConfig(duration_s=0.3)
    fns = {id(contact_loop_chunk(p, get_surface("frictionless"), Contact(MU), cfg, drive_for(n)))
           for n, p in (("geared", geared), ("motor_side", motor_side))}
    assert len(fns) == 1
    for name, p in (("geared", geared), ("motor_side", motor_side)):
        ctrl = _lqr(p, name, "reaction_wheel")
        runs = [simulate(p, get_surface("frictionless"), c, initial_state(10.0), cfg, contact=Contact(MU),
                         drive=drive_for(name)) for c in (ctrl, _AsWritten(ctrl.name, ctrl.gain))]
        assert [r.meta["loop"] for r in runs] == ["compiled", "python"]
        np.testing.assert_allclose(runs[0].z, runs[1].z, rtol=0, atol=1e-9)
    slow = simulate(motor_side, get_surface("frictionless"), _lqr(motor_side, "motor_side", "low_friction"),
                    initial_state(10.0), cfg, contact=Contact(MU), drive=drive_for("motor_side"))
    w_rel = np.abs(slow.z[:, PHI_DOT] - slow.z[:, THETA_DOT])
    assert np.max(w_rel) <= drive_for("motor_side").no_load_speed() * (1 + 1e-6)  # its own back-EMF binds
