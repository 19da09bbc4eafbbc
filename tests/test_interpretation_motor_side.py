"""The motor-side reading of Table 1: one convention for both actuator rows."""

from __future__ import annotations

import dataclasses

import pytest

from twr.interpretation import DRIVE_GEAR_RATIO, INTERPRETATIONS, MOTOR_SIDE, RW_GEAR_RATIO, resolve
from twr.params import TABLE_1


def test_motor_side_torques_and_friction():
    p = resolve("motor_side")
    assert p.k_drive == pytest.approx(2 * 24 * 1.5)  # two motors, ratio 24 (Sec. 5.1), Table 1's K_t,M
    assert p.max_drive_torque == pytest.approx(360.0)
    assert p.max_rw_torque == pytest.approx(30.0)  # Sec. 4.1: "an additional 30 N m"
    assert p.b_drive == pytest.approx(2 * 1.4)  # K_f at the output, per gear train
    assert p.b_rw == pytest.approx(0.7)
    assert p.friction_speed == "relative"
    assert (p.m_W, p.I_W) == (TABLE_1.m_W, TABLE_1.I_W)


def test_one_convention_for_both_rows():
    """Each output constant is (motors) x (gear ratio) x (Table 1's K_t); each friction is (trains) x K_f."""
    it, p = MOTOR_SIDE, resolve(MOTOR_SIDE)
    assert p.k_drive / (it.n_drive_motors * TABLE_1.K_tM) == pytest.approx(DRIVE_GEAR_RATIO)
    assert p.k_rw / (1 * TABLE_1.K_tR) == pytest.approx(RW_GEAR_RATIO)
    assert p.b_drive / (it.n_drive_motors * TABLE_1.K_fM) == pytest.approx(1.0)
    assert p.b_rw / TABLE_1.K_fR == pytest.approx(1.0)
    assert p.i_max_drive == TABLE_1.i_max_M and p.i_max_rw == TABLE_1.i_max_R


def test_motor_side_differs_from_geared_in_the_drive_ratio_only():
    g, m = resolve("geared"), resolve("motor_side")
    assert dataclasses.replace(m, k_drive=g.k_drive) == g
    assert m.k_drive == pytest.approx(DRIVE_GEAR_RATIO * g.k_drive)


def test_existing_readings_keep_their_names_and_every_choice_has_a_reason():
    assert {"literal", "geared", "geared_lossless", "motor_side"} <= set(INTERPRETATIONS)
    for it in INTERPRETATIONS.values():
        assert set(it.rationale) == set(it.choices()), it.name
