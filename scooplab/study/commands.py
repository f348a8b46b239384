"""The study commands, `scooplab tune` and `scooplab calibrate` (registered on the `scooplab` group in cli.py):
options, the per-evaluation lines, the closing test, and errors as one line (exit 2)."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import click

from scooplab.extras import require


def _study_options(f):
    for opt in reversed([
        click.argument("study_file", metavar="STUDY.toml", type=click.Path(path_type=Path)),
        click.option("-o", "--out", "study_dir", type=click.Path(path_type=Path), default=None,
                     help="Study directory (default: studies/<study-name>). Running the same command again "
                          "resumes the study."),
        click.option("-j", "--workers", type=click.IntRange(1, 512), default=None,
                     help="Worker processes per evaluation (as for run)."),
        click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
                     help="Where an evaluation's trials run (as for run)."),
        click.option("--address", default=None, metavar="ADDR", help="With --executor ray: the cluster to join."),
        click.option("--budget", type=click.IntRange(1, 100_000), default=None,
                     help="Override the study's budget (evaluations per search)."),
        click.option("--reps", type=click.IntRange(1, 100_000), default=None,
                     help="Override the study's repetitions per condition (for quick looks; a study begun "
                          "with other repetitions needs its own -o)."),
        click.option("--storage", default=None, metavar="URL",
                     help="Optuna storage (default: sqlite:///STUDY_DIR/study.db); e.g. "
                          "postgresql://user:pw@host/db to share one study between machines."),
        click.option("--rerun", type=click.Choice(["all", "failures", "none"]), default="none", show_default=True,
                     help="Which evaluation trials also get a Rerun recording."),
    ]):
        f = opt(f)
    return f


def _run_study(kind, study_file, study_dir, workers, executor, address, budget, reps, storage, rerun):
    # here, not at the top: cli.py registers these commands as it loads (also as __main__, `python -m scooplab.cli`)
    from scooplab.cli_support import Progress as _Progress
    from scooplab.cli_support import fail as _fail
    from scooplab.cli_support import interrupt as _interrupt
    from scooplab.runner import pool
    from scooplab.runner.run_dir import RunDirError
    from scooplab.study import engine
    from scooplab.study.spec import StudyError
    from scooplab.study.spec import load as load_study

    require("optuna", what=f"scooplab {kind}")  # before the study directory exists
    try:
        spec = load_study(study_file)
    except StudyError as e:
        _fail(str(e))
    if spec.sampler == "cmaes":
        require("cmaes", what='sampler = "cmaes"')  # before the study directory exists, as for optuna
    if spec.kind != kind:
        _fail(f"{study_file}: a {spec.kind} study: run it with scooplab {spec.kind}")
    study_dir = study_dir or Path("studies") / spec.name
    options = engine.StudyOptions(study_dir, storage, workers, executor, address, rerun, budget, reps)
    progress = _Progress(label="  trials", transient=True, quiet_resume=True)
    printer = _StudyPrinter(spec, progress)
    study = engine.Study(spec, options, on_eval_start=printer.start, on_eval_end=printer.end,
                         on_start=progress.start, on_progress=progress.update)
    click.echo(f"study {spec.name} ({kind}, {spec.sampler}, budget {study.budget}"
               f"{' per ' + spec.split + ' value' if spec.split else ''}): {study_dir}")
    signal.signal(signal.SIGTERM, _interrupt)
    interrupted = False
    try:
        study.run()
        closing = study.closing()
    except KeyboardInterrupt as e:
        interrupted = getattr(e, "reason", "") or True
    except (engine.StudyRunError, pool.ExecutorError, RunDirError) as e:
        progress.stop()
        _fail(str(e))
    except OSError as e:  # the study directory cannot be written (a full disk, no permission)
        progress.stop()
        _fail(f"{study_dir}: {e.strerror or e}")
    except Exception as e:  # the storage (a database URL that does not answer, a locked file)
        progress.stop()
        if type(e).__module__.startswith(("sqlalchemy", "optuna")):
            _fail(f"the study's storage: {type(e).__name__}: {str(e).splitlines()[0][:300]}")
        raise
    finally:
        progress.stop()
    best = engine.write_best(spec, study_dir, engine.open_storage(study.storage_url))
    if best is not None:
        click.echo(f"best values: {best}  (scooplab run {best} for a full run of them)")
    click.echo(f"report: scooplab report {study_dir}")
    if interrupted:
        if isinstance(interrupted, str):  # the runner's reason (e.g. trials that could not be written)
            click.echo(f"note: {interrupted}", err=True)
        click.echo(f"stopped before the end; to resume, run the same command again (it goes on in {study_dir})",
                   err=True)
        sys.exit(130)
    if closing:
        from scooplab.study.report import closing_lines

        baseline = spec.closing.baseline or "the base protocol's own values"
        click.echo("\n".join(closing_lines(closing, spec.split, baseline)))


class _StudyPrinter:
    """One line per evaluation: its values, its objective, the best so far."""

    def __init__(self, spec, progress):
        self.spec, self.progress = spec, progress

    def start(self, group, number, values, resumed=False):
        from scooplab.study.engine import group_label

        label = group_label(self.spec.split, group)
        shown = ", ".join(f"{k}={_num(v)}" for k, v in values.items())
        again = " (resumed: its finished trials are kept)" if resumed else ""
        what = number if isinstance(number, str) else f"evaluation {number}"
        click.echo(f"{label + ' ' if label else ''}{what}: {shown}{again}")

    def end(self, ev, study):
        self.progress.stop()
        d = ev.detail
        if d.get("infeasible"):
            what = f"infeasible, scored {_num(ev.value)}: {d['infeasible']}"
        elif self.spec.kind == "tune":
            what = f"success {100 * ev.value:.1f} % ({d.get('successes')}/{d.get('trials')})"
        elif "fit_logs" in d:  # a trace calibration
            what = (f"summed squared trace error {ev.value:.2f} over {d.get('fit_logs')} fit logs "
                    f"(RMS {_num(d.get('fit_trace_error'))} spreads)")
        else:
            what = (f"deviance {ev.value:.2f} on {d.get('fit_rows')} fit rows "
                    f"({d.get('fit_rows_within_15pp')} within 15 pp)")
        if study is None:  # a closing run
            click.echo(f"  -> success {100 * ev.value:.1f} % ({d.get('successes')}/{d.get('trials')}), "
                       f"{ev.wall_time_s:.1f} s")
            return
        try:
            best = study.best_trial
            shown = f"{100 * best.value:.1f} %" if self.spec.kind == "tune" else f"{best.value:.2f}"
            best_txt = f"; best so far {shown} ({best.user_attrs.get('eval_dir', best.number)})"
        except ValueError:
            best_txt = ""
        state = " [pruned]" if ev.state == "pruned" else ""
        click.echo(f"  -> {what}{state}, {ev.wall_time_s:.1f} s{best_txt}")


def _num(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


@click.command()
@_study_options
def tune(study_file, study_dir, workers, executor, address, budget, reps, storage, rerun):
    """Search controller settings that maximise the success rate over the study's conditions.

    Each evaluation is an ordinary run (STUDY_DIR/evals/NNNN) of the base protocol with the sampled values;
    the study lives in Optuna's storage, and the same command resumes it. Several processes or machines
    given one --storage work on one study together. The best values go to STUDY_DIR/best.toml.

    \b
    Example:
      scooplab tune my-tune.toml -j 2
      scooplab tune my-tune.toml --budget 4 --reps 2 -o studies/quick     # a quick look
      scooplab report studies/my-tune
    """
    _run_study("tune", study_file, study_dir, workers, executor, address, budget, reps, storage, rerun)


@click.command()
@_study_options
def calibrate(study_file, study_dir, workers, executor, address, budget, reps, storage, rerun):
    """Fit the simulation's assumed constants to a reference table on the study's fit rows.

    Minimises the binomial deviance (the G statistic of each fit row's 2x2 table, summed) between the
    evaluation's outcomes and the reference (the paper's Table I or a run directory). Every other row is
    held out: it never enters the objective. `scooplab run STUDY_DIR/best.toml` is the full run the
    held-out claim rests on.

    \b
    Example:
      scooplab calibrate my-calibration.toml -j 2
      scooplab report studies/my-calibration --format md
    """
    _run_study("calibrate", study_file, study_dir, workers, executor, address, budget, reps, storage, rerun)
