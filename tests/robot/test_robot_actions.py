"""Action mapping: discrete ids and continuous twists to (v, omega), and unicycle inverse kinematics."""

import math

import numpy as np
import pytest

from mjsocial.constants import CONTROL_DT, FORWARD_STEP, TURN_ANGLE_DEG
from mjsocial.robot import (
    OMEGA_MAX, V_MAX, DiscreteAction, continuous_twist, discrete_twist, wheel_speeds,
)


def test_discrete_twists_in_habitat_order():
    assert [a.name for a in DiscreteAction] == ["STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT"]
    turn = math.radians(TURN_ANGLE_DEG) / CONTROL_DT
    assert discrete_twist(0) == (0.0, 0.0)
    assert discrete_twist(1) == (FORWARD_STEP / CONTROL_DT, 0.0)
    assert discrete_twist(np.int64(2)) == (0.0, turn)
    assert discrete_twist(np.array(3)) == (0.0, -turn)
    assert discrete_twist(DiscreteAction.TURN_LEFT) == (0.0, turn)


@pytest.mark.parametrize("bad", [4, -1, 1.0, 1.5, True, "1", None, np.array([1, 2]), np.nan])
def test_discrete_bad_input_names_the_value(bad):
    with pytest.raises(ValueError, match="discrete action"):
        discrete_twist(bad)
    with pytest.raises(ValueError, match="4|-1|1.0|1.5|True|'1'|None|array|nan"):
        discrete_twist(bad)


def test_continuous_twist_accepts_bounds():
    assert continuous_twist([V_MAX, -OMEGA_MAX]) == (V_MAX, -OMEGA_MAX)
    assert continuous_twist(np.array([-0.3, 0.2], np.float32)) == pytest.approx((-0.3, 0.2))


@pytest.mark.parametrize("bad, match", [
    ([np.nan, 0.0], "v must be finite.*nan"),
    ([0.0, np.inf], "omega must be finite.*inf"),
    ([0.0, np.nan], "omega must be finite.*nan"),
    ([V_MAX + 1e-6, 0.0], "v must be .*1.000001"),
    ([0.0, -OMEGA_MAX - 0.1], "omega must be .*-1.6"),
    ([1.0], r"shape \(2,\).*\(1,\)"),
    ([[0.1, 0.2]], r"shape \(2,\).*\(1, 2\)"),
    (0.5, r"shape \(2,\)"),
    (["a", "b"], "must be real numbers.*dtype <U1"),
    (["0.5", "0.1"], "must be real numbers.*dtype <U3"),    # numeric strings are not parsed
    ([True, False], "must be real numbers.*dtype bool"),
    (np.array([0.5 + 0j, 0.1 + 0.7j]), "must be real numbers.*dtype complex128"),
    ([0.5, None], "must be real numbers.*dtype object"),
])
def test_continuous_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        continuous_twist(bad)


def test_unicycle_inverse_kinematics():
    r, b = 0.1, 0.3
    assert wheel_speeds(1.0, 0.0, r, b) == pytest.approx((10.0, 10.0))
    left, right = wheel_speeds(0.0, 1.0, r, b)
    assert (left, right) == pytest.approx((-1.5, 1.5))        # CCW: right wheel forward
    left, right = wheel_speeds(0.4, -0.8, r, b)
    assert (r * (left + right) / 2, r * (right - left) / b) == pytest.approx((0.4, -0.8))
