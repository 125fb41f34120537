"""Controllers of Exercise 2: Braitenberg values by hand, every rule-based state, inf handling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filter_zoo.world.controllers import Braitenberg, Constant, RuleBased

INF = math.inf
W_MAX = math.pi / 4


def test_braitenberg_by_hand():
    # s = [front, front_right, front_left, right, left]; inf -> 3.5.
    u, w = Braitenberg()([1.0, 2.0, 0.5, INF, 0.3])
    # a1 . s + c1 = 2*1 + 0.5*2 + 0.5*0.5 - 2 = 1.25
    assert u == pytest.approx(0.2 * math.tanh(1.25), rel=1e-15)
    # a2 . s + c2 = 0.5*2 - 0.5*0.5 + 0.4*3.5 - 0.4*0.3 = 2.03, read clockwise-positive.
    assert w == pytest.approx(-W_MAX * math.tanh(2.03), rel=1e-15)


def test_braitenberg_literal_turn_sign():
    _, w = Braitenberg(clockwise_turn=False)([1.0, 2.0, 0.5, INF, 0.3])
    assert w == pytest.approx(W_MAX * math.tanh(2.03), rel=1e-15)


def test_braitenberg_open_space_goes_straight_at_full_speed():
    u, w = Braitenberg()([INF] * 5)
    # a1 . s + c1 = 2*3.5 + 0.5*3.5 + 0.5*3.5 - 2 = 8.5; the turn weights cancel.
    assert u == pytest.approx(0.2 * math.tanh(8.5), rel=1e-15)
    assert w == pytest.approx(0.0, abs=1e-15)


def test_braitenberg_turns_away_from_an_obstacle_on_the_right():
    # Right side close: a2 . s = 0.5*0.3 - 0.5*3.5 + 0.4*0.3 - 0.4*3.5 = -2.88.
    u, w = Braitenberg()([3.5, 0.3, 3.5, 0.3, 3.5])
    assert w == pytest.approx(W_MAX * math.tanh(2.88), rel=1e-15)
    assert w > 0  # counter-clockwise: to the left, away from the obstacle
    _, w_mirror = Braitenberg()([3.5, 3.5, 0.3, 3.5, 0.3])
    assert w_mirror == pytest.approx(-w, rel=1e-15)


def test_braitenberg_backs_away_when_very_close_ahead():
    # a1 . s + c1 = 2*0.2 + 0.5*0.3 + 0.5*0.3 - 2 = -1.3
    u, _ = Braitenberg()([0.2, 0.3, 0.3, 1.0, 1.0])
    assert u == pytest.approx(0.2 * math.tanh(-1.3), rel=1e-15)
    assert u < 0


def test_braitenberg_clips_to_its_own_max_range():
    controller = Braitenberg(max_range=1.0)
    assert controller([INF] * 5) == controller([1.0] * 5) == controller([7.0] * 5)


def test_braitenberg_custom_weights_and_beam_count():
    controller = Braitenberg(
        speed_weights=(1.0, 1.0), speed_bias=0.0, turn_weights=(1.0, -1.0), turn_bias=0.5, u_max=1.0, w_max=2.0
    )
    u, w = controller([0.2, 0.1])
    assert u == pytest.approx(math.tanh(0.3), rel=1e-15)
    assert w == pytest.approx(-2.0 * math.tanh(0.6), rel=1e-15)


@pytest.mark.parametrize(
    "ranges, expected",
    [
        # State 1: obstacle ahead; turn toward the freer side (right if right >= left).
        ([0.3, 1.0, 2.0, 1.5, 0.8], (0.2 / 3, -W_MAX)),
        ([0.3, 1.0, 2.0, 0.5, 0.8], (0.2 / 3, W_MAX)),
        ([0.3, 1.0, 2.0, INF, INF], (0.2 / 3, -W_MAX)),  # tie (both clipped to 3.5): right
        ([0.49, 0.2, 0.2, 0.6, INF], (0.2 / 3, W_MAX)),
        # State 2: clear ahead, obstacle on a diagonal; veer toward the freer diagonal.
        ([1.0, 2.0, 0.4, 1.0, 1.0], (0.2 / 3, -W_MAX)),
        ([1.0, 0.4, 2.0, 1.0, 1.0], (0.2 / 3, W_MAX)),
        ([INF, 0.3, INF, 1.0, 1.0], (0.2 / 3, W_MAX)),
        ([0.5, 0.45, 0.45, 0.1, 0.2], (0.2 / 3, -W_MAX)),  # front exactly at the threshold is clear
        # State 3: nothing within 0.5 m ahead or on the diagonals: full speed, straight.
        ([INF] * 5, (0.2, 0.0)),
        ([0.5, 0.5, 0.5, 0.1, 0.1], (0.2, 0.0)),
    ],
)
def test_rule_based_states(ranges, expected):
    u, w = RuleBased()(ranges)
    assert u == pytest.approx(expected[0], rel=1e-15)
    assert w == expected[1]


def test_rule_based_parameters():
    controller = RuleBased(u_max=0.3, w_max=1.0, threshold=1.0)
    assert controller([0.9, 2, 2, 1, 2]) == pytest.approx((0.1, 1.0))
    assert controller([1.0, 2, 2, 1, 2]) == (0.3, 0.0)


def test_constant():
    assert Constant(0.15, -0.2)([0.1] * 5) == (0.15, -0.2)


@pytest.mark.parametrize("controller", [Braitenberg(), RuleBased()])
@pytest.mark.parametrize("ranges", [[1.0] * 4, [[1.0] * 5], [1.0, 1.0, np.nan, 1.0, 1.0]])
def test_bad_ranges_are_rejected(controller, ranges):
    with pytest.raises(ValueError, match="ranges"):
        controller(ranges)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Braitenberg(u_max=-0.1), "controller.u_max"),
        (lambda: Braitenberg(w_max=float("nan")), "controller.w_max"),
        (lambda: Braitenberg(turn_weights=(1.0, 2.0)), "controller.turn_weights"),
        (lambda: Braitenberg(speed_bias=float("inf")), "controller.speed_bias"),
        (lambda: Braitenberg(max_range=0.0), "controller.max_range"),
        (lambda: RuleBased(threshold=-1.0), "controller.threshold"),
        (lambda: RuleBased(u_max=float("nan")), "controller.u_max"),
        (lambda: Constant(u=float("nan")), "controller.u"),
    ],
)
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()
