"""The `scooplab` command line: run, list, validate, report, replay.

User errors (a bad protocol, an unreadable log, a wrong run directory) print one line and exit with code 2;
a failed replay check exits 1.
"""

from __future__ import annotations

import shlex
import signal
import sys
from pathlib import Path

import click

from scooplab.cli_support import Group, Progress, embedded_protocol, fail, interrupt, is_study_file
from scooplab.extras import require
from scooplab.protocol import ProtocolError
from scooplab.protocol import load as load_protocol


def _load(path: Path | None):
    try:
        return load_protocol(path or embedded_protocol())
    except ProtocolError as e:
        fail(str(e))


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 110})
@click.version_option(package_name="scooplab")
def main():
    """Run, log, replay and report dynamic-grasping experiments.

    \b
    Example:
      scooplab list                       # the installed experiments, their scenes and shipped protocols
      scooplab run                        # the quickstart protocol, then its report
      scooplab run my.toml -j 2 -o runs/mine
      scooplab report runs/mine --format md
    """


@main.command()
@click.argument("protocol", type=click.Path(path_type=Path), required=False)
@click.option("-o", "--out", "run_dir", type=click.Path(path_type=Path),
              help="Run directory (default: runs/<protocol-name>/<timestamp>). An existing one is resumed.")
@click.option("-j", "--workers", type=click.IntRange(1, 512), default=None,
              help="Worker processes (default: one per core; 1 runs in this process). With --executor ray: "
                   "the CPUs of the local Ray instance the run starts.")
@click.option("--reps", type=click.IntRange(1, 100_000), default=None,
              help="Override the repetitions of every condition (for quick looks).")
@click.option("--rerun", default="none", show_default=True, metavar="all|failures|none|live[=HOST:PORT]",
              callback=lambda ctx, param, v: _rerun_choice(v),
              help="Which trials also get a Rerun recording (.rrd) as they run. Any trial's recording can be "
                   "built later from its MCAP: scooplab replay TRIAL --rrd OUT.rrd (~0.1 s). live: stream each "
                   "trial as it runs to a new Rerun viewer (needs a display), live=HOST:PORT or a URL: to a "
                   "running viewer or server; trials then run one at a time in this process (one viewer shows "
                   "one trial at a time: -j > 1 is refused), the layout is the recording's.")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              help="Where trials run: this machine's processes, or Ray tasks (needs the ray extra).")
@click.option("--address", default=None, metavar="ADDR",
              help="With --executor ray: the cluster to join (auto, HOST:6379, ray://HOST:10001); default: "
                   "a local Ray.")
@click.option("--report/--no-report", default=True, show_default=True,
              help="Print the report when the run is complete.")
@click.option("--log-time", type=click.Choice(["relative", "wall"]), default="relative", show_default=True,
              help="MCAP log times: relative (each trial from 0) or wall (from the trial's start, Unix time, so "
                   "Foxglove shows the date; recorded in the trial's metadata). The trials' data is the same.")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE",
              help="Set a declared parameter for this run (repeatable; VALUE as in TOML, or a plain word). The "
                   "derived protocol, not the file, is what the trials carry.")
def run(protocol, run_dir, workers, reps, rerun, executor, address, report, log_time, assignments):
    """Run every trial of PROTOCOL (default: the installed experiments' quickstart protocol).

    Each finished trial is RUN_DIR/trials/<trial-id>.mcap (+ .rrd with --rerun). The same command resumes a
    run it was stopped in (without -o: the newest run of this protocol under runs/<name>/, if unfinished):
    finished trials are kept, missing or partial ones run.

    \b
    Example:
      scooplab run my.toml -o runs/t1 -j 2 --rerun failures
      scooplab run my.toml -o runs/t1 --executor ray --address ray://head:10001
      scooplab run my.toml --set hold_s=0.5 --reps 2          # a one-off variation, a quick look
      scooplab run my.toml --log-time wall                    # Foxglove's timeline shows the date
    """
    from scooplab.runner import pool
    from scooplab.runner.run_dir import RunDirError, default_run_dir

    proto = _with_assignments(_load(protocol), assignments)
    if executor == "ray":
        require("ray", what="--executor ray")
    live = None
    if rerun.startswith("live"):  # before any trial runs: one line if no viewer can be reached or started
        from scooplab.log.rerun_live import LiveError, open_stream

        try:
            live = open_stream(rerun, workers=workers, executor=executor)
        except LiveError as e:
            fail(str(e))
        click.echo(f"live: each trial streams to the Rerun viewer at {live.url} as it runs")
    if run_dir is None:
        run_dir, resuming = default_run_dir(proto, reps=reps)
        if resuming:
            click.echo(f"resuming the unfinished run of this protocol in {run_dir} (-o DIR runs elsewhere)")
    click.echo(f"run directory: {run_dir}")
    click.echo(_model_line(proto))
    signal.signal(signal.SIGTERM, interrupt)  # a scheduler's stop ends the run as cleanly as Ctrl-C
    progress = Progress()
    try:
        result = pool.run(proto, run_dir, workers=workers, reps=reps, rerun="none" if live else rerun,
                          executor=executor, address=address, on_start=progress.start, on_progress=progress.update,
                          log_time=log_time, live=live)
    except (RunDirError, pool.ExecutorError) as e:
        fail(str(e))
    except OSError as e:
        fail(f"{run_dir}: {e.strerror or e}")
    finally:
        progress.stop()
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    finished = {k: v for k, v in sorted(result.counts.items()) if k != pool.UNWRITTEN}
    counts = ", ".join(f"{v} {k}" for k, v in finished.items()) or "nothing new"
    click.echo(f"{result.already_done + sum(finished.values())} of {result.total} trials finished "
               f"({counts} this time) in {run_dir}")
    if rerun == "none" and finished:
        click.echo("no Rerun recordings (--rerun failures|all writes them as trials run); any trial's, from its log: "
                   "scooplab replay TRIAL.mcap --rrd TRIAL.rrd")
    if result.interrupted:
        again = _run_command(click.get_current_context().params, run_dir)
        click.echo(f"stopped before the end; to resume: {shlex.join(again)}", err=True)
        sys.exit(130 if result.counts.get(pool.UNWRITTEN, 0) == 0 else 1)
    if report:
        from scooplab.report.summary import build

        click.echo(build(run_dir, "table", run_dir / "report"))
        click.echo(f"report files: {run_dir / 'report'}")


def _rerun_choice(value: str) -> str:
    """`--rerun`: all, failures, none, live or live=TARGET (TARGET is checked when the run opens it)."""
    if value in ("all", "failures", "none", "live") or value.startswith("live="):
        return value
    raise click.BadParameter(f"{value!r} is not one of all, failures, none, live, live=HOST:PORT")


def _run_command(p: dict, run_dir: Path) -> list[str]:
    """The `scooplab run` command that resumes this run: its options `p` as given, and its run directory."""
    argv = ["scooplab", "run"] + ([str(p["protocol"])] if p["protocol"] else []) + ["-o", str(run_dir)]
    for flag, key, default in (("-j", "workers", None), ("--reps", "reps", None), ("--rerun", "rerun", "none"),
                               ("--executor", "executor", "local"), ("--address", "address", None),
                               ("--log-time", "log_time", "relative")):
        if p[key] != default:
            argv += [flag, str(p[key])]
    for a in p["assignments"]:
        argv += ["--set", a]
    return argv + ([] if p["report"] else ["--no-report"])


def _model_line(proto) -> str:
    """Which model the run's trials use: calibrated (by which study, to which values) or the declared values."""
    from scooplab.calibrations import describe_model

    return describe_model(proto.scene, proto.calibration.record() if proto.calibration else None)


def _with_assignments(proto, assignments):
    """The protocol with `--set NAME=VALUE` applied (validated like the file; one line and exit 2 if bad)."""
    if not assignments:
        return proto
    from scooplab.derived import parse_assignment, with_values

    values = {}
    try:
        for a in assignments:
            name, value = parse_assignment(a)
            values[name] = value
        return with_values(proto, values)
    except ValueError as e:
        fail(str(e))
    except ProtocolError as e:
        fail(str(e))


@main.group()
def hw():
    """The real rig: check its boards, or emulate them.

    \b
    Examples:
      scooplab hw emulate --boards 2      # serve two ODrive boards on ptys (paths printed first)
      scooplab hw check /dev/ttyACM0 /dev/ttyACM1
      scooplab hw check --rig rigs/my-rig.toml
    """


@hw.command()
@click.option("--boards", type=click.IntRange(1, 8), default=2, show_default=True, help="Boards to serve.")
@click.option("--fw", "fw", type=click.Choice(["0.5.1", "0.5.2", "0.5.6"]), default="0.5.1", show_default=True,
              help="Firmware to emulate (reply formats).")
@click.option("--world", is_flag=True,
              help="Back the two boards with the rig's simulated hand and object, and serve the arm and the "
                   "scene's ground truth on one more pty (printed last).")
@click.option("--no-stdin-watch", is_flag=True,
              help="Do not stop at the end of stdin; serve until SIGINT/SIGTERM (from a script, nohup, a service).")
def emulate(boards, fw, world, no_stdin_watch):
    """Serve emulated ODrive boards (ASCII protocol) on pseudo-terminals until stopped.

    Prints each board's device path, one per line, then serves (each axis: the simulation's ODrive 0.5
    model on a free rotor, or with --world the motors of the simulated hand) until Ctrl-C, SIGTERM or the
    end of stdin (so a parent holding its stdin takes it along when it dies; a terminal's is not watched).
    A stdin at its end from the start (a script's, nohup's, a service's) stops it at once, with a message:
    there, use --no-stdin-watch.

    \b
    Example:
      scooplab hw emulate --boards 2
      scooplab hw emulate --world        # L board, R board, then the world link
      nohup scooplab hw emulate --no-stdin-watch > ptys.txt &    # until kill -TERM
    """
    from scooplab.hw.emulator import serve

    if world and boards != 2:
        fail("--world: the hand has two boards (--boards 2)")
    why = serve(boards, tuple(int(x) for x in fw.split(".")), world=world, watch_stdin=not no_stdin_watch)
    if why is not None:
        click.echo(f"scooplab hw emulate: stopped because {why}; to serve until SIGINT/SIGTERM instead (a script, "
                   "nohup, a service), add --no-stdin-watch", err=True)


@hw.command()
@click.argument("ports", nargs=-1)
@click.option("--rig", type=click.Path(path_type=Path), default=None, help="Take the ports from a rig file.")
@click.option("--timeout", "timeout_s", type=click.FloatRange(0.001, 10.0), default=0.1, show_default=True,
              help="Deadline per board call, s.")
def check(ports, rig, timeout_s):
    """Find the boards and print firmware, bus voltage, axis states, encoder positions and errors.

    Exit status 0 when every board answers without axis errors, 1 otherwise, 2 for bad input.

    \b
    Example:
      scooplab hw check /dev/ttyACM0 /dev/ttyACM1
    """
    from scooplab.hw.check import check_boards

    ports = list(ports)
    if rig is not None:
        from scooplab.hw.rig_config import RigConfigError, load

        try:
            cfg = load(rig)
        except RigConfigError as e:
            fail(str(e))
        if cfg.transport != "ascii":
            fail(f"{rig}: hw check speaks the ASCII transport; this rig uses {cfg.transport}")
        ports += [cfg.boards["L"], cfg.boards["R"]]
    if not ports:
        fail("give the boards' ports, or --rig FILE")
    lines, healthy = check_boards(ports, timeout_s)
    click.echo("\n".join(lines))
    sys.exit(0 if healthy else 1)


@main.command("list")
@click.argument("protocol", type=click.Path(path_type=Path), required=False)
@click.option("--reps", type=click.IntRange(1, 100_000), default=None, help="As for run.")
def list_(protocol, reps):
    """List PROTOCOL's conditions and its trial count; without PROTOCOL, the installed experiments with their
    scenes, controllers, criteria, papers and shipped protocols.

    \b
    Example:
      scooplab list
      scooplab list
      scooplab list my.toml
    """
    if protocol is None:
        from scooplab import registry

        for line in registry.describe():
            click.echo(line)
        return
    proto = _load(protocol)
    specs = proto.trials(reps)
    click.echo(f"{proto.name} (paper {proto.paper or '-'}, scene {proto.scene}, seed {proto.seed}): "
               f"{len(specs)} trials")
    for c in proto.conditions:
        n = reps or c.repetitions
        factors = []
        for k, v in c.values.items():
            factors.append(f"{k} x{len(v)}" if isinstance(v, list) else f"{k}={v}")
            n *= len(v) if isinstance(v, list) else 1
        click.echo(f"  [{c.index + 1}] {c.controller}: {', '.join(factors)}, "
                   f"{reps or c.repetitions} reps -> {n} trials")


@main.command()
@click.argument("protocol", type=click.Path(path_type=Path))
def validate(protocol):
    """Check PROTOCOL (or a study file) without running it (exit 2 and one line naming the problem if bad).

    \b
    Example:
      scooplab validate my.toml
      scooplab validate my-study.toml
    """
    if is_study_file(protocol):
        from scooplab.study.spec import StudyError
        from scooplab.study.spec import load as load_study

        try:
            spec = load_study(protocol)
        except StudyError as e:
            fail(str(e))
        groups = f", split by {spec.split}" if spec.split else ""
        click.echo(f"{protocol}: valid {spec.kind} study over {spec.protocol.path.name}, budget {spec.budget}"
                   f"{groups}: " + "; ".join(d.describe() for d in spec.space))
        return
    proto = _load(protocol)
    n = sum(cond.repetitions for cond, *_ in proto.combinations())  # counted, not built: 2e6 trials take ms
    click.echo(f"{protocol}: valid, {n} trials")


from scooplab.check_command import check_command  # noqa: E402
from scooplab.import_command import import_  # noqa: E402
from scooplab.params_command import params  # noqa: E402
from scooplab.replay_command import replay  # noqa: E402
from scooplab.report.command import report  # noqa: E402
from scooplab.scaffold import new  # noqa: E402
from scooplab.study.commands import calibrate, tune  # noqa: E402  (they use this module's helpers)
from scooplab.testing_command import test  # noqa: E402
from scooplab.traces.command import traces  # noqa: E402
from scooplab.view import view  # noqa: E402

main.add_command(tune)
main.add_command(calibrate)
main.add_command(test)
main.add_command(view)
main.add_command(replay)
main.add_command(params)
main.add_command(report)
main.add_command(new)
main.add_command(check_command)
main.add_command(import_)
main.add_command(traces)


if __name__ == "__main__":
    main()
