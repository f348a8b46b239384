"""A researcher's first hour (issue 21), as they meet it: resume that resumes, the model a run used, a missing
extra, one `Error:` style, `scooplab test -j`. Each test runs the user's command and checks what they see."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from scooplab.cli import main

GOLDEN = Path(__file__).parent / "golden"

MINE = """
[protocol]
name = "mine"
scene = "tactile_ball"
seed = 5

[[conditions]]
controller = "reactive"
ball_speed_m_s = 0.7
offset_mm = [5.0, 30.0]
repetitions = 2

[outcome]
hold_s = 0.2
"""


def _scooplab(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.Popen([sys.executable, "-m", "scooplab", *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


@pytest.mark.slow
def test_the_same_command_resumes_a_run_stopped_by_ctrl_c(tmp_path):
    (tmp_path / "mine.toml").write_text(MINE)
    cmd = ["run", "mine.toml", "--reps", "6", "-j", "1", "--no-report"]  # 12 trials of ~0.25 s
    p = _scooplab(*cmd, cwd=tmp_path)
    trials = None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # stop it once a trial is written, as a user's Ctrl-C would
        found = list(tmp_path.glob("runs/mine/*/trials/*.mcap"))
        if found:
            trials = found[0].parent
            break
        time.sleep(0.05)
    assert trials is not None, "no trial was written"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode in (1, 130), (out, err)
    hint = re.search(r"^stopped before the end; to resume: (scooplab run .*)$", err, re.M)
    assert hint, err
    run_dir = trials.parent.relative_to(tmp_path)
    assert shlex.split(hint.group(1)) == ["scooplab", *cmd[:1], "mine.toml", "-o", str(run_dir), "-j", "1",
                                          "--reps", "6", "--no-report"]
    done = len(list(trials.glob("*.mcap")))
    assert 1 <= done < 12

    # the user types the same command again, without -o: it finds its own unfinished run
    again = _scooplab(*cmd, cwd=tmp_path)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, (out, err)
    assert f"resuming the unfinished run of this protocol in {run_dir}" in out
    assert f"resuming: {done} of 12 trials already finished" in out
    ran = re.search(r"^12 of 12 trials finished \((.*) this time\)", out, re.M)
    assert ran and sum(int(n) for n in re.findall(r"(\d+) \w+", ran[1])) == 12 - done, out
    assert sorted(p.name for p in (tmp_path / "runs" / "mine").iterdir()) == [run_dir.name]  # no second run

    # a finished run is not resumed: the same command starts a new one
    third = _scooplab(*cmd, cwd=tmp_path)
    out, err = third.communicate(timeout=300)
    assert third.returncode == 0 and "resuming the unfinished" not in out, (out, err)
    assert len(list((tmp_path / "runs" / "mine").iterdir())) == 2


def test_a_run_states_the_model_it_runs_on(tmp_path):
    (tmp_path / "mine.toml").write_text(MINE)
    r = CliRunner().invoke(main, ["run", str(tmp_path / "mine.toml"), "--reps", "1", "-j", "1", "--no-report",
                                  "-o", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    model = [line for line in r.output.splitlines() if line.startswith("model: ")]
    assert len(model) == 1 and "tactile_ball" in model[0] and "declared" in model[0], r.output


def _without(module: str) -> str:
    """Python code that makes `module` unimportable, as on a machine without its extra."""
    return f"""
import sys
class _Gone:
    def find_spec(self, name, path=None, target=None):
        if name == {module!r} or name.startswith({module!r} + "."):
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, _Gone())
from scooplab.cli import main
main()
"""


@pytest.mark.parametrize("module,args,expected", [
    ("optuna", ["calibrate", "{root}/scooplab/protocols/studies/tactile-calibrate-small.toml", "-o", "{tmp}/s"],
     "Error: scooplab calibrate needs optuna, which is not installed: pip install 'scooplab[study]'"),
    ("optuna", ["tune", "{root}/scooplab/protocols/studies/tactile-fig3-tune.toml", "-o", "{tmp}/s"],
     "Error: scooplab tune needs optuna, which is not installed: pip install 'scooplab[study]'"),
    ("pytest", ["test", "{golden}"],
     "Error: scooplab test needs pytest, which is not installed: pip install 'scooplab[test]'"),
    ("ray", ["run", "--executor", "ray", "--reps", "1", "-o", "{tmp}/s"],
     "Error: --executor ray needs ray, which is not installed: pip install 'scooplab[ray]'"),
])
def test_a_missing_extra_is_one_line_naming_it_and_writes_nothing(tmp_path, module, args, expected):
    root = Path(__file__).resolve().parents[1]
    args = [a.format(root=root, tmp=tmp_path, golden=GOLDEN) for a in args]
    r = subprocess.run([sys.executable, "-c", _without(module), *args], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == expected, r.stderr
    assert not (tmp_path / "s").exists() and not (tmp_path / "studies").exists() and not (tmp_path / "runs").exists()


def test_a_lazy_import_of_a_missing_extra_anywhere_is_one_line(monkeypatch):
    """The CLI's one place: a command that meets a missing listed module after its own checks still prints one
    line naming the extra, not a traceback."""
    import scooplab.cli as cli

    def boom(*a, **k):
        raise ModuleNotFoundError("No module named 'serial'", name="serial")

    monkeypatch.setattr(cli, "_load", boom)
    r = CliRunner().invoke(main, ["list", "mine.toml"])
    assert r.exit_code == 2 and r.stderr == ("Error: pyserial is needed, which is not installed: "
                                             "pip install 'scooplab[rig]'\n"), r.output


@pytest.mark.parametrize("args", [["run", "nope.toml"], ["validate", "nope.toml"], ["list", "nope.toml"],
                                  ["run", "--reps", "0"], ["report"], ["frobnicate"]])
def test_every_user_error_reads_the_same(tmp_path, args):
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("Error: ") and "Traceback" not in r.output, r.stderr


@pytest.mark.slow
def test_scooplab_test_takes_workers(tmp_path):
    trials = tmp_path / "run" / "trials"
    trials.mkdir(parents=True)
    golden = sorted(GOLDEN.glob("*.mcap"))
    for f in golden:
        (trials / f.name).write_bytes(f.read_bytes())
    p = _scooplab("test", str(tmp_path / "run"), "-j", "2", "--no-resim", cwd=tmp_path)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, (out, err)
    assert re.search(rf"\b{len(golden)} passed\b", out), out
