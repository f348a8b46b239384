"""The speedl profile's measured departures from the ideal UR speedl: a command latency and a faster reversal
(a command against the TCP's motion runs at a declared acceleration), checked against the authors' plot of
the UR10's z speed around a collision (JS-RML/high_speed_scooping media/plot_light/spd.png, digitized by
bench/arm_plot_digitize.py; reasoning in results/paper_a/arm_response.md), and the latency queue's rules."""

from __future__ import annotations

import math
import random

import pytest

from scooplab.hw.arm import SimulatedArm
from scooplab.robots.speedl import UR10_LATENCY_JANUARY_S, UR10_LATENCY_S, UR10_REVERSE_ACC_M_S2, SpeedlProfile

# the run: slam speedl([0, 0, -0.40], 0.40), then at the detection speedl([0, 0, 0.40], acc_slow) with
# acc_slow = 0.40^2 / (2 slow_dist 0.02) = 4 m/s^2
V_SLAM, V_LIFT, A_SLAM, A_LIFT = -0.40, 0.40, 0.40, 4.0
# the plot's samples after the collision line (s, m/s): the solid polyline's corners, read to +-2.7 ms and
# +-0.003 m/s (bench/arm_plot_digitize.py)
SAMPLE_A = (0.0321, -0.395)   # the last one at the slam speed
SAMPLE_B = (0.0868, 0.198)
SAMPLE_C = (0.1413, 0.423)    # the peak, above the lift speed
READ_S, READ_M_S = 0.0027, 0.003
T_DETECT = 1.2                # s after the slam's speedl: at the slam speed (latency + 1 s ramp) well before


def ur10(**kw) -> SpeedlProfile:
    kw.setdefault("latency_s", UR10_LATENCY_S)
    kw.setdefault("reverse_acc", UR10_REVERSE_ACC_M_S2)
    return SpeedlProfile(1.0, 25.0, (0.0, 0.0, 0.4), **kw)


def run_to(p: SpeedlProfile, t: float, dt: float = 0.0005) -> None:
    """Step p to the time t exactly (the last step shorter)."""
    while t - p.t > 1e-12:
        p.step(min(dt, t - p.t))


def reversal(dt: float = 0.0005) -> tuple[SpeedlProfile, list[tuple[float, float, float]]]:
    """The slam, the detection at T_DETECT, the lift speedl; (t - T_DETECT, vz, z - z_detect) every dt to
    +300 ms."""
    p = ur10()
    p.command((0.0, 0.0, V_SLAM), A_SLAM)
    run_to(p, T_DETECT, dt)
    assert p.v[2] == pytest.approx(V_SLAM, abs=1e-12)
    z0 = p.x[2]
    p.command((0.0, 0.0, V_LIFT), A_LIFT)
    out = []
    while p.t < T_DETECT + 0.3 - 1e-12:
        run_to(p, min(p.t + dt, T_DETECT + 0.3), dt)
        out.append((p.t - T_DETECT, p.v[2], p.x[2] - z0))
    return p, out


def v_at(t_rel: float) -> float:
    p = ur10()
    p.command((0.0, 0.0, V_SLAM), A_SLAM)
    run_to(p, T_DETECT)
    p.command((0.0, 0.0, V_LIFT), A_LIFT)
    run_to(p, T_DETECT + t_rel)
    return p.v[2]


def crossing(samples, level: float) -> float:
    """Time at which the piecewise-linear join of (t, v) samples first reaches `level`."""
    for (t0, v0), (t1, v1) in zip(samples, samples[1:], strict=False):
        if v0 < level <= v1:
            return t0 + (level - v0) * (t1 - t0) / (v1 - v0)
    raise AssertionError(f"never reaches {level}")


# -- against the plot --------------------------------------------------------------------------------------
def test_the_arm_keeps_the_slam_speed_through_the_latency():
    assert v_at(0.030) == pytest.approx(V_SLAM, rel=0.02)        # the reading: still at slam speed at +30 ms
    assert v_at(SAMPLE_A[0]) == pytest.approx(SAMPLE_A[1], abs=0.02 * abs(V_SLAM))  # sample A, within 2 %


def test_the_reversal_passes_the_plots_samples():
    assert v_at(SAMPLE_B[0]) == pytest.approx(SAMPLE_B[1], abs=2 * READ_M_S)
    assert v_at(SAMPLE_C[0]) >= V_LIFT - 1e-12                    # the lift speed is reached by sample C
    _, out = reversal()
    t_lift = next(t for t, v, _ in out if v >= V_LIFT - 1e-12)
    assert t_lift == pytest.approx(UR10_LATENCY_S + (V_LIFT - V_SLAM) / UR10_REVERSE_ACC_M_S2, abs=0.001)
    assert SAMPLE_B[0] < t_lift < SAMPLE_C[0]                     # 0.198 at B: not yet there


def test_the_zero_crossing_matches_the_plot_reading_and_the_lift_speed_its_sample():
    _, out = reversal()
    t_zero = next(t for t, v, _ in out if v >= 0.0)
    assert SAMPLE_A[0] < t_zero < SAMPLE_B[0]
    assert t_zero == pytest.approx(0.065, abs=0.010)              # the reading: zero at ~65 ms (+-10)
    assert t_zero == pytest.approx(0.0686, abs=0.002)             # the straight join of samples A and B
    # sampled at the plot's sample times and joined by straight lines, as matplotlib draws the log, the
    # motion reaches the lift speed at sample C: the reading's "lift speed at ~140 ms" is that sample
    line = [(0.0, v_at(0.0)), (SAMPLE_A[0], v_at(SAMPLE_A[0])), (SAMPLE_B[0], v_at(SAMPLE_B[0])),
            (SAMPLE_C[0], v_at(SAMPLE_C[0]))]
    assert crossing(line, 0.0) == pytest.approx(t_zero, abs=0.002)
    assert crossing(line, V_LIFT) == pytest.approx(0.140, abs=0.010)


def test_the_reversal_is_one_ramp_at_the_declared_acceleration():
    _, out = reversal()
    ramp = [(t, v) for t, v, _ in out if -0.38 <= v <= 0.38]
    (t0, v0), (t1, v1) = ramp[0], ramp[-1]
    assert (v1 - v0) / (t1 - t0) == pytest.approx(UR10_REVERSE_ACC_M_S2, rel=1e-9)
    ratio = UR10_REVERSE_ACC_M_S2 / A_LIFT
    assert ratio == pytest.approx(2.7, abs=0.05)                  # vs the commanded 4 m/s^2


def test_the_hand_goes_20_mm_below_the_detection_height():
    _, out = reversal(dt=0.0001)
    depth = -min(z for _, _, z in out)
    expected = -V_SLAM * UR10_LATENCY_S + V_SLAM ** 2 / (2 * UR10_REVERSE_ACC_M_S2)  # 12.8 + 7.3 mm
    assert depth == pytest.approx(expected, abs=0.1e-3)
    assert depth == pytest.approx(V_SLAM ** 2 / (2 * A_LIFT), abs=0.5e-3)  # the commanded 20 mm, by chance


def test_the_slam_from_rest_and_the_stop_are_not_reversals():
    p = ur10()
    p.command((0.0, 0.0, V_SLAM), A_SLAM)
    run_to(p, UR10_LATENCY_S + 0.5)
    assert p.a_eff == A_SLAM
    assert p.v[2] == pytest.approx(-0.2, abs=1e-12)               # the approach follows its commanded 0.4 m/s^2
    p = ur10()
    p.command((0.0, 0.0, V_LIFT), 4.0)
    run_to(p, 1.0)
    p.stop(5.0)
    run_to(p, 1.0 + UR10_LATENCY_S)
    assert p.v[2] == pytest.approx(V_LIFT, abs=1e-12)             # stopl waits out the latency ...
    run_to(p, 1.0 + UR10_LATENCY_S + 0.04)
    assert p.a_eff == 5.0
    assert p.v[2] == pytest.approx(V_LIFT - 5.0 * 0.04, abs=1e-12)  # ... then decelerates at its commanded 5


def test_the_january_reading_latency_then_the_commanded_reversal():
    # bb5c4e2 / 930ed59 (media/plot_light/data.json, 2022-01-28): samples read within a few ms of their stamps
    # at the slam speed at +58 / +50 ms, the climb at 3.88 / 3.99 m/s^2, first >= 0.39 m/s at +272 / +263 ms
    p = SpeedlProfile(1.0, 25.0, (0.0, 0.0, 0.4), latency_s=UR10_LATENCY_JANUARY_S)
    p.command((0.0, 0.0, V_SLAM), A_SLAM)
    run_to(p, T_DETECT)
    p.command((0.0, 0.0, V_LIFT), A_LIFT)
    run_to(p, T_DETECT + 0.058)
    assert p.v[2] == pytest.approx(V_SLAM, rel=0.02)
    run_to(p, T_DETECT + 0.263)
    assert p.v[2] == pytest.approx(0.393, abs=0.02)              # 930ed59's sample there
    run_to(p, T_DETECT + 0.272)
    assert p.v[2] >= 0.39
    assert p.a_eff == A_LIFT


# -- the latency queue ------------------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [0.007, 0.001, 0.032, 0.05])
def test_a_command_issued_at_t_takes_effect_at_t_plus_latency_whatever_the_step(dt):
    d = 0.032
    p = SpeedlProfile(1.0, 25.0, latency_s=d)
    run_to(p, 0.021, dt)
    p.command((0.0, 0.0, 0.2), 2.0)
    assert p.pending == [(pytest.approx(0.021 + d), [0.0, 0.0, 0.2], 2.0)] and p.v_cmd == [0.0, 0.0, 0.0]
    run_to(p, 0.021 + d, dt)
    assert p.v == [0.0, 0.0, 0.0] and p.v_cmd == [0.0, 0.0, 0.2] and not p.pending
    run_to(p, 0.021 + d + 0.05, dt)
    assert p.v[2] == pytest.approx(2.0 * 0.05, abs=1e-12)
    run_to(p, 0.5, dt)
    # the position integrates v after each (split) step: the exact ramp area plus at most one step's Euler error
    ramp_t = 0.2 / 2.0
    exact = 0.5 * 2.0 * ramp_t ** 2 + 0.2 * (0.5 - 0.021 - d - ramp_t)
    assert p.x[2] == pytest.approx(exact, abs=2.0 * min(dt, ramp_t) * 0.2)


def test_two_commands_take_effect_in_the_order_issued():
    d = 0.032
    p = SpeedlProfile(1.0, 25.0, latency_s=d)
    p.command((0.1, 0.0, 0.0), 1.0)
    run_to(p, 0.010)
    p.command((-0.2, 0.0, 0.0), 2.0)
    assert [c[0] for c in p.pending] == pytest.approx([d, 0.010 + d])
    run_to(p, 0.040)
    assert p.v_cmd == [0.1, 0.0, 0.0] and p.v[0] == pytest.approx(1.0 * (0.040 - d), abs=1e-12)
    run_to(p, 0.010 + d)
    assert p.v_cmd == [-0.2, 0.0, 0.0] and not p.pending
    run_to(p, 0.010 + d + 0.005)
    assert p.v[0] == pytest.approx(0.010 - 2.0 * 0.005, abs=1e-12)
    # two issued at one instant take effect at one instant: the later replaces the earlier
    p.command((0.0, 0.3, 0.0), 1.0)
    p.command((0.0, -0.3, 0.0), 3.0)
    run_to(p, p.t + d)
    assert p.v_cmd == [0.0, -0.3, 0.0] and p.a_cmd == 3.0 and not p.pending


def test_stop_is_a_command_through_the_queue():
    d = 0.032
    p = SpeedlProfile(1.0, 25.0, latency_s=d)
    p.command((0.0, 0.0, -0.4), 4.0)
    run_to(p, 0.5)
    p.stop(5.0)
    assert p.pending == [(pytest.approx(0.5 + d), [0.0, 0.0, 0.0], 5.0)]
    run_to(p, 0.5 + d)
    assert p.v[2] == pytest.approx(-0.4, abs=1e-12)
    run_to(p, 0.5 + d + 0.08)
    assert p.v[2] == 0.0 and p.v_cmd == [0.0, 0.0, 0.0]


class IdealProfile:
    """The profile as it was before latency and the reversal rule (the reference for bit-for-bit equality)."""

    def __init__(self, v_max, a_max, x0=(0.0, 0.0, 0.0)):
        self.v_max, self.a_max = float(v_max), float(a_max)
        self.x = [float(c) for c in x0]
        self.v = [0.0, 0.0, 0.0]
        self.v_cmd = [0.0, 0.0, 0.0]
        self.a_cmd = 0.0

    def command(self, v, acc):
        n = math.sqrt(sum(c * c for c in v))
        scale = min(1.0, self.v_max / n) if n > 0 else 1.0
        self.v_cmd = [float(c) * scale for c in v]
        self.a_cmd = min(max(float(acc), 0.0), self.a_max)

    def stop(self, acc):
        self.command((0.0, 0.0, 0.0), acc)

    def step(self, dt):
        vp, vc = self.v, self.v_cmd
        dv = [vc[i] - vp[i] for i in range(3)]
        n = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
        lim = self.a_cmd * dt
        if n <= lim:
            self.v = vp = list(vc)
        else:
            k = lim / n
            self.v = vp = [vp[i] + k * dv[i] for i in range(3)]
        for i in range(3):
            self.x[i] += vp[i] * dt


def test_without_latency_or_reversal_rule_the_profile_is_the_ideal_one_bit_for_bit():
    rng = random.Random(4)
    new, ref = SpeedlProfile(1.0, 25.0, (0.1, -0.2, 0.4)), IdealProfile(1.0, 25.0, (0.1, -0.2, 0.4))
    for _ in range(300):
        r = rng.random()
        if r < 0.05:
            v, a = [rng.uniform(-1.5, 1.5) for _ in range(3)], rng.uniform(-1.0, 30.0)
            new.command(v, a)
            ref.command(v, a)
        elif r < 0.07:
            new.stop(5.0)
            ref.stop(5.0)
        dt = rng.choice([0.002, 0.001, 0.0005])
        for _ in range(rng.randint(1, 20)):
            new.step(dt)
            ref.step(dt)
        assert new.x == ref.x and new.v == ref.v and new.v_cmd == ref.v_cmd and new.a_cmd == ref.a_cmd


def test_the_reversal_acceleration_is_chosen_when_a_command_takes_effect():
    a_rev = 10.0
    # perpendicular: v . v_cmd = 0, not a reversal
    p = SpeedlProfile(1.0, 25.0, reverse_acc=a_rev)
    p.command((0.3, 0.0, 0.0), 25.0)
    run_to(p, 0.1)
    p.command((0.0, 0.3, 0.0), 1.0)
    assert p.a_eff == 1.0
    # against the motion: the whole blend at reverse_acc, also once the TCP has passed zero along it
    p.command((-0.3, 0.1, 0.0), 1.0)
    assert p.a_eff == a_rev
    v0 = list(p.v)
    run_to(p, 0.15)
    assert math.dist(p.v, v0) == pytest.approx(a_rev * 0.05, abs=1e-12)
    assert p.v[0] < 0.0 and p.a_eff == a_rev
    # the latency: decided by the velocity when the command takes effect, not when it is issued
    p = SpeedlProfile(1.0, 25.0, latency_s=0.05, reverse_acc=a_rev)
    p.command((0.0, 0.0, -0.4), 25.0)
    run_to(p, 0.2)
    p.stop(25.0)                          # acts at 0.25 s, at rest at 0.266 s
    run_to(p, 0.23)
    p.command((0.0, 0.0, 0.4), 4.0)       # issued while moving down, acts at 0.28 s at rest: no reversal
    run_to(p, 0.23 + 0.05)
    assert p.v == [0.0, 0.0, 0.0] and p.a_eff == 4.0
    p.command((0.0, 0.0, -0.4), 1.0)      # acts at 0.33 s, moving up at 4 m/s^2 x 0.05 s: a reversal
    run_to(p, 0.28 + 0.05)
    assert p.v[2] == pytest.approx(0.2, abs=1e-12) and p.a_eff == a_rev
    # a commanded acceleration above reverse_acc is kept
    p = SpeedlProfile(1.0, 100.0, reverse_acc=a_rev)
    p.command((0.0, 0.0, -0.4), 100.0)
    run_to(p, 0.1)
    p.command((0.0, 0.0, 0.4), 80.0)
    assert p.a_eff == 80.0


def test_the_declared_parameters_are_checked():
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="latency_s"):
            SpeedlProfile(1.0, 25.0, latency_s=bad)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="reverse_acc"):
            SpeedlProfile(1.0, 25.0, reverse_acc=bad)


# -- the rig's simulated arm -------------------------------------------------------------------------------
class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_the_simulated_arm_moves_on_the_same_profile_with_the_same_parameters():
    assert SimulatedArm(clock=FakeClock()).profile.latency_s == 0.0
    assert SimulatedArm(clock=FakeClock()).profile.reverse_acc is None
    clock = FakeClock()
    arm = SimulatedArm((0.0, 0.0, 0.4), clock=clock, dt_s=0.0005, latency_s=UR10_LATENCY_S,
                       reverse_acc=UR10_REVERSE_ACC_M_S2)
    ref = ur10()
    arm.speedl((0.0, 0.0, V_SLAM), A_SLAM)
    ref.command((0.0, 0.0, V_SLAM), A_SLAM)
    clock.t = T_DETECT
    run_to(ref, T_DETECT)
    assert arm.tcp()[5] == pytest.approx(ref.v[2], abs=1e-12)
    arm.speedl((0.0, 0.0, V_LIFT), A_LIFT)
    ref.command((0.0, 0.0, V_LIFT), A_LIFT)
    for t_rel in (0.030, SAMPLE_A[0], 0.0686, SAMPLE_B[0], SAMPLE_C[0], 0.3):
        clock.t = T_DETECT + t_rel
        run_to(ref, T_DETECT + t_rel)
        x, y, z, vx, vy, vz = arm.tcp()
        assert vz == pytest.approx(ref.v[2], abs=1e-9) and z == pytest.approx(ref.x[2], abs=1e-9)
    assert vz == pytest.approx(V_LIFT)
    # the fresh profile a trial starts with keeps the arm's parameters
    fresh = arm.new_profile((0.0, 0.0, 0.5))
    assert (fresh.latency_s, fresh.reverse_acc, fresh.x, fresh.v) == (UR10_LATENCY_S, UR10_REVERSE_ACC_M_S2,
                                                                      [0.0, 0.0, 0.5], [0.0, 0.0, 0.0])
