"""Named readings of the paper's actuator numbers.

Taken literally, Table 1 gives 1.5 N m/A x 5 A = 7.5 N m of drive torque and
0.75 N m/A x 5 A = 3.75 N m of reaction-wheel (RW) torque.  That cannot
reproduce Sec. 4: holding 10 deg on a no-slip surface needs about 8.1 N m, on a
frictionless one more than ``a g sin(10 deg)`` = 14.6 N m, and the RW is said to
"source an additional 30 N m".  Sec. 5.1 mentions a drive gear ratio of 24, and
30 N m = 8 x 3.75 N m.  An :class:`Interpretation` makes every such choice
explicit; :func:`resolve` turns it and :class:`~twr.params.RobotParams` into the
:class:`~twr.params.PlantParams` that the models use.

The readings:

- ``literal``: Table 1 as printed, one drive actuator (7.5 N m, 3.75 N m).
- ``geared``: the drive constant already at the wheel (two motors, 15 N m), the
  RW constant times 8 (30 N m): the two rows read by two conventions.
- ``geared_lossless``: ``geared`` without gear friction (a sensitivity case).
- ``motor_side``: one convention for both rows: each K_t is the motor's own
  constant, times the gear ratio (24 for the drive, Sec. 5.1; 8 for the RW,
  from Sec. 4.1's 30 N m), K_f at the output for both, two drive motors (one
  per wheel of the Segway p133 base): 360 N m and 30 N m peak.  It differs from
  ``geared`` in the drive gear ratio only.

Eq. 3's friction term ``K_f omega`` has two more textual readings, each a named
reading over ``geared`` (the torque reading whose runs stay within contact and
back-EMF limits):

- ``geared_absolute``: ``omega`` is "the wheel angular velocity" as printed, the
  absolute speed of the wheel (and of the RW), not its speed relative to the body;
- ``geared_kf_once``: Table 1's ``K_f,M`` is listed once under "Wheel Section
  Parameters", like ``m_W`` and ``I_W`` (which Eq. 5 uses for the whole wheel
  section), so it is the whole drive's friction, not one of two gear trains
  (1.4 N m s/rad, not 2 x 1.4);
- ``geared_absolute_kf_once``: both (Eq. 3 and Table 1's friction row as printed).

The same variants of ``motor_side`` are not named readings: its drive stops at its
back-EMF no-load speed of 2 rad/s (:func:`twr.rig.voltage_motor.drive_for`), set by
its torque constant alone, which no reading of the friction term changes (a friction
reading can only add load), and ``literal``'s 7.5 N m cannot hold 10 deg on no-slip
ground whatever the friction (8.1 N m needed at rest, where gear friction is zero).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from twr.params import TABLE_1, FrictionSpeed, ParameterError, PlantParams, RobotParams

__all__ = [
    "Interpretation",
    "LITERAL",
    "GEARED",
    "GEARED_LOSSLESS",
    "MOTOR_SIDE",
    "GEARED_ABSOLUTE",
    "GEARED_KF_ONCE",
    "GEARED_ABSOLUTE_KF_ONCE",
    "DRIVE_GEAR_RATIO",
    "RW_GEAR_RATIO",
    "INTERPRETATIONS",
    "MAIN",
    "get_interpretation",
    "resolve",
]

DRIVE_GEAR_RATIO = 24.0
"""Sec. 5.1: "The high gear ratio of 24 in the drive wheels"."""

RW_GEAR_RATIO = 8.0
"""The RW ratio that gives Sec. 4.1's "additional 30 N m": 30 N m / (0.75 N m/A x 5 A)."""


@dataclass(frozen=True)
class Interpretation:
    """One reading of the paper's actuator and wheel numbers.

    Parameters
    ----------
    name
        Identifier used in studies, tables and file names.
    drive_gear_ratio
        Factor between Table 1's ``K_t,M`` and the torque at a wheel.
    rw_gear_ratio
        Factor between Table 1's ``K_t,R`` and the torque on the RW.
    n_drive_motors
        Number of drive motors, each with Table 1's torque constant, current
        limit and gear friction (torque and friction add up).
    friction_speed
        ``"relative"``: gear friction acts on the rotor speed relative to the
        body (``phi_dot - theta_dot``, ``omega - theta_dot``); physically a
        gearbox dissipates on its relative speed.  ``"absolute"``: Eq. 3 as
        printed, on the absolute wheel speed ``phi_dot`` / RW speed ``omega``.
    wheel_values_per_wheel
        ``True`` if Table 1's ``m_W`` and ``I_W`` are for one wheel, so the
        wheel section has twice those values; ``False`` if they already describe
        the whole wheel section (both wheels), as the "Wheel Section" heading
        and Eq. 5 suggest.
    gear_friction_scale
        Factor on Table 1's gear friction constants ``K_f`` (1: as printed;
        0: a lossless-gear sensitivity case).
    drive_friction_per_motor
        ``True``: Table 1's ``K_f,M`` is one drive gear train's, so the drive's
        friction is ``n_drive_motors`` times it (like its torque); ``False``: it is
        the whole drive's (the wheel section's, as Table 1 lists it), counted once.
    rationale
        One sentence per choice, printed in the report.
    """

    name: str
    drive_gear_ratio: float
    rw_gear_ratio: float
    n_drive_motors: int
    friction_speed: FrictionSpeed
    wheel_values_per_wheel: bool
    gear_friction_scale: float = 1.0
    drive_friction_per_motor: bool = True
    rationale: dict[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in ("drive_gear_ratio", "rw_gear_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ParameterError(f"Interpretation.{name} must be > 0, got {value!r}")
        if not (isinstance(self.n_drive_motors, int) and self.n_drive_motors >= 1):
            raise ParameterError(f"Interpretation.n_drive_motors must be an integer >= 1, got {self.n_drive_motors!r}")
        if self.friction_speed not in ("relative", "absolute"):
            raise ParameterError(
                f"Interpretation.friction_speed must be 'relative' or 'absolute', got {self.friction_speed!r}"
            )
        if not (isinstance(self.gear_friction_scale, (int, float)) and self.gear_friction_scale >= 0):
            raise ParameterError(f"Interpretation.gear_friction_scale must be >= 0, got {self.gear_friction_scale!r}")
        if not isinstance(self.drive_friction_per_motor, bool):
            raise ParameterError(
                f"Interpretation.drive_friction_per_motor must be True or False, got {self.drive_friction_per_motor!r}"
            )

    def choices(self) -> dict[str, object]:
        """The choices as a flat mapping (for tables and metadata)."""
        return {
            "drive_gear_ratio": self.drive_gear_ratio,
            "rw_gear_ratio": self.rw_gear_ratio,
            "n_drive_motors": self.n_drive_motors,
            "friction_speed": self.friction_speed,
            "wheel_values_per_wheel": self.wheel_values_per_wheel,
            "gear_friction_scale": self.gear_friction_scale,
            "drive_friction_per_motor": self.drive_friction_per_motor,
        }


LITERAL = Interpretation(
    name="literal",
    drive_gear_ratio=1.0,
    rw_gear_ratio=1.0,
    n_drive_motors=1,
    friction_speed="absolute",
    wheel_values_per_wheel=False,
    rationale={
        "drive_gear_ratio": "Table 1 taken as printed: K_t,M is the torque constant at the wheels.",
        "rw_gear_ratio": "Table 1 taken as printed: K_t,R is the torque constant at the RW (3.75 N m peak).",
        "n_drive_motors": "One drive actuator with Table 1's constants (7.5 N m peak).",
        "friction_speed": "Eq. 3 as printed: T = K_t u - K_f omega with omega the absolute wheel speed.",
        "wheel_values_per_wheel": "m_W, I_W are for the 'wheel section' (both wheels), as in Eq. 5.",
        "gear_friction_scale": "1: Table 1's K_f as printed.",
        "drive_friction_per_motor": "One drive actuator: Table 1's K_f,M is its friction (counted once either way).",
    },
)

GEARED = Interpretation(
    name="geared",
    drive_gear_ratio=1.0,
    rw_gear_ratio=RW_GEAR_RATIO,
    n_drive_motors=2,
    friction_speed="relative",
    wheel_values_per_wheel=False,
    rationale={
        "drive_gear_ratio": (
            "K_t,M = 1.5 N m/A is read as the constant at the wheel: it equals the ratio 24 of Sec. 5.1 "
            "times 0.0625 N m/A, a typical torque constant of the Segway's hub motor, so the 24 is already in it."
        ),
        "rw_gear_ratio": "8, so that the RW sources the 'additional 30 N m' of Sec. 4.1 (8 x 0.75 N m/A x 5 A).",
        "n_drive_motors": "Two drive motors, one per wheel (the robot is built on a Segway p133 HT): 15 N m peak.",
        "friction_speed": "Gear friction acts on the rotor speed relative to the body, where the gears turn.",
        "wheel_values_per_wheel": "m_W, I_W are for the 'wheel section' (both wheels), as in Eq. 5.",
        "gear_friction_scale": "1: Table 1's K_f as printed (per gear train; two drive trains).",
        "drive_friction_per_motor": (
            "Table 1's K_f,M is one gear train's, like K_t,M one motor's: two drive trains give 2 x 1.4 = "
            "2.8 N m s/rad."
        ),
    },
)

GEARED_LOSSLESS = Interpretation(
    name="geared_lossless",
    drive_gear_ratio=GEARED.drive_gear_ratio,
    rw_gear_ratio=GEARED.rw_gear_ratio,
    n_drive_motors=GEARED.n_drive_motors,
    friction_speed=GEARED.friction_speed,
    wheel_values_per_wheel=GEARED.wheel_values_per_wheel,
    gear_friction_scale=0.0,
    rationale=dict(
        GEARED.rationale,
        gear_friction_scale=(
            "Sensitivity case: 'geared' without gear friction. Gear friction caps the speed, and so the reaction "
            "impulse, of a free-spinning wheel; this case shows which results hinge on it."
        ),
    ),
)

MOTOR_SIDE = Interpretation(
    name="motor_side",
    drive_gear_ratio=DRIVE_GEAR_RATIO,
    rw_gear_ratio=RW_GEAR_RATIO,
    n_drive_motors=2,
    friction_speed="relative",
    wheel_values_per_wheel=False,
    rationale={
        "drive_gear_ratio": (
            "One convention for both actuator rows of Table 1: K_t is the motor's own constant, multiplied by the "
            "gear ratio to give the torque at the output. The drive ratio is the 24 of Sec. 5.1: 1.5 x 24 = "
            "36 N m/A per wheel. (Sec. 5.1 also blames this ratio for the drive's back-EMF limit on the rig, which "
            "this reading's large output constant makes plausible.)"
        ),
        "rw_gear_ratio": (
            "8, the only ratio that gives Sec. 4.1's 'additional 30 N m' (8 x 0.75 N m/A x 5 A), read by the same "
            "convention as the drive row (the paper states no RW ratio; 30 N m calibrates it)."
        ),
        "n_drive_motors": (
            "Two drive motors, one per wheel: the chassis and drive wheels are a Segway p133 HT's (Sec. 5), which "
            "has one motor per wheel. Table 1 has one K_t,M row because the two motors are identical: the row, like "
            "the single RW row, gives one motor's constants (and its +-5 A demand), so the planar model's drive is "
            "2 x 36 N m/A x 5 A = 360 N m peak at the wheels. The gear friction is read per gear train in the same "
            "way (2 x 1.4 = 2.8 N m s/rad), as 'geared' reads it."
        ),
        "friction_speed": "Gear friction acts on the rotor speed relative to the body, where the gears turn.",
        "wheel_values_per_wheel": "m_W, I_W are for the 'wheel section' (both wheels), as in Eq. 5.",
        "gear_friction_scale": (
            "1: Table 1's K_f as printed, at the output (Eq. 3 multiplies it by the wheel or RW speed), for both "
            "actuators, as 'geared' takes it for the RW."
        ),
        "drive_friction_per_motor": (
            "Per gear train, as the K_t,M row is per motor: two drive trains give 2 x 1.4 = 2.8 N m s/rad."
        ),
    },
)

_ABSOLUTE_WHY = (
    "Eq. 3 as printed: 'omega is the wheel angular velocity', the absolute speed of the wheel (phi_dot) and of the "
    "RW (omega), not the speed relative to the body at which the gears turn. Physically a gearbox dissipates on "
    "its relative speed; the text does not say so."
)
_ONCE_WHY = (
    "Table 1 lists K_f,M once, under 'Wheel Section Parameters' beside m_W and I_W, which Eq. 5 uses for the whole "
    "wheel section (both wheels): read the same way, 1.4 N m s/rad is the whole drive's friction, not one of two "
    "gear trains (the torque constant stays per motor: two motors, 15 N m)."
)

GEARED_ABSOLUTE = Interpretation(
    name="geared_absolute",
    drive_gear_ratio=GEARED.drive_gear_ratio,
    rw_gear_ratio=GEARED.rw_gear_ratio,
    n_drive_motors=GEARED.n_drive_motors,
    friction_speed="absolute",
    wheel_values_per_wheel=GEARED.wheel_values_per_wheel,
    rationale=dict(GEARED.rationale, friction_speed=_ABSOLUTE_WHY),
)

GEARED_KF_ONCE = Interpretation(
    name="geared_kf_once",
    drive_gear_ratio=GEARED.drive_gear_ratio,
    rw_gear_ratio=GEARED.rw_gear_ratio,
    n_drive_motors=GEARED.n_drive_motors,
    friction_speed=GEARED.friction_speed,
    wheel_values_per_wheel=GEARED.wheel_values_per_wheel,
    drive_friction_per_motor=False,
    rationale=dict(
        GEARED.rationale,
        drive_friction_per_motor=_ONCE_WHY,
        gear_friction_scale="1: Table 1's K_f as printed, counted once for the drive.",
    ),
)

GEARED_ABSOLUTE_KF_ONCE = Interpretation(
    name="geared_absolute_kf_once",
    drive_gear_ratio=GEARED.drive_gear_ratio,
    rw_gear_ratio=GEARED.rw_gear_ratio,
    n_drive_motors=GEARED.n_drive_motors,
    friction_speed="absolute",
    wheel_values_per_wheel=GEARED.wheel_values_per_wheel,
    drive_friction_per_motor=False,
    rationale=dict(GEARED_KF_ONCE.rationale, friction_speed=_ABSOLUTE_WHY),
)

INTERPRETATIONS: dict[str, Interpretation] = {
    i.name: i
    for i in (LITERAL, GEARED, GEARED_LOSSLESS, MOTOR_SIDE, GEARED_ABSOLUTE, GEARED_KF_ONCE, GEARED_ABSOLUTE_KF_ONCE)
}

MAIN = "geared"
"""The reference plant of every study beyond the reproduction (the NMPC, LMI, robustness and traction studies).

Fixed here, written by nothing at run time: ``geared`` is the interpretation whose Sec. 4 runs keep their wheels
on the ground and their drive within its back-EMF limit (the reproduction's report shows it run by run)."""


def get_interpretation(name: str) -> Interpretation:
    """Look up a named interpretation; unknown names list the known ones."""
    try:
        return INTERPRETATIONS[name]
    except KeyError:
        raise KeyError(f"unknown interpretation {name!r}; known: {sorted(INTERPRETATIONS)}") from None


def resolve(interpretation: Interpretation | str, robot: RobotParams = TABLE_1) -> PlantParams:
    """Combine Table 1 values and an interpretation into plant parameters.

    Gear friction ``K_f`` is taken at the output (Eq. 3 multiplies it by the
    wheel speed), so a gear ratio scales the torque constant only; the drive's is
    ``n_drive_motors`` times Table 1's ``K_f,M`` when it is per motor
    (:attr:`Interpretation.drive_friction_per_motor`), once otherwise.
    """
    interp = get_interpretation(interpretation) if isinstance(interpretation, str) else interpretation
    wheels = 2.0 if interp.wheel_values_per_wheel else 1.0
    n = interp.n_drive_motors
    return PlantParams(
        m_P=robot.m_P,
        I_P=robot.I_P,
        c_P=robot.c_P,
        m_W=wheels * robot.m_W,
        I_W=wheels * robot.I_W,
        r=robot.r,
        I_R=robot.I_R,
        g=robot.g,
        k_drive=n * interp.drive_gear_ratio * robot.K_tM,
        b_drive=(n if interp.drive_friction_per_motor else 1) * robot.K_fM * interp.gear_friction_scale,
        i_max_drive=robot.i_max_M,
        k_rw=interp.rw_gear_ratio * robot.K_tR,
        b_rw=robot.K_fR * interp.gear_friction_scale,
        i_max_rw=robot.i_max_R,
        friction_speed=interp.friction_speed,
    )
