"""Study files: each validation error is one StudyError line naming the file, the line, the key and what was
expected; the CLI prints it as one "error:" line (exit 2), and refuses a study of the other kind."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.study.spec import StudyError, load
from tests.study_helpers import BASE, CALIBRATE, STUDIES, TUNE, line_of, write_study


def _error(directory, text, base=BASE) -> tuple[StudyError, str]:
    path = write_study(directory, text, base)
    with pytest.raises(StudyError) as info:
        load(path)
    e, shown = info.value, str(info.value)
    assert "\n" not in shown and "Traceback" not in shown
    where = f"{path}:{e.line}" if e.line else str(path)
    assert shown.startswith(f"{where}: {e.key}: " if e.key else f"{where}: "), shown
    return e, shown


def test_the_shipped_studies_load(tmp_path, monkeypatch):
    from tests.ddh_logs import authors_like_run

    authors_like_run(tmp_path)  # the trace study's reference: runs/authors-scoops, in the working directory
    monkeypatch.chdir(tmp_path)
    specs = {path.stem: load(path) for path in sorted(STUDIES.glob("*.toml"))}
    traces = specs["scooping-traces"].reference.traces
    assert traces is not None and len(traces.fit) == 4 and dict(traces.channels)["tcp.vz"] == 0.05
    assert {"tactile-calibrate-small", "tactile-fig3-tune", "scooping-tune"} <= set(specs)
    assert all(spec.name == name for name, spec in specs.items())
    small = specs["tactile-calibrate-small"]
    assert (small.kind, small.budget, small.rungs()) == ("calibrate", 3, (3,))  # what test_study_e2e runs


def test_small_studies_load(tmp_path):
    tune = load(write_study(tmp_path, TUNE))
    assert (tune.kind, tune.direction, [d.describe() for d in tune.space]) == \
        ("tune", "maximize", ["finger_delay_s uniform [0, 0.1]"])
    cal = load(write_study(tmp_path, CALIBRATE, name="c.toml"))
    assert cal.direction == "minimize" and cal.reference.fit == ({"speed_m_s": 0.8955, "offset_mm": 0},)


# (study text, (old, new) or text appended, the key, a fragment of the expectation, the line's start or None)
CASES = {
    "unknown table": (TUNE, "\n[extra]\nx = 1\n", "extra", "unknown table", None),
    "unknown study key": (TUNE, ("budget = 2", "budgte = 2"), "study.budgte", "unknown key", "budgte"),
    "bad kind": (TUNE, ('kind = "tune"', 'kind = "tuning"'), "study.kind", "expected one of tune, calibrate",
                 "kind"),
    "missing base": (TUNE, ('"base.toml"', '"absent.toml"'), "study.protocol", "cannot read", "protocol ="),
    "base is a directory": (TUNE, ('"base.toml"', '"."'), "study.protocol", "cannot read", "protocol ="),
    "unknown parameter": (TUNE, ("finger_delay_s =", "finger_dealy_s ="), "space.finger_dealy_s",
                          "unknown parameter", "finger_dealy_s"),
    "above the declared range": (TUNE, ("[0.0, 0.1]", "[0.0, 2.0]"), "space.finger_delay_s",
                                 "outside the parameter's declared range [0, 1]", "finger_delay_s"),
    "below the declared range": (TUNE, ("[0.0, 0.1]", "[-0.5, 0.1]"), "space.finger_delay_s",
                                 "outside the parameter's declared range [0, 1]", "finger_delay_s"),
    "low above high": (TUNE, ("[0.0, 0.1]", "[0.1, 0.0]"), "space.finger_delay_s", "low < high", "finger_delay_s"),
    "calibrate a sourced constant": (CALIBRATE, ("joint_speed_rad_s = { uniform = [2.0, 6.0] }",
                                                 "pad_damping_n_s_m = { uniform = [10.0, 30.0] }"),
                                     "space.pad_damping_n_s_m", "fits assumed constants only", "pad_damping"),
    "calibrate a controller setting": (CALIBRATE, ("joint_speed_rad_s = { uniform = [2.0, 6.0] }",
                                                   "finger_delay_s = { uniform = [0.0, 0.1] }"),
                                       "space.finger_delay_s", "not declared assumed", "finger_delay_s"),
    "calibrate outside plausible": (CALIBRATE, ("[2.0, 6.0]", "[0.5, 6.0]"), "space.joint_speed_rad_s",
                                    "plausible range [1, 10]", "joint_speed_rad_s"),
    "calibrate outside plausible, above": (CALIBRATE, ("[2.0, 6.0]", "[2.0, 20.0]"), "space.joint_speed_rad_s",
                                           "plausible range [1, 10]", "joint_speed_rad_s"),
    "searched and noise": (TUNE, ("finger_delay_s = { uniform = [0.0, 0.1] }",
                                  "ball_speed_scale = { uniform = [0.9, 1.1] }"),
                           "space.ball_speed_scale", "[noise]", "ball_speed_scale"),
    "searched and selected": (TUNE, ('controller = "reactive"', 'controller = "reactive"\nfinger_delay_s = 0.04'),
                              "space.finger_delay_s", "[select] key", "finger_delay_s"),
    "select unknown key": (TUNE, ('controller = "reactive"', "offset = 0.0"), "select.offset", "unknown parameter",
                           "offset"),
    "select bad value": (TUNE, ('controller = "reactive"', "offset_mm = 500.0"), "select.offset_mm", "<= 200",
                         "offset_mm"),
    "select nothing": (TUNE, ('controller = "reactive"', "offset_mm = 11.5"), "select",
                       "selects none of the protocol's condition combinations", "[select]"),
    "split not a factor": (TUNE, ("repetitions = 2", 'repetitions = 2\nsplit = "hold_s"'), "study.split",
                           "[[conditions]] blocks set", "split"),
    "rungs decreasing": (TUNE, "\n[fidelity]\nrepetitions = [4, 2]\n", "fidelity.repetitions", "increasing list",
                         "repetitions = [4"),
    "one rung": (TUNE, "\n[fidelity]\nrepetitions = [2]\n", "fidelity.repetitions", "two or more", "repetitions = [2]"),
    "rungs of zero": (TUNE, "\n[fidelity]\nrepetitions = [0, 2]\n", "fidelity.repetitions", "increasing list",
                      "repetitions = [0"),
    "last rung not the repetitions": (TUNE, "\n[fidelity]\nrepetitions = [1, 3]\n", "fidelity.repetitions",
                                      "expected it to be study.repetitions (2)", "repetitions = [1"),
    "bad pruner": (TUNE, "\n[fidelity]\nrepetitions = [1, 2]\npruner = \"hyperband\"\n", "fidelity.pruner",
                   "median, successive_halving", "pruner"),
    "fit unknown key": (CALIBRATE, ("speed_m_s = 0.8955, offset_mm = 0", "speed = 0.8955"), "reference.fit",
                        "unknown row key 'speed'; expected one of offset_mm, speed_m_s, group, delay_ms", "fit"),
    "fit matches no row": (CALIBRATE, ("offset_mm = 0 }", "offset_mm = 5 }"), "reference.fit", "matches no row",
                           "fit"),
    "fit every row": (CALIBRATE, ("speed_m_s = 0.8955, offset_mm = 0", 'group = ["predictive", "reactive"]'),
                      "reference.fit", "every reference row is fitted", "fit"),
    "fit not a list": (CALIBRATE, ("fit = [{ speed_m_s = 0.8955, offset_mm = 0 }]", "fit = 3"), "reference.fit",
                       "expected a list of row filters", "fit"),
    "reference in a tune study": (TUNE, "\n[reference]\nsource = \"paper\"\n", "reference", "kind = \"calibrate\"",
                                  None),
    "grid without step": (TUNE, ('sampler = "random"', 'sampler = "grid"'), "space.finger_delay_s",
                          "grid sampler needs step", "finger_delay_s"),
    "grid on log_uniform": (TUNE, (('sampler = "random"', 'sampler = "grid"'),
                                   ("{ uniform = [0.0, 0.1] }", "{ log_uniform = [0.01, 0.1] }")),
                            "space.finger_delay_s", "grid sampler needs step", "finger_delay_s"),
    "missing space": (TUNE, ("[space]\nfinger_delay_s = { uniform = [0.0, 0.1] }\n", ""), "space",
                      "missing the [space] table", None),
    "missing reference": (CALIBRATE, ("[reference]\nsource = \"paper\"\n"
                                      "fit = [{ speed_m_s = 0.8955, offset_mm = 0 }]\n", ""), "reference",
                          "missing the [reference] table", None),
}


def _apply(text: str, change) -> str:
    if isinstance(change, str):
        return text + change
    for old, new in (change if isinstance(change[0], tuple) else [change]):
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize("case", list(CASES))
def test_errors_name_file_line_key_and_expectation(tmp_path, case):
    text, change, key, expect, start = CASES[case]
    text = _apply(text, change)
    e, shown = _error(tmp_path, text)
    assert e.key == key, shown
    assert expect in shown, shown
    assert e.line == (line_of(text, start) if start else None), shown


@pytest.mark.parametrize("content, key, fragment, line", [
    (None, "", "cannot read", None),
    (b"\xff\xfe\x00[study]", "", "not UTF-8", None),
    (TUNE.replace("seed = 1", "seed = = 1").encode(), "", "TOML syntax error", 5),
    (b'[select]\ncontroller = "reactive"\n', "study", "missing the [study] table", None),
])
def test_unreadable_files_and_a_missing_study_table(tmp_path, content, key, fragment, line):
    path = tmp_path / "s.toml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(StudyError) as info:
        load(path)
    assert (info.value.key, info.value.line) == (key, line) and fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_a_bad_base_protocol_is_named_in_the_one_line(tmp_path):
    e, shown = _error(tmp_path, TUNE, base=BASE.replace("seed = 7", "seed = -7"))
    assert e.key == "study.protocol" and e.line == line_of(TUNE, "protocol =")
    assert "the base protocol: " in shown and "base.toml:6: protocol.seed: expected an integer" in shown
    e, shown = _error(tmp_path, TUNE, base="[protocol\n")
    assert e.key == "study.protocol" and "TOML syntax error" in shown


def test_grid_budget_is_the_grid_size(tmp_path):
    text = _apply(TUNE, (('sampler = "random"', 'sampler = "grid"'), ("budget = 2", "budget = 50"),
                         ("[0.0, 0.1] }", "[0.0, 0.1], step = 0.05 }")))
    spec = load(write_study(tmp_path, text))
    assert spec.space[0].grid() == [0.0, 0.05, 0.1] and spec.budget == 3


# -- the command line -------------------------------------------------------------------------------------
def _cli(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    return result, result.stderr.strip().splitlines()


@pytest.mark.parametrize("case", ["bad kind", "missing space", "grid without step", "fit every row"])
def test_tune_on_a_bad_study_is_one_error_line(tmp_path, case):
    text, change, *_ = CASES[case]
    path = write_study(tmp_path, _apply(text, change))
    result, lines = _cli("tune", path, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith(f"Error: {path}"), result.output
    assert isinstance(result.exception, SystemExit) and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_tune_on_a_missing_file_is_one_error_line(tmp_path):
    result, lines = _cli("calibrate", tmp_path / "absent.toml")
    assert result.exit_code == 2 and len(lines) == 1 and lines[0].startswith("Error: ") and "cannot read" in lines[0]


def test_a_study_runs_only_with_its_own_command(tmp_path):
    cal = write_study(tmp_path, CALIBRATE, name="c.toml")
    result, lines = _cli("tune", cal, "-o", tmp_path / "out")
    assert result.exit_code == 2 and lines == [f"Error: {cal}: a calibrate study: run it with scooplab calibrate"]
    tune = write_study(tmp_path, TUNE)
    result, lines = _cli("calibrate", tune, "-o", tmp_path / "out")
    assert result.exit_code == 2 and lines == [f"Error: {tune}: a tune study: run it with scooplab tune"]
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_validate_takes_study_files(tmp_path):
    good = write_study(tmp_path, TUNE)
    result, _ = _cli("validate", good)
    assert result.exit_code == 0 and "valid tune study" in result.output
    text, change, *_ = CASES["bad kind"]
    bad = write_study(tmp_path, _apply(text, change), name="bad.toml")
    result, lines = _cli("validate", bad)
    assert result.exit_code == 2 and len(lines) == 1 and lines[0].startswith(f"Error: {bad}")
