"""Helpers shared by the ODrive transport tests (ASCII over a pty, USB against a fake attribute tree)."""

from __future__ import annotations

import time

from scooplab.hw import odrive_enums as E

SLACK_S = 1.0
"""How late a deadline may fire, or a poll see its change, on a loaded 2-core machine and still count as kept.
CI saw a 50 ms deadline fire after 377 ms (a slack of 0.15 s failed; the suite runs serially there). Every bound
that uses it still tells a kept deadline from what it guards against: a silent board that blocks for a minute, or a
reply that comes only after the deadline plus this slack."""


def arm(axis, bandwidth=20.0):
    """An axis of either transport into closed loop, position filter on."""
    axis.set_input_mode(E.INPUT_MODE_POS_FILTER)
    axis.set_gains(vel_gain=1.0)
    axis.set_input_filter_bandwidth(bandwidth)
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)


def wait_for(predicate, timeout_s):
    """Poll `predicate` every 5 ms until it holds or `timeout_s` passes; its last value."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()
