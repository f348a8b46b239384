"""Units everywhere and Foxglove-friendly MCAP (issue 14, parts 2 and 3).

Every declared field has a unit, and the units reach the MCAP channel metadata, the read-back log and the
DataFrames; the ROS 2 schemas keep the field names readable (nested messages, fixed arrays) and the official
ros2 decoder reads every message to the same values; `phase` carries its names; paper B's scene has a floor;
`--log-time wall` moves only the MCAP log times; the shipped Foxglove layouts name only paths that exist.
"""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from scooplab import controllers, sim
from scooplab.log import mcap_format as fmt
from scooplab.log.mcap_io import (
    LogError,
    channel_frames,
    check_trial,
    encode_trial,
    read_meta,
    read_trial,
    ros_paths,
    write_trial,
)
from scooplab.log.trial_log import Channel, TrialLog
from scooplab.log.units import POSE_UNITS, Field, Fields, label_of, unit_of
from scooplab.protocol import load
from scooplab.replay import replay
from scooplab.runner import pool
from scooplab.runner.trial import run_trial
from tests.mcap_samples import assert_same_log, make_log

HERE = Path(__file__).parent
GOLDEN = sorted((HERE / "golden").glob("*.mcap"))
LAYOUTS = Path(sim.__file__).parent.parent / "protocols" / "foxglove"
PROTOCOLS = {"B": HERE / "golden" / "golden.toml", "A": HERE / "golden" / "golden_scoop.toml"}
# SI, the ODrive's own on the DDH hand, "1" for dimensionless: a typo or an undeclared "" fails
UNITS = {"s", "m", "m/s", "m/s^2", "N", "N m", "rad", "rad/s", "A", "V", "1",
         "turns", "turns/s", "(turn/s)/turn", "Nm/(turn/s)", "1/s"}


def _declared() -> list[tuple[str, str, object]]:
    out = []
    for scene in ("tactile_ball", "ddh_scoop", "ddh_rig"):
        plant = sim.plant_class(scene)
        out += [(scene, "obs", plant.obs_fields), (scene, "truth", plant.truth_fields)]
    out += [(name, "cmd", ctrl.COMMAND_FIELDS) for name, ctrl in controllers.REGISTRY.items()]
    return out


def _expected_path(name: str) -> str:
    parts = name.split(".")
    leaf, _, index = parts[-1].partition("[")
    return ".".join(fmt.ros_identifier(p) for p in [*parts[:-1], leaf]) + (f"[{index}" if index else "")


@pytest.mark.parametrize("owner,channel,fields", _declared(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_declared_field_has_a_unit_and_a_readable_path(owner, channel, fields):
    assert isinstance(fields, Fields), f"{owner} {channel}: declare the fields with scooplab.log.units.Fields"
    bad = {f: u for f, u in zip(fields, fields.units, strict=True) if u not in UNITS}
    assert not bad, f"{owner} {channel}: units missing or not in the vocabulary: {bad}"
    assert len(set(fields)) == len(fields)
    # names by pad and joint are in the labels; the paths keep the names' structure (no flat fallback)
    assert [_expected_path(f) for f in fields] == ros_paths(fields)
    assert pickle.loads(pickle.dumps(fields)).units == fields.units  # workers get them whole


def test_indexed_fields_are_labelled_by_pad_and_joint():
    obs = sim.plant_class("tactile_ball").obs_fields
    assert label_of(obs, "pad_force[0]") == "pad force, left proximal"
    assert label_of(obs, "q[5]") == "joint angle, right distal"
    assert label_of(obs, "tau[3]") == "joint torque, right proximal"
    assert (unit_of(obs, "pad_force[0]"), unit_of(obs, "q[5]"), unit_of(obs, "tau[3]")) == ("N", "rad", "N m")
    cmd = controllers.REGISTRY["scooping"].COMMAND_FIELDS
    assert (unit_of(cmd, "L0.input_pos"), unit_of(cmd, "R1.pos_gain"), unit_of(cmd, "arm.acc")) == (
        "turns", "(turn/s)/turn", "m/s^2")
    with pytest.raises(KeyError):
        unit_of(obs, "no such field")


# ------------------------------------------------------------------------------------------ real trials


@pytest.fixture(scope="module")
def trials(tmp_path_factory) -> dict[str, tuple[TrialLog, Path]]:
    """One fresh trial of each paper (the golden protocols' first), as logged and as written."""
    out = {}
    for paper, toml in PROTOCOLS.items():
        protocol = load(toml)
        log = run_trial(protocol, protocol.trials()[0])
        path = tmp_path_factory.mktemp(paper) / "trial.mcap"
        write_trial(path, log)
        out[paper] = (log, path)
    return out


def _declared_units(log: TrialLog, channel: str) -> tuple[str, ...]:
    plant = sim.plant_class(log.meta["scene"])
    if channel == "truth_poses":
        return tuple(POSE_UNITS[f.rpartition(".")[2]] for f in log.channels[channel].fields)
    return {"obs": plant.obs_fields, "truth": plant.truth_fields,
            "cmd": controllers.REGISTRY[log.meta["controller"]].COMMAND_FIELDS}[channel].units


@pytest.mark.parametrize("paper", ["A", "B"])
def test_units_reach_the_mcap_metadata_the_log_and_the_frames(trials, paper):
    log, path = trials[paper]
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == fmt.PROFILE
        meta = {c.topic: c.metadata for c in reader.get_summary().channels.values()}
    read = read_trial(path)
    frames = channel_frames(path)
    for name in ("obs", "cmd", "truth", "truth_poses"):
        units = _declared_units(log, name)
        assert units and all(units)
        assert json.loads(meta[f"/{name}"]["scooplab.units"]) == list(units)
        assert read.channels[name].units == units
        df = frames[name]
        assert [df.attrs["units"][f] for f in read.channels[name].fields] == list(units)
        assert df.attrs["units"]["time_s"] == "s"
        assert df[df["tick"] < 10].attrs["units"] == df.attrs["units"]  # carried through a selection
    assert_same_log(log, read)
    for name, ch in log.channels.items():
        assert (read.channels[name].labels, read.channels[name].states) == (ch.labels, ch.states)
    assert read.scenery == log.scenery


@pytest.mark.parametrize("paper", ["A", "B"])
def test_phase_is_named_in_the_schema_the_metadata_and_the_frames(trials, paper):
    log, path = trials[paper]
    names = dict(controllers.REGISTRY[log.meta["controller"]].COMMAND_FIELDS.states["phase"])
    assert names[0] == ("wait" if paper == "B" else "prescoop")
    with open(path, "rb") as f:
        reader = make_reader(f)
        channel = next(c for c in reader.get_summary().channels.values() if c.topic == "/cmd")
        schema = reader.get_summary().schemas[channel.schema_id]
    lines = schema.data.decode().split(fmt.MSG_SEPARATOR)[0].splitlines()
    at = lines.index("float64 phase")
    # Foxglove names a value by the constants of the field's type right before it
    assert lines[at - len(names): at] == [f"float64 {n.upper()}={c}" for c, n in sorted(names.items())]
    assert json.loads(channel.metadata["scooplab.states"]) == {"phase": {str(c): n for c, n in names.items()}}
    assert channel_frames(path)["cmd"].attrs["states"] == {"phase": names}
    logged = {int(v) for v in log.channels["cmd"].column("phase")}
    assert logged <= set(names) and len(logged) > 1


def _resolve(msg, path: str):
    for part in path.split("."):
        name, _, index = part.partition("[")
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index[:-1])]
    return msg


@pytest.mark.parametrize("paper", ["A", "B"])
def test_the_ros2_decoder_reads_every_message_at_the_readable_paths(trials, paper):
    decoder = pytest.importorskip("mcap_ros2.decoder", reason="mcap-ros2-support is not installed")
    log, path = trials[paper]
    seen = dict.fromkeys(log.channels, 0)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[decoder.DecoderFactory()])
        topics = [f"/{name}" for name in log.channels]
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            ch = log.channels[channel.topic[1:]]
            row = int(np.searchsorted(ch.tick, message.sequence))
            got = [_resolve(decoded, p) for p in ros_paths(ch.fields)]
            assert decoded.time_s == ch.time_s[row]
            assert np.array(got).tobytes() == ch.values[row].tobytes(), (channel.topic, message.sequence)
            seen[channel.topic[1:]] += 1
    assert seen == {name: len(ch) for name, ch in log.channels.items()}


def _node(script: str, *args: str) -> str | None:
    """stdout of `node -e script args`, or None without node or the npm packages it requires (they are found
    where node looks, e.g. NODE_PATH=.../node_modules after `npm install @foxglove/schemas @foxglove/rosmsg
    @foxglove/rosmsg2-serialization @mcap/core @mcap/nodejs @mcap/support`)."""
    node = shutil.which("node")
    if node is None:
        return None
    try:
        done = subprocess.run([node, "-e", script, *args], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout if done.returncode == 0 else None


def _foxglove_schemas() -> dict | None:
    """The official JSON schemas of the npm package @foxglove/schemas, if node finds it (else None)."""
    out = _node("const j = require('@foxglove/schemas/jsonschema');"
                "process.stdout.write(JSON.stringify({tf: j.FrameTransforms, scene: j.SceneUpdate}))")
    return None if out is None else json.loads(out)


# Foxglove's own reading path: @mcap/core, the @foxglove/rosmsg parser, the @foxglove/rosmsg2-serialization reader
FOXGLOVE_DECODE = """
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers } = require("@mcap/support");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
(async () => {
  const handle = await require("node:fs/promises").open(process.argv[1], "r");
  const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle),
    decompressHandlers: await loadDecompressHandlers() });
  const readers = new Map(), out = { enums: {}, last: {} };
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (schema.encoding !== "ros2msg") continue;
    const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(id, new MessageReader(defs));
    out.enums[ch.topic] = defs[0].definitions.filter((f) => f.isConstant).map((f) => [f.name, f.value]);
  }
  for await (const m of reader.readMessages()) {
    const r = readers.get(m.channelId);
    if (r) out.last[reader.channelsById.get(m.channelId).topic] = r.readMessage(m.data);
  }
  await handle.close();
  console.log(JSON.stringify(out, (k, v) => (ArrayBuffer.isView(v) ? Array.from(v) : v)));
})().catch((e) => { console.error(String(e)); process.exit(1); });
"""


@pytest.mark.parametrize("paper", ["A", "B"])
def test_foxglove_own_readers_decode_the_readable_schemas(trials, paper):
    log, path = trials[paper]
    out = _node(FOXGLOVE_DECODE, str(path))
    if out is None:
        pytest.skip("node with @mcap/core, @foxglove/rosmsg and @foxglove/rosmsg2-serialization not found")
    got = json.loads(out)
    names = controllers.REGISTRY[log.meta["controller"]].COMMAND_FIELDS.states["phase"]
    assert got["enums"]["/cmd"] == [[n.upper(), c] for c, n in sorted(names.items())]
    for name, ch in log.channels.items():
        msg = got["last"][f"/{name}"]
        for field, p in zip(ch.fields, ros_paths(ch.fields), strict=True):
            value = msg
            for part in p.split("."):
                key, _, index = part.partition("[")
                value = value[key] if not index else value[key][int(index[:-1])]
            assert value == ch.values[-1, ch.fields.index(field)], (name, field, p)


@pytest.mark.parametrize("paper", ["A", "B"])
def test_the_3d_views_match_the_foxglove_schemas_and_paper_b_has_a_floor(trials, paper):
    log, path = trials[paper]
    official = _foxglove_schemas()
    with open(path, "rb") as f:
        views = [(s, c.topic, json.loads(m.data)) for s, c, m in make_reader(f).iter_messages(topics=["/tf", "/scene"])]
    assert {t for _, t, _ in views} == {"/tf", "/scene"}
    for schema, topic, msg in views:
        jsonschema.validate(msg, json.loads(schema.data))
        if official is not None:
            jsonschema.validate(msg, official["tf" if topic == "/tf" else "scene"])
    entities = {e["id"]: e for _, t, m in views if t == "/scene" for e in m["entities"]}
    if paper == "A":
        assert "ground" not in entities and "table" in entities  # the table is paper A's floor
        return
    floor = entities["ground"]
    assert floor["frame_id"] == "world"
    cube = floor["cubes"][0]
    top = cube["pose"]["position"]["z"] + cube["size"]["z"] / 2
    assert abs(top) < 1e-12  # the physics' ground plane
    x0, half = cube["pose"]["position"]["x"], cube["size"]["x"] / 2
    ball_x = log.channels["truth"].column("ball.x")
    assert x0 - half < ball_x.min() and ball_x.max() < x0 + half  # under the whole of the ball's path


def test_new_logs_round_trip_labels_states_and_scenery(tmp_path):
    log = make_log(80)
    log.channels["cmd"] = Channel(("grip.width", "phase"), log.channels["cmd"].tick[:10],
                                  log.channels["cmd"].time_s[:10], np.zeros((10, 2)), ("m", "1"),
                                  ("gripper width", "phase"), {"phase": {0: "open", 1: "closed"}})
    log.scenery = [log.geometry[1].__class__("floor", "box", (1.0, 1.0, 0.01), (0.2, 0.4, 0.3, 1.0),
                                             (0.0, 0.0, -0.005, 0.0, 0.0, 0.0, 1.0))]
    write_trial(tmp_path / "t.mcap", log)
    back = read_trial(tmp_path / "t.mcap")
    assert_same_log(log, back)
    assert back.channels["cmd"].labels == ("gripper width", "phase")
    assert back.channels["cmd"].states == {"phase": {0: "open", 1: "closed"}}
    assert back.scenery == log.scenery
    assert unit_of(back.channels["cmd"], "grip.width") == "m" and unit_of(back.channels["truth_poses"], "ball.px") == ""


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem[:30])
def test_old_golden_files_read_with_todays_names(path):
    """Written before units and readable names: flat ROS names, `[]` units. The names are today's (none was
    renamed: the controllers, and these files' replays, read them), units read as undeclared."""
    log = read_trial(path)
    assert check_trial(path) == (True, "")
    plant = sim.plant_class(log.meta["scene"])
    assert log.channels["obs"].fields == tuple(plant.obs_fields)
    assert log.channels["truth"].fields == tuple(plant.truth_fields)
    assert log.channels["cmd"].fields == tuple(controllers.REGISTRY[log.meta["controller"]].COMMAND_FIELDS)
    if log.channels["obs"].units:  # regenerated since (paper A's, issue 13): today's units, read back
        assert unit_of(log.channels["obs"], "t") == "s"
        return
    assert unit_of(log.channels["obs"], "t") == ""
    assert set(channel_frames(path)["obs"].attrs["units"].values()) <= {"", "1", "s"}
    assert log.scenery == []


def test_some_golden_files_predate_units():
    """The reading of old files stays tested: paper B's golden logs were written before units."""
    assert sum(read_trial(p).channels["obs"].units == () for p in GOLDEN) >= 2


def _write_with_channel_metadata(src: Path, dst: Path, topic: str, key: str, value: str) -> None:
    """Copy `src` with the stock writer, one channel-metadata item replaced."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    with open(dst, "wb") as out:
        w = Writer(out)
        w.start()
        ids = {}
        for c in summary.channels.values():
            s = summary.schemas[c.schema_id]
            meta = {**c.metadata, key: value} if c.topic == topic else c.metadata
            ids[c.id] = w.register_channel(c.topic, c.message_encoding, w.register_schema(s.name, s.encoding, s.data),
                                           meta)
        for _, c, m in messages:
            w.add_message(ids[c.id], log_time=m.log_time, data=m.data, publish_time=m.publish_time, sequence=m.sequence)
        for name, md in metadata.items():
            w.add_metadata(name, md)
        w.finish()


@pytest.mark.parametrize("key,value", [("scooplab.units", '["m"]'), ("scooplab.labels", '"x"'),
                                       ("scooplab.states", '{"nope": {"0": "a"}}'),
                                       ("scooplab.states", '{"ball.x": {"zero": "a"}}')])
def test_bad_unit_metadata_is_one_line_error(tmp_path, key, value):
    good = tmp_path / "good.mcap"
    write_trial(good, make_log(40))
    _write_with_channel_metadata(good, tmp_path / "bad.mcap", "/obs", key, value)
    with pytest.raises(LogError) as e:
        read_trial(tmp_path / "bad.mcap")
    assert "\n" not in str(e.value) and "bad.mcap" in str(e.value)
    ok, why = check_trial(tmp_path / "bad.mcap")
    assert not ok and "\n" not in why


@pytest.mark.parametrize("broken", [
    lambda lg: setattr(lg.channels["cmd"], "units", ("m",)),
    lambda lg: setattr(lg.channels["cmd"], "labels", ("a", "b", "c")),
    lambda lg: setattr(lg.channels["cmd"], "states", {"nope": {0: "a"}}),
    lambda lg: lg.meta.__setitem__(fmt.LOG_TIME_ORIGIN_KEY, -1),
    lambda lg: lg.meta.__setitem__(fmt.LOG_TIME_ORIGIN_KEY, 1.5e18),
    lambda lg: lg.meta.__setitem__(fmt.LOG_TIME_ORIGIN_KEY, True),
    lambda lg: lg.meta.__setitem__(fmt.LOG_TIME_ORIGIN_KEY, 2**63),
    lambda lg: (lg.meta.__setitem__(fmt.LOG_TIME_ORIGIN_KEY, 2**63 - 1),  # + the times overflows 64 bits
                setattr(lg.channels["cmd"], "time_s", lg.channels["cmd"].time_s + 1.7e10)),
])
def test_unrepresentable_declarations_and_origins_are_refused(tmp_path, broken):
    lg = make_log(60)
    broken(lg)
    with pytest.raises(LogError) as e:
        write_trial(tmp_path / "bad.mcap", lg)
    assert "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------- --log-time wall


def _log_times(path: Path) -> dict[tuple[str, int], int]:
    with open(path, "rb") as f:
        return {(c.topic, m.sequence): m.log_time for _, c, m in make_reader(f).iter_messages(log_time_order=False)}


def test_wall_log_time_moves_only_the_log_times(tmp_path):
    protocol = load(PROTOCOLS["B"])
    with pytest.raises(ValueError, match="log_time"):
        pool.run(protocol, tmp_path / "x", log_time="utc")
    pool.run(protocol, tmp_path / "rel", workers=1)
    before = time.time_ns()
    result = pool.run(protocol, tmp_path / "wall", workers=2, log_time="wall")  # another worker count too
    after = time.time_ns()
    assert result.counts and not result.interrupted
    for spec in protocol.trials():
        rel = tmp_path / "rel" / "trials" / f"{spec.trial_id}.mcap"
        wall = tmp_path / "wall" / "trials" / f"{spec.trial_id}.mcap"
        a, b = read_trial(rel), read_trial(wall)
        origin = b.meta[fmt.LOG_TIME_ORIGIN_KEY]
        assert fmt.LOG_TIME_ORIGIN_KEY not in a.meta and before <= origin <= after
        # git_revision too: a commit made while this test runs (another session's) must not fail it
        strip = lambda m: {k: v for k, v in m.items()  # noqa: E731
                           if k not in ("wall_time_s", "git_revision", fmt.LOG_TIME_ORIGIN_KEY)}
        assert strip(a.meta) == strip(b.meta)
        b.meta = a.meta
        assert_same_log(a, b)  # channels bit for bit, events, geometry, attachments
        assert a.scenery == b.scenery
        times_a, times_b = _log_times(rel), _log_times(wall)
        assert times_a.keys() == times_b.keys()
        assert all(times_b[k] == t + origin for k, t in times_a.items())
        with open(wall, "rb") as f:
            reader = make_reader(f)
            assert reader.get_summary().statistics.message_start_time == origin
            tf = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=["/tf"])]
        stamp = tf[-1][1]["transforms"][0]["timestamp"]
        assert stamp["sec"] * 10**9 + stamp["nsec"] == tf[-1][0]  # Foxglove looks transforms up by them
        assert check_trial(wall) == check_trial(wall, deep=False) == (True, "")
        assert read_meta(wall)[fmt.LOG_TIME_ORIGIN_KEY] == origin
    verdicts = replay(wall, resim=True)
    assert all(v.ok for v in verdicts), [v.detail for v in verdicts]
    again = pool.run(protocol, tmp_path / "wall", workers=1, log_time="wall")  # resume: all finished, kept
    assert again.already_done == again.total == len(protocol.trials()) and not again.counts


def test_encode_offsets_every_log_time_by_the_origin():
    log = make_log(50)
    log.meta[fmt.LOG_TIME_ORIGIN_KEY] = 1_760_000_000_123_456_789
    with_origin = b"".join(bytes(p) for p in encode_trial(log, compression=""))
    import io

    reader = make_reader(io.BytesIO(with_origin))
    times = {c.topic: m.log_time for _, c, m in reader.iter_messages()}
    assert times["/obs"] == 1_760_000_000_123_456_789 + round(log.channels["obs"].time_s[-1] * 1e9)
    assert all(a.log_time == 1_760_000_000_123_456_789 for a in reader.iter_attachments())


# ------------------------------------------------------------------------------------------ the layouts


def _panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"} and node["direction"] in ("row", "column")
    return _panel_ids(node["first"]) + _panel_ids(node["second"])


@pytest.mark.parametrize("paper", ["A", "B"])
def test_the_foxglove_layout_names_only_paths_the_trials_have(trials, paper):
    layout = json.loads((LAYOUTS / f"paper_{paper.lower()}.json").read_text())
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    ids = _panel_ids(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])
    assert {i.split("!")[0] for i in ids} == {"3D", "Plot", "StateTransitions"}
    _, path = trials[paper]
    with open(path, "rb") as f:
        channels = {c.topic: json.loads(c.metadata["scooplab.fields"])
                    for c in make_reader(f).get_summary().channels.values() if "scooplab.fields" in c.metadata}
    paths = {f"{topic}.{p}" for topic, fields in channels.items() for p in ros_paths(fields)}
    used = []
    for pid, config in layout["configById"].items():
        if pid.startswith("3D!"):
            assert config["topics"] == {"/scene": {"visible": True}} and config["followTf"] == "world"
            continue
        assert config["foxglovePanelTitle"]
        for series in config["paths"]:
            used.append(series["value"])
            assert series["value"] in paths, f"{pid}: {series['value']} is not a path of the trial's messages"
        if pid.startswith("Plot!"):
            assert all(s["label"].endswith("]") for s in config["paths"])  # "... [unit]"
            colours = [(s["color"], s["lineStyle"]) for s in config["paths"]]
            assert len(set(colours)) == len(colours)  # distinct in a plot (a set point: its value's hue, dashed)
    assert "/cmd.phase" in used


def test_a_declaration_is_a_tuple_of_names():
    fields = Fields([Field("a.x", "m"), Field("b", "1", "flag", ((0, "off"), (1, "on")))])
    assert fields == ("a.x", "b") and fields.index("b") == 1 and dict(zip(fields, [1.0, 2.0], strict=True))
    assert fields.units == ("m", "1") and fields.states == {"b": {0: "off", 1: "on"}}
    assert isinstance(fields + Fields([Field("c", "s")]), Fields) and type(fields + ("c",)) is tuple
