"""Robot actions: discrete habitat-style moves and continuous (v, omega) twists.

Both kinds become a robot-frame twist ``(v [m/s] forward, omega [rad/s] counter-clockwise)``, the target of
one control step (``CONTROL_DT`` = 0.25 s). The task ramps the commands to it from the last step's target
twist (`twist_ramp`, one twist per physics step) and turns each into wheel angular velocities by unicycle
inverse kinematics (`mjsocial.robot.model.wheel_speeds`, through `Robot.controls`); `Robot.set_twist`
instead holds one twist until changed.

Discrete (habitat PointNav order):

====  ==============  ==============================================  ==========================
 id   name            target twist of the control step                nominal motion
====  ==============  ==============================================  ==========================
 0    STOP            (0, 0)                                          brakes to rest
 1    MOVE_FORWARD    (FORWARD_STEP / CONTROL_DT, 0) = (1 m/s, 0)     0.25 m forward
 2    TURN_LEFT       (0, +TURN_ANGLE / CONTROL_DT) = (0, 0.698)      10 deg CCW
 3    TURN_RIGHT      (0, -TURN_ANGLE / CONTROL_DT)                   10 deg CW
====  ==============  ==============================================  ==========================

The robot has inertia: its wheel commands ramp at `WHEEL_ACCELERATION` (3 m/s²; `TURN_ACCELERATION`
2 m/s² for the turning share), so a step's motion runs into the next one. A FORWARD step from rest has
covered 0.10 m when it ends, at 0.75 m/s; followed by STOP it has moved 0.246 m when that step ends and
0.248 m at rest, and a run of FORWARD steps moves 0.2495 m per step, 0.15 m behind the commands after the
first and 0.16 m after twenty (the wheels slip about 0.2 %). A TURN from rest has turned 8.8° when it ends
and 9.85° at rest. Covering 0.25 m within the one step from rest would take 16 m/s², past the ~10 m/s²
(friction coefficient ~1 times g) that wheels on a floor can push with. Calibration: ``tests/robot`` and
the task's own steps in ``tests/suite/test_socialnav.py``.

Each step's ramp starts from the last step's target, not from where the last ramp's command got to: a
FORWARD from rest ends commanding 0.75 m/s, and the next step's commands start from 1 m/s (a FORWARD) or
0.95 m/s (a STOP), a jump the servos' 7 N m torque limit smooths. A STOP right after a FORWARD from rest
therefore first speeds the robot up, from 0.75 to 0.88 m/s over two physics steps, before it brakes; a
continuous v = +1 then -1 keeps rolling forward through the -1 step. The calibration above counts on it:
ramped from the command reached, a FORWARD then STOP would cover about 0.19 m at 3 m/s², and keeping 0.25 m
would take the ~4 m/s² of the torque limit.

Continuous: an array of shape (2,), ``(v, omega)`` with ``|v| <= V_MAX`` and ``|omega| <= OMEGA_MAX``
(both signs allowed: reversing and turning either way).

Bad input (NaN or inf, out of range, wrong shape or type, unknown discrete id) raises ValueError naming
the value; nothing is clamped.
"""

from __future__ import annotations

import enum
import math
import numbers
import types

import numpy as np

from mjsocial.constants import CONTROL_DT, FORWARD_STEP, TURN_ANGLE_DEG

V_MAX = 1.0                  # m/s, bound on |v| of a continuous action (= the FORWARD speed)
OMEGA_MAX = 1.5              # rad/s, bound on |omega| of a continuous action (~86 deg/s)

FORWARD_SPEED = FORWARD_STEP / CONTROL_DT                    # m/s, twist of MOVE_FORWARD
TURN_RATE = math.radians(TURN_ANGLE_DEG) / CONTROL_DT        # rad/s, twist of TURN_LEFT / TURN_RIGHT


class DiscreteAction(enum.IntEnum):
    """Discrete action ids, in habitat PointNav order."""

    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


NUM_DISCRETE_ACTIONS = len(DiscreteAction)

#: The twist ``(v m/s, omega rad/s)`` each discrete action holds for its control step (read-only).
DISCRETE_TWISTS = types.MappingProxyType({
    DiscreteAction.STOP: (0.0, 0.0),
    DiscreteAction.MOVE_FORWARD: (FORWARD_SPEED, 0.0),
    DiscreteAction.TURN_LEFT: (0.0, TURN_RATE),
    DiscreteAction.TURN_RIGHT: (0.0, -TURN_RATE),
})


def discrete_action(action) -> DiscreteAction:
    """Validate a discrete action: an integer id in 0..3 (a Python or numpy integer, or an array of shape
    () or (1,) holding one), returned as a `DiscreteAction`."""
    a = action
    if isinstance(a, np.ndarray):
        if a.shape not in ((), (1,)):
            raise ValueError(f"discrete action must be a single integer id, got an array of shape {a.shape}: {a!r}")
        a = a.reshape(()).item()
    if isinstance(a, (bool, np.bool_)) or not isinstance(a, numbers.Integral):
        raise ValueError(f"discrete action must be an integer id in 0..{NUM_DISCRETE_ACTIONS - 1}, got {action!r}")
    if not 0 <= int(a) < NUM_DISCRETE_ACTIONS:
        names = ", ".join(f"{m.value} {m.name}" for m in DiscreteAction)
        raise ValueError(f"unknown discrete action {action!r}; valid ids: {names}")
    return DiscreteAction(int(a))


def discrete_twist(action) -> tuple[float, float]:
    """The twist ``(v [m/s], omega [rad/s])`` of discrete action ``action`` (validated by `discrete_action`)."""
    return DISCRETE_TWISTS[discrete_action(action)]


def continuous_twist(action) -> tuple[float, float]:
    """Validate a continuous action ``(v [m/s], omega [rad/s])`` of shape (2,) and return it as floats."""
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"continuous action must be numbers (v, omega), got {action!r}") from exc
    if arr.dtype.kind not in "iuf":   # not bool (kind "b"), complex, strings or objects
        raise ValueError(f"continuous action must be real numbers (v, omega), got dtype {arr.dtype}: {action!r}")
    arr = arr.astype(np.float64)
    if arr.shape != (2,):
        raise ValueError(f"continuous action must have shape (2,) = (v, omega), got shape {arr.shape}: {action!r}")
    v, omega = float(arr[0]), float(arr[1])
    check_twist(v, omega)
    return v, omega


def check_twist(v: float, omega: float) -> None:
    """Raise ValueError unless ``v`` [m/s] and ``omega`` [rad/s] are finite and within the bounds."""
    if not math.isfinite(v) or abs(v) > V_MAX:
        raise ValueError(f"linear velocity v must be finite with |v| <= {V_MAX} m/s, got {v!r}")
    if not math.isfinite(omega) or abs(omega) > OMEGA_MAX:
        raise ValueError(f"angular velocity omega must be finite with |omega| <= {OMEGA_MAX} rad/s, got {omega!r}")
