"""Paper A's success criteria: the object held after the lift (simulation, or the rig's emulated world), or the
operator's label (the real rig). `scooplab.outcome` says what a criterion is."""

from __future__ import annotations

from typing import Any

from scooplab.params import Param


class HeldAtLiftEnd:
    """Paper A: success when, once the arm holds after the lift, the object stays between the digits, off the
    table and unbroken for `hold_s`.

    Uses truth fields obj_pinched and obj_between (0/1: touching both digits off the table, or lying
    between them), obj_table (0/1), broken (0/1, latched by the plant's windowed force check) and the
    command field phase (the slam controllers' codes: LIFT = 3, HOLD = 4, ABORTED = 5). On the rig these exist
    only in an emulated world (``world = true``, `scooplab.hw.emulated_world`); without them the trial is an error.

    Decided early: from the lift on, the slam controllers never move the arm down again, so an object resting on
    the table out of the hand's reach (truth reach_gap > 0: below every point any digit pose can reach) can no
    longer be held, and the trial fails then rather than at the hold or at `max_time_s`. The outcome is the one the
    trial would reach; only its end and reason differ. Logs without reach_gap are judged as before.
    """

    name = "held_at_lift_end"
    SCENES = ("ddh_scoop", "ddh_rig")
    LIFT, HOLD, ABORTED = 3, 4, 5  # scooping.ScoopPhase (direct_pinch uses the same codes)
    PARAMS: dict[str, Param] = {
        "hold_s": Param(0.2, "time the lifted object must stay held, s (the paper: held at the end of the "
                        "lift)", lo=0.0, hi=60.0),
        "max_time_s": Param(6.0, "a trial with no decision by then is a failure, s (the controllers' approach "
                            "deadline is 5 s)", lo=0.01, hi=600.0),
    }

    def __init__(self, params: dict[str, Any]):
        self.p = params
        self.t_hold: float | None = None

    def update(self, t: float, truth: dict[str, float], cmd: dict[str, float]) -> tuple[str, str] | None:
        if "broken" not in truth:
            return "error", ("no ground truth of the object to judge: on the rig use criterion operator_label, or "
                             "world = true with an emulated rig")
        if truth["broken"] > 0.5:
            return "failure", f"object broken at t = {t:.3f} s"
        phase = int(cmd["phase"])
        if phase == self.ABORTED:
            return "aborted", f"the controller aborted at t = {t:.3f} s (no collision in time, or digits unsettled)"
        if phase >= self.LIFT and truth["obj_table"] > 0.5 and truth.get("reach_gap", -1.0) > 0.0:
            return "failure", (f"left on the table at t = {t:.3f} s: out of the hand's reach, the arm lifting "
                               f"({truth['reach_gap'] * 1e3:.1f} mm below it)")
        if self.t_hold is None and phase == self.HOLD:
            self.t_hold = t
        if self.t_hold is not None:
            held = (truth["obj_pinched"] > 0.5 or truth["obj_between"] > 0.5) and truth["obj_table"] < 0.5
            if not held:
                return "failure", f"not held at t = {t:.3f} s ({t - self.t_hold:.3f} s into the hold)"
            if t - self.t_hold >= self.p["hold_s"]:
                return "success", f"held {self.p['hold_s']:.2f} s after the lift, off the table, unbroken"
        if t >= self.p["max_time_s"]:
            return "failure", f"not holding the object by t = {t:.2f} s"
        return None


class OperatorLabel:
    """The rig: no ground truth of the object, so a person labels the outcome once the arm holds after the lift
    (`label = "ask"`: success / failure / abort and a note, at the console), or the protocol does for unattended
    emulated runs (`label = "failure"` etc.). A controller's own abort is recorded as such, unasked.

    Uses only the command field phase (the slam controllers' codes, as HeldAtLiftEnd). Labels are not
    re-judged by `scooplab replay` (LABELLED).
    """

    name = "operator_label"
    SCENES = ("ddh_rig",)
    LABELLED = True
    HOLD, ABORTED = 4, 5
    PARAMS: dict[str, Param] = {
        "hold_s": Param(0.2, "time the arm holds after the lift before the outcome is labelled, s", lo=0.0,
                        hi=60.0),
        "max_time_s": Param(10.0, "a trial with no decision by then is a failure, s", lo=0.01, hi=600.0),
        "label": Param("ask", "who labels: 'ask' the operator at the console, or a fixed outcome for unattended "
                       "runs (an emulated rig has no object to judge)", choices=("ask", "success", "failure")),
    }

    def __init__(self, params: dict[str, Any], ask=None):
        self.p = params
        self.t_hold: float | None = None
        self.ask = ask or _ask_operator

    def update(self, t: float, truth: dict[str, float], cmd: dict[str, float]) -> tuple[str, str] | None:
        phase = int(cmd["phase"])
        if phase == self.ABORTED:
            return "aborted", f"the controller aborted at t = {t:.3f} s (no collision in time, or digits unsettled)"
        if self.t_hold is None and phase == self.HOLD:
            self.t_hold = t
        if self.t_hold is not None and t - self.t_hold >= self.p["hold_s"]:
            if self.p["label"] != "ask":
                return self.p["label"], f"labelled {self.p['label']} by the protocol (unattended run)"
            return self.ask(t)
        if t >= self.p["max_time_s"]:
            return "failure", f"no decision by t = {t:.2f} s"
        return None


def _ask_operator(t: float) -> tuple[str, str]:
    """Prompt at the console: s(uccess) / f(ailure) / a(bort), then an optional note."""
    import click

    choice = click.prompt("outcome? [s]uccess / [f]ailure / [a]bort", type=click.Choice(["s", "f", "a"]),
                          show_choices=False)
    note = click.prompt("note", default="", show_default=False)
    outcome = {"s": "success", "f": "failure", "a": "aborted"}[choice]
    return outcome, f"labelled {outcome} by the operator at t = {t:.3f} s" + (f": {note}" if note else "")
