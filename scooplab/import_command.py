"""`scooplab import`: logs scooplab did not write (a rig's own logger, a ROS 2 bag) into a run directory."""

from __future__ import annotations

from pathlib import Path

import click

from scooplab.cli_support import fail


def _assignments(items: tuple[str, ...]) -> dict:
    from scooplab.derived import parse_assignment

    out = {}
    for item in items:
        try:
            k, v = parse_assignment(item)
        except ValueError as e:
            fail(str(e))
        out[k] = v
    return out


@click.command("import")
@click.argument("fmt", metavar="FORMAT")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", "run_dir", required=True, type=click.Path(path_type=Path),
              help="Run directory to import into (created; an import directory already there is added to).")
@click.option("--set", "assignments", multiple=True, metavar="KEY=VALUE",
              help="Declare a condition of every trial (repeatable), e.g. --set object=domino_block; "
                   "outcome=success|failure labels the trials, as an operator labels a rig's trial.")
@click.option("--conditions", "conditions_file", type=click.Path(path_type=Path, dir_okay=False),
              help="TOML with [[source]] tables: match = \"GLOB\" (on the path or --source label) and the keys "
                   "to declare for the sources it matches (they win over --set).")
@click.option("--source", "labels", multiple=True, metavar="LABEL",
              help="Where each SOURCE came from, in order (e.g. owner/repo@commit:path), kept in its trial.")
def import_(fmt, sources, run_dir, assignments, conditions_file, labels):
    """Import logs of FORMAT into RUN_DIR: one trial file per log, so report, view, compare, traces, replay
    and the pytest plugin work on it. FORMAT: rosbag2 (a ROS 2 bag in MCAP, with a TOML mapping: see the docs),
    or a format an installed experiment declares (`scooplab list` names them: ddh-logger reads a direct-drive
    hand's logger JSON). A bad log is one line on stderr and nothing is written for it; the others go on (exit 1
    if any failed).

    \b
    Example:
      scooplab import ddh-logger scoop1.json scoop2.json -o runs/rig-scoops \\
          --set object=domino_block --set method=scoop --set outcome=success \\
          --source lab/rig@2022-01-28:scoop1 --source lab/rig@2022-01-28:scoop2
      scooplab import rosbag2 run.mcap --set mapping=rig_topics.toml -o runs/ros
      scooplab traces runs/rig-scoops runs/sim-domino
    """
    from scooplab.importing.run import import_sources, read_conditions
    from scooplab.importing.trials import ImportProblem

    if labels and len(labels) != len(sources):
        fail(f"--source given {len(labels)} times for {len(sources)} SOURCE(s): give one label per source, in order")
    sets = _assignments(assignments)
    try:
        conditions = read_conditions(conditions_file) if conditions_file else []
    except ImportProblem as e:
        fail(str(e))
    seen = {}
    for p in sources:
        if p in seen:
            fail(f"{p} is given twice")
        seen[p] = True

    def each(o):
        if o.problem:
            click.echo(f"Error: {o.problem}", err=True)
        elif o.duplicate_of:
            click.echo(f"{o.source}: the same bytes as trial {o.duplicate_of}, imported once")
        else:
            click.echo(f"{o.source}: {o.layout} -> {o.trial}")

    try:
        outcomes = import_sources(fmt, sources, run_dir, sets=sets, conditions=conditions,
                                  labels=dict(zip(sources, labels, strict=True)) if labels else None, on_each=each)
    except ImportProblem as e:
        fail(str(e))
    bad = sum(1 for o in outcomes if o.problem)
    written = len({o.trial_id for o in outcomes if not o.problem})
    click.echo(f"{written} trial(s) in {run_dir}" + (f"; {bad} source(s) not imported" if bad else ""))
    if bad:
        raise SystemExit(1)
