"""Protocol loading, validation errors (file, key, line, expectation) and expansion into trials."""

from __future__ import annotations

import pytest

from scooplab.protocol import ProtocolError, load, loads, trial_seed

GOOD = """
[protocol]
name = "t"
paper = "B"
scene = "tactile_ball"
seed = 3
[noise]
ball_speed_scale = { normal = [1.0, 0.01] }
[[conditions]]
controller = "predictive"
lead_time_s = [0.30, 0.17, 0.04]
offset_mm = [0.0, 11.5]
repetitions = 4
[[conditions]]
controller = "reactive"
offset_mm = [0.0, 11.5]
repetitions = 2
"""


def test_expansion_counts_and_ids():
    p = loads(GOOD.encode())
    specs = p.trials()
    assert len(specs) == 3 * 2 * 4 + 2 * 2
    ids = [s.trial_id for s in specs]
    assert len(set(ids)) == len(ids)
    assert "predictive__lead_time_s=0.17__offset_mm=11.5__r003" in ids
    assert len(p.trials(reps=1)) == 3 * 2 + 2


def test_params_merge_defaults_and_condition():
    p = loads(GOOD.encode())
    spec = next(s for s in p.trials() if s.controller == "predictive")
    assert spec.params["lead_time_s"] == 0.30
    assert spec.params["ball_diameter_m"] == 0.057      # scene default
    assert spec.params["hold_s"] == 0.3                 # criterion default
    assert "finger_delay_s" not in spec.params          # the other controller's parameter


def test_seed_depends_on_identity_not_order():
    p = loads(GOOD.encode())
    by_id = {s.trial_id: s.seed for s in p.trials()}
    reordered = GOOD.replace('controller = "reactive"\noffset_mm = [0.0, 11.5]',
                             'controller = "reactive"\noffset_mm = [11.5, 0.0]')
    q = loads(reordered.encode())
    assert {s.trial_id: s.seed for s in q.trials()} == by_id
    assert trial_seed(3, "a") != trial_seed(3, "b") != trial_seed(4, "a")
    assert len(set(by_id.values())) == len(by_id)


def test_noise_draws_are_reproducible_and_clipped():
    import numpy as np

    p = loads(GOOD.replace("[1.0, 0.01]", "[1.0, 5.0]").encode())
    draws = [p.draw_noise(np.random.default_rng(i))["ball_speed_scale"] for i in range(200)]
    assert min(draws) >= 0.5 and max(draws) <= 1.5  # the parameter's declared range
    assert p.draw_noise(np.random.default_rng(1)) == p.draw_noise(np.random.default_rng(1))


@pytest.mark.parametrize("change, key, expect, line", [
    (("seed = 3", "seed = -1"), "protocol.seed", "integer", 6),
    (("offset_mm = [0.0, 11.5]\nrepetitions = 4", "offset_mm = [0.0, 1000.0]\nrepetitions = 4"),
     "conditions.offset_mm", "<= 200", 12),
    (("lead_time_s = [0.30, 0.17, 0.04]", "lead_time = [0.30]"), "conditions.lead_time", "did you mean", 11),
    (('controller = "reactive"', 'controller = "psychic"'), "conditions.controller", "predictive", 15),
    (('scene = "tactile_ball"', 'scene = "moon"'), "protocol.scene", "tactile_ball", 5),
    (("repetitions = 2", 'repetitions = "2"'), "conditions.repetitions", "integer", 17),
    (("{ normal = [1.0, 0.01] }", "{ gamma = [1.0] }"), "noise.ball_speed_scale", "normal", 8),
    (('lead_time_s = [0.30, 0.17, 0.04]', 'lead_time_s = []'), "conditions.lead_time_s", "non-empty", 11),
    (('name = "t"', 'name = "../../etc"'), "protocol.name", "letters", 3),
])
def test_errors_name_file_key_line_and_expectation(write_protocol, change, key, expect, line):
    path = write_protocol(GOOD.replace(*change))
    with pytest.raises(ProtocolError) as info:
        load(path)
    e = info.value
    assert e.key == key
    assert e.line == line
    assert expect in str(e)
    assert str(e).startswith(f"{path}:{line}: {key}: ")
    assert "\n" not in str(e)


def test_syntax_error_has_line(write_protocol):
    path = write_protocol(GOOD.replace("seed = 3", "seed = = 3"))
    with pytest.raises(ProtocolError) as info:
        load(path)
    assert info.value.line == 6 and "TOML syntax error" in str(info.value)


@pytest.mark.parametrize("text, fragment", [
    ("", "missing the [protocol] table"),
    (GOOD.replace("[[conditions]]", "[[nothing]]", 1), "unknown table"),
    (GOOD + "\n[physics]\ntimestep_s = 0.001\ncontrol_timestep_s = 0.0015\n", "whole multiple"),
    (GOOD + '\n[physics]\nfriction = "ice"\n', "physics.friction"),
    (GOOD + '[[conditions]]\ncontroller = "reactive"\noffset_mm = 0.0\n', "appears twice"),
    (GOOD.replace("repetitions = 4", "repetitions = 100000\nball_speed_m_s = [" + "1.0," * 30 + "1.0]"),
     "more than"),
])
def test_bad_protocols(text, fragment):
    with pytest.raises(ProtocolError) as info:
        loads(text.encode(), "x.toml")
    assert fragment in str(info.value)


def test_missing_file_and_binary(tmp_path):
    with pytest.raises(ProtocolError, match="cannot read"):
        load(tmp_path / "absent.toml")
    bad = tmp_path / "bin.toml"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ProtocolError, match="UTF-8"):
        load(bad)


def test_shipped_protocols_are_valid():
    from scooplab.cli import embedded_protocol

    counts = {name: len(load(embedded_protocol(name)).trials())
              for name in ("tactile/table1.toml", "tactile/fig3.toml", "tactile/quick.toml")}
    assert counts["tactile/table1.toml"] == 13 * 3 * 4 * 100
    assert counts["tactile/quick.toml"] < 1000


def test_a_protocol_error_survives_pickling():
    # errors cross process boundaries (pool and Ray workers): rebuilt from their parts, the same one line
    import pickle

    e = ProtocolError("p.toml", "expected a number", "defaults.offset_mm", 7)
    f = pickle.loads(pickle.dumps(e))
    assert (str(f), f.key, f.line) == (str(e), "defaults.offset_mm", 7)


def test_the_calibration_fit_rows_are_table1s_own_trials():
    """calibrate-fit-rows.toml runs exactly the rows tactile-calibrate.toml fits, as table1.toml's trials: the
    same ids and seeds, physics, noise, defaults and outcome, so a fit on it is a fit on table1.toml."""
    from scooplab.cli import embedded_protocol
    from scooplab.experiments.tactile.report.reference import tactile_table1
    from scooplab.protocol import load

    full = load(embedded_protocol("tactile/table1.toml"))
    fit = load(embedded_protocol("tactile/calibrate-fit-rows.toml"))
    seeds = {s.trial_id: s.seed for s in full.trials(reps=2)}
    sub = fit.trials(reps=2)
    assert sub and all(seeds.get(s.trial_id) == s.seed for s in sub)
    assert (fit.physics, fit.noise, fit.defaults, fit.criterion, fit.outcome, fit.seed) == \
        (full.physics, full.noise, full.defaults, full.criterion, full.outcome, full.seed)
    cells = {(s.controller, s.params.get("lead_time_s"), s.params["ball_speed_m_s"], s.params["offset_mm"])
             for s in sub}
    ref = tactile_table1()
    assert len(cells) == 27 == len(ref[ref.delay_ms == 0]) + len(ref[ref.offset_mm >= 57].drop_duplicates(
        ["offset_mm", "speed_m_s"]))
    assert {c[0] for c in cells if c[3] < 57} == {"predictive"}


@pytest.mark.parametrize("name", ["table1", "fig3", "quick"])
def test_the_calibrated_protocols_are_the_uncalibrated_ones_plus_their_calibration(name):
    """table1-uncalibrated.toml is table1.toml without [calibration] (same trials, seeds and everything else);
    fig3 and quick carry table1's calibration, so the three run one model."""
    from scooplab.cli import embedded_protocol
    from scooplab.protocol import load

    plain = load(embedded_protocol("tactile/table1-uncalibrated.toml"))
    cal = load(embedded_protocol(f"tactile/{name}.toml"))
    full = load(embedded_protocol("tactile/table1.toml"))
    assert plain.calibration is None
    assert (cal.calibration is None) == (full.calibration is None) and cal.calibration == full.calibration
    if name == "table1":
        ids = [(s.trial_id, s.seed) for s in cal.trials(reps=1)]
        assert ids == [(s.trial_id, s.seed) for s in plain.trials(reps=1)]
        assert (cal.physics, cal.noise, cal.defaults, cal.criterion, cal.outcome, cal.seed, cal.conditions) == \
            (plain.physics, plain.noise, plain.defaults, plain.criterion, plain.outcome, plain.seed,
             plain.conditions)
    if cal.calibration is not None:
        fitted = cal.calibration.values
        assert all(s.params[k] == v for s in cal.trials(reps=1)[:5] for k, v in fitted.items())


def test_paper_a_fit_rows_are_table1s_own_trials_and_the_uncalibrated_protocol_is_table1_without_calibration():
    """Paper A's calibration: calibrate-fit-rows.toml runs exactly scooping-calibrate.toml's fit rows as
    table1.toml's trials (ids, seeds, physics, noise, outcome), and table1-uncalibrated.toml is table1.toml
    without its [calibration]."""
    from scooplab.cli import embedded_protocol
    from scooplab.experiments.scooping.report.scooping_data import prepare
    from scooplab.protocol import load
    from scooplab.report.calibration import is_fit, paper_rows
    from scooplab.study.spec import load as load_study

    full = load(embedded_protocol("scooping/table1.toml"))
    fit = load(embedded_protocol("scooping/calibrate-fit-rows.toml"))
    plain = load(embedded_protocol("scooping/table1-uncalibrated.toml"))
    seeds = {s.trial_id: s.seed for s in full.trials(reps=2)}
    sub = fit.trials(reps=1)
    assert len(sub) == 6 and all(seeds.get(s.trial_id) == s.seed for s in sub)
    assert (fit.physics, fit.noise, fit.defaults, fit.criterion, fit.outcome, fit.seed) == \
        (full.physics, full.noise, full.defaults, full.criterion, full.outcome, full.seed)
    study = load_study(embedded_protocol("studies/scooping-calibrate.toml"))
    fitted = {r["row"] for r in paper_rows("A") if is_fit(study.reference.fit, r)}
    assert fitted == {1, 3, 4, 7, 9, 11}
    # each fit condition lands on a fit row of Table I (the report's own row assignment)
    import pandas as pd

    frame = pd.DataFrame([{**s.params, "controller": s.controller, "trial_id": s.trial_id, "paper": "A",
                           "outcome": "success"} for s in sub])
    rows = prepare(frame)["table_row"].tolist()
    assert sorted(r + 1 for r in rows) == sorted(fitted)
    assert plain.calibration is None
    assert [(s.trial_id, s.seed) for s in plain.trials(reps=1)] == [(s.trial_id, s.seed) for s in full.trials(reps=1)]
    assert (plain.physics, plain.noise, plain.conditions) == (full.physics, full.noise, full.conditions)
