"""`scooplab import rosbag2 BAG.mcap --set mapping=FILE.toml`: a ROS 2 bag in MCAP, written here with
mcap-ros2-support's Writer (JointState-, PoseStamped- and Empty-like message definitions inline), imported
through the CLI, its trial checked and reported and replayed; bad bags and bad mappings are one line each
and the good ones go on; the reader is fuzzed (truncations, byte flips): a trial or one ImportProblem line."""

from __future__ import annotations

import hashlib
import io
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from scooplab.cli import main
from scooplab.importing import rosbag2
from scooplab.importing.trials import Imported, ImportProblem, imported_log
from scooplab.log.mcap_io import read_trial
from scooplab.log.mcap_write import encode_trial
from tests.fuzz_helpers import time_limit

HEADER = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
""" + HEADER
POSE_STAMPED = """std_msgs/Header header
geometry_msgs/Pose pose
""" + HEADER + """================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
"""
T0 = 1_714_550_400_000_000_000  # ns, 2024-05-01T08:00:00Z: a wall-clock bag
JOINT_NS = [0, 2_100_000, 5_000_000, 5_900_000, 11_000_000, 11_400_000]  # irregular, as a loaded rig's
POSE_NS = [300_000, 4_000_000, 9_700_000]
CMD_NS = [1_000_000, 8_000_000]
COLLISION_NS = 6_000_000
STAMP_LAG_NS = 250_000  # header.stamp = the log time less this (the sample was taken before it was logged)
MAPPING = """scene = "ddh_rig"
controller = "scooping"
paper = "A"
tick_s = 0.0001
[[field]]
topic = "/ddh/joint_states"
path = "position[0]"
channel = "obs"
name = "L0.pos"
scale = 0.002777777777777778  # deg -> turns (1/360)
[[field]]
topic = "/ddh/joint_states"
path = "velocity[1]"
channel = "obs"
name = "L1.vel"
[[field]]
topic = "/ur/tcp_pose"
path = "pose.position.z"
channel = "obs_arm"
name = "tcp.z"
offset = -0.5
[[field]]
topic = "/ur/tcp_pose"
path = "pose.orientation.w"
channel = "obs_arm"
name = "tcp.qw"
unit = "1"
label = "TCP orientation w"
[[field]]
topic = "/ddh/joint_commands"
path = "position[0]"
channel = "cmd"
name = "L0.input_pos"
scale = 0.002777777777777778
[[event]]
topic = "/scoop/collision"
kind = "collision_detected"
"""


def _stamp(t: int) -> dict:
    t -= STAMP_LAG_NS
    return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "base"}


def write_bag(path: Path | None = None, *, compression=CompressionType.ZSTD, crcs: bool = True,
              joint_ns: list[int] = JOINT_NS) -> bytes:
    """The small ROS 2 bag every test starts from: joint states (deg) at irregular times, the TCP pose, the
    hand's commands, one collision message; every message stamped STAMP_LAG_NS before its log time."""
    buf = io.BytesIO()
    w = Writer(buf, compression=compression, enable_crcs=crcs)
    js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
    ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
    empty = w.register_msgdef("std_msgs/msg/Empty", "")
    for i, dt in enumerate(joint_ns):
        w.write_message("/ddh/joint_states", js, {"header": _stamp(T0 + dt), "name": ["L0", "L1"],
                                                  "position": [90.0 * i, -10.0], "velocity": [0.0, 0.5 * i],
                                                  "effort": []}, log_time=T0 + dt)
    for i, dt in enumerate(POSE_NS):
        w.write_message("/ur/tcp_pose", ps, {"header": _stamp(T0 + dt), "pose": {
            "position": {"x": 0.1, "y": 0.0, "z": 0.75 - 0.01 * i}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1.0}}},
            log_time=T0 + dt)
    for i, dt in enumerate(CMD_NS):
        w.write_message("/ddh/joint_commands", js, {"header": _stamp(T0 + dt), "name": ["L0"], "position": [45.0 * i],
                                                    "velocity": [], "effort": []}, log_time=T0 + dt)
    w.write_message("/scoop/collision", empty, {}, log_time=T0 + COLLISION_NS)
    w.finish()
    data = buf.getvalue()
    if path is not None:
        path.write_bytes(data)
    return data


def raw_bag(path: Path, schema: tuple[str, str, bytes], encoding: str, payload: bytes) -> None:
    """A one-message bag on /ddh/joint_states, written with the plain mcap Writer: any encodings."""
    from mcap.writer import Writer as McapWriter

    with path.open("wb") as f:
        w = McapWriter(f)
        w.start()
        cid = w.register_channel("/ddh/joint_states", encoding, w.register_schema(*schema))
        w.add_message(cid, log_time=T0, publish_time=T0, data=payload)
        w.finish()


def json_bag(path: Path) -> None:
    """/ddh/joint_states in JSON (Foxglove's encoding), not ROS 2."""
    raw_bag(path, ("JointState", "jsonschema", b'{"type": "object"}'), "json", b'{"position": [0.0]}')


def typo_schema_bag(path: Path) -> None:
    """/ddh/joint_states with a ros2msg definition its parser refuses (which prints to stderr as it does)."""
    raw_bag(path, ("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE.replace("float64[] position",
                                                                                "flaot64[] position").encode()),
            "cdr", b"\x00\x01\x00\x00")


@pytest.fixture
def here(tmp_path, monkeypatch):
    """The test's directory as the current one (the mapping's path is relative to it), with bag.mcap and
    map.toml in it."""
    monkeypatch.chdir(tmp_path)
    write_bag(tmp_path / "bag.mcap")
    (tmp_path / "map.toml").write_text(MAPPING)
    return tmp_path


def _cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def _import(*args):
    return _cli("import", "rosbag2", *args)


def _trials(run: Path) -> list[Path]:
    return sorted((run / "trials").glob("*.mcap")) if (run / "trials").is_dir() else []


# ------------------------------------------------------------------------------------------ a good bag


def test_bag_imports_with_channels_units_irregular_times_event_and_provenance(here):
    r = _import("bag.mcap", "--set", "mapping=map.toml", "--source", "lab/rig@2024-05-01:bag.mcap", "-o", "RUN")
    assert r.exit_code == 0, r.output
    assert r.stderr == ""
    (trial,) = _trials(here / "RUN")
    assert "bag.mcap: mcap ros2, log time -> RUN/trials/rosbag2__lab-rig" in r.stdout
    assert r.stdout.strip().endswith("1 trial(s) in RUN")
    log = read_trial(trial)
    assert set(log.channels) == {"obs", "obs_arm", "cmd"}

    obs = log.channels["obs"]
    assert obs.fields == ("L0.pos", "L1.vel")
    assert obs.units == ("turns", "turns/s")  # the scene's declarations (ddh_rig's OBS_FIELDS)
    assert obs.labels[0] == "axis L0 position (encoder.pos_estimate)"
    assert obs.tick.tolist() == [0, 21, 50, 59, 110, 114]  # 0.1 ms ticks: the irregular log times, kept
    np.testing.assert_allclose(obs.time_s, np.array(JOINT_NS) / 1e9, atol=1e-12)
    np.testing.assert_allclose(obs.column("L0.pos"), [0.0, 0.25, 0.5, 0.75, 1.0, 1.25])  # deg * 1/360
    np.testing.assert_allclose(obs.column("L1.vel"), 0.5 * np.arange(6))

    arm = log.channels["obs_arm"]
    assert arm.fields == ("tcp.z", "tcp.qw")
    assert arm.units == ("m", "1")  # tcp.z: the scene's; tcp.qw: the scene does not declare it, the mapping does
    assert arm.labels[1] == "TCP orientation w"
    assert arm.tick.tolist() == [3, 40, 97]  # its own clock
    np.testing.assert_allclose(arm.column("tcp.z"), [0.25, 0.24, 0.23])  # offset -0.5 m
    cmd = log.channels["cmd"]
    assert cmd.fields == ("L0.input_pos",) and cmd.units == ("turns",)  # the controller's COMMAND_FIELDS
    np.testing.assert_allclose(cmd.column("L0.input_pos"), [0.0, 0.125])

    (col,) = [e for e in log.events if e.kind == "collision_detected"]
    assert (col.tick, col.time_s) == (60, pytest.approx(0.006))
    assert col.detail["topic"] == "/scoop/collision"

    meta = log.meta
    assert (meta["scene"], meta["controller"], meta["paper"]) == ("ddh_rig", "scooping", "A")
    assert meta["control_timestep_s"] == 0.0001 and meta["outcome"] == "unlabelled"
    assert meta["criterion"] == "operator_label"  # the rig scene's labelling criterion
    imp = meta["imported"]
    assert imp["format"] == "rosbag2" and imp["layout"] == "mcap ros2, log time"
    assert imp["sha256"] == hashlib.sha256((here / "bag.mcap").read_bytes()).hexdigest()
    assert imp["source"] == "lab/rig@2024-05-01:bag.mcap" and imp["source_path"] == "bag.mcap"
    assert imp["start_unix_s"] == pytest.approx(T0 / 1e9)
    mapping_sha = hashlib.sha256((here / "map.toml").read_bytes()).hexdigest()
    assert any(f"mapping map.toml (sha256 {mapping_sha[:12]})" in n for n in imp["notes"])

    for args in (("report", "RUN"), ("replay", trial)):
        r = _cli(*args)
        assert r.exit_code == 0, r.output
        assert "Traceback" not in r.output


def test_header_time_source_uses_the_stamps(here):
    (here / "hdr.toml").write_text(MAPPING + '[time]\nsource = "header"\n')
    r = _import("bag.mcap", "--set", "mapping=hdr.toml", "-o", "RUN")
    assert r.exit_code == 0, r.output
    assert "mcap ros2, header time" in r.stdout
    log = read_trial(_trials(here / "RUN")[0])
    # every stamp is STAMP_LAG_NS (2.5 ticks) before its log time; the earliest stamp is time 0
    assert log.channels["obs"].tick.tolist() == [0, 21, 50, 59, 110, 114]
    assert log.channels["obs_arm"].tick.tolist() == [3, 40, 97]
    (col,) = [e for e in log.events if e.kind == "collision_detected"]
    assert col.tick == 63  # std_msgs/Empty has no header: its log time, 2.5 ticks after the stamps' clock
    assert any("/scoop/collision at their log time" in n for n in log.meta["imported"]["notes"])


def test_the_docs_mapping_example_imports_the_bag(here):
    """docs/importing.md's mapping (an indented block: not a protocol, so the docs' protocol check skips it)."""
    import re
    import textwrap

    page = (Path(__file__).resolve().parents[1] / "docs" / "importing.md").read_text()
    section = page[page.index("## `rosbag2`"):]
    block = re.search(r"^( *)```toml\n(.*?)^\1```", section, re.S | re.M)
    (here / "docs.toml").write_text(textwrap.dedent(block.group(2)))
    write_bag(here / "ms.mcap", joint_ns=[0, 2_100_000, 5_000_000, 6_900_000, 11_000_000])  # >= 1 ms apart
    r = _import("ms.mcap", "--set", "mapping=docs.toml", "-o", "RUN")
    assert r.exit_code == 0, r.output
    assert "ms.mcap: mcap ros2, header time -> RUN/trials/rosbag2__ms__" in r.stdout
    log = read_trial(_trials(here / "RUN")[0])
    assert set(log.channels) == {"obs", "obs_arm"} and log.channels["obs"].units == ("turns",)
    assert log.channels["obs"].tick.tolist() == [0, 2, 5, 7, 11]  # 1 ms ticks from the first stamp
    assert log.channels["obs_arm"].tick.tolist() == [0, 4, 10]
    np.testing.assert_allclose(log.channels["obs"].column("L0.pos"), [0, 0.25, 0.5, 0.75, 1.0])
    assert [e.tick for e in log.events if e.kind == "collision_detected"] == [6]  # Empty: its log time


def test_replay_of_a_bag_without_commands_or_scene_exits_0(here):
    plain = "\n".join(line for line in MAPPING.splitlines() if not line.startswith(("scene", "controller", "paper")))
    (here / "plain.toml").write_text(plain.replace('"/ddh/joint_commands"', '"/not/recorded"'))
    r = _import("bag.mcap", "--set", "mapping=plain.toml", "-o", "RUN")
    assert r.exit_code == 0, r.output
    (trial,) = _trials(here / "RUN")
    assert "cmd" not in read_trial(trial).channels
    r = _cli("replay", trial)
    assert r.exit_code == 0, r.output


def test_a_mapped_topic_the_bag_lacks_is_absent_and_noted(here):
    (here / "more.toml").write_text(MAPPING + '[[field]]\ntopic = "/ft/wrench"\npath = "wrench.force.z"\n'
                                              'channel = "ft"\nname = "fz"\nunit = "N"\n')
    r = _import("bag.mcap", "--set", "mapping=more.toml", "-o", "RUN")
    assert r.exit_code == 0, r.output
    log = read_trial(_trials(here / "RUN")[0])
    assert "ft" not in log.channels
    assert any("not in the bag (absent from the trial): /ft/wrench" in n for n in log.meta["imported"]["notes"])


# ------------------------------------------------------------------------------------------ bad input


def _bad_mapping(here, text: str) -> str:
    (here / "bad.toml").write_text(text)
    return "mapping=bad.toml"


BAD_BAGS = {
    "not MCAP": (lambda here: (here / "x.mcap").write_text("position: [0.0]\n"), "not an MCAP file"),
    "truncated": (lambda here: (here / "x.mcap").write_bytes((here / "bag.mcap").read_bytes()[:-100]),
                  "truncated or damaged"),
    "sqlite bag": (lambda here: (here / "x.mcap").write_bytes(b"SQLite format 3\x00" + bytes(100)),
                   "a ROS 2 bag in SQLite (.db3), not MCAP"),
    "JSON encoding": (lambda here: json_bag(here / "x.mcap"),
                      "topic /ddh/joint_states is not ROS 2 (message encoding 'json', schema 'JointState' in "
                      "'jsonschema')"),
    "schema that does not parse": (lambda here: typo_schema_bag(here / "x.mcap"),
                                   "topic /ddh/joint_states: its schema 'sensor_msgs/msg/JointState' is not a ros2msg "
                                   "definition mcap-ros2-support can parse"),
}


@pytest.mark.parametrize("case", list(BAD_BAGS))
def test_a_bad_bag_is_one_line_and_the_good_one_goes_on(here, case):
    make, expected = BAD_BAGS[case]
    make(here)
    r = _import("x.mcap", "bag.mcap", "--set", "mapping=map.toml", "-o", "RUN")
    assert r.exit_code == 1
    (line,) = r.stderr.splitlines()
    assert line.startswith("Error: x.mcap: ") and line.endswith("; nothing written for it")
    assert expected in line
    assert "Traceback" not in r.output
    assert len(_trials(here / "RUN")) == 1  # the good bag's trial, and nothing for the bad one
    assert "1 trial(s) in RUN; 1 source(s) not imported" in r.stdout


BAD_MAPPINGS = {
    "no mapped topic": (MAPPING.replace("/ddh/joint_states", "/a").replace("/ur/tcp_pose", "/b")
                        .replace("/ddh/joint_commands", "/c").replace("/scoop/collision", "/d"),
                        "no mapped topic in the bag (mapped: /a, /b, /c, /d; the bag has: /ddh/joint_commands, "
                        "/ddh/joint_states, /scoop/collision, /ur/tcp_pose)"),
    "path the messages lack": (MAPPING.replace("velocity[1]", "velocity[2]"),
                               "topic /ddh/joint_states: message 1 has no velocity[2] for path 'velocity[2]' "
                               "(velocity has 2 item(s))"),
    "attribute the messages lack": (MAPPING.replace("pose.position.z", "pose.positon.z"),
                                    "has no pose.positon for path 'pose.positon.z' (pose has position, orientation)"),
    "not a number": (MAPPING.replace('path = "velocity[1]"', 'path = "name[0]"'),
                     "path 'name[0]' is a str, not a number"),
    "two topics into one channel": (MAPPING.replace('channel = "obs_arm"', 'channel = "obs"'),
                                    "channel 'obs' gets fields from /ddh/joint_states and /ur/tcp_pose: the fields "
                                    "of one channel must come from one topic (one clock)"),
    "a unit against the scene's": (MAPPING.replace('name = "L1.vel"', 'name = "L1.vel"\nunit = "deg/s"'),
                                   "obs L1.vel has unit = 'deg/s', but scene ddh_rig declares 'turns/s'"),
    "times in one tick": (MAPPING.replace("tick_s = 0.0001", "tick_s = 0.001"),
                          "channel 'obs' (topic /ddh/joint_states): messages 5 and 6 fall in one tick of tick_s = "
                          "0.001 s"),
    "header time without headers": (MAPPING + '[time]\nsource = "header"\n[[field]]\ntopic = "/scoop/collision"\n'
                                              'path = "x"\nchannel = "c"\nname = "x"\n',
                                    "topic /scoop/collision has messages without header.stamp"),
    "not TOML": ("tick_s = [", "mapping bad.toml: not a TOML file"),
    "no tick_s": (MAPPING.replace("tick_s = 0.0001", ""), "mapping bad.toml: no tick_s"),
    "a typo'd key": (MAPPING.replace("scale =", "scael ="), "[[field]] number 1 has unknown key(s) scael"),
    "bad path": (MAPPING.replace("position[0]", "position[0"), "path = 'position[0': expected attributes"),
    "unknown scene": (MAPPING.replace('"ddh_rig"', '"no_such_scene"'), "scene = 'no_such_scene' is not installed"),
}


@pytest.mark.parametrize("case", list(BAD_MAPPINGS))
def test_a_bad_mapping_is_one_line_naming_what_was_expected(here, case):
    text, expected = BAD_MAPPINGS[case]
    r = _import("bag.mcap", "--set", _bad_mapping(here, text), "-o", "RUN")
    assert r.exit_code == 1
    (line,) = r.stderr.splitlines()
    assert line.startswith("Error: bag.mcap: ")
    assert expected in line
    assert "Traceback" not in r.output
    assert _trials(here / "RUN") == []


@pytest.mark.parametrize("sets, expected", [
    ((), "no mapping: give --set mapping=FILE.toml"),
    (("--set", "mapping=missing.toml"), "mapping missing.toml: cannot read it (No such file or directory)"),
])
def test_no_mapping_or_a_missing_file_says_so(here, sets, expected):
    r = _import("bag.mcap", *sets, "-o", "RUN")
    assert r.exit_code == 1
    assert expected in r.stderr and len(r.stderr.splitlines()) == 1
    assert _trials(here / "RUN") == []


def test_mapping_path_is_relative_to_the_current_directory(here, tmp_path_factory, monkeypatch):
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    monkeypatch.chdir(elsewhere)
    r = _import(here / "bag.mcap", "--set", "mapping=map.toml", "-o", "RUN")
    assert r.exit_code == 1 and "mapping map.toml: cannot read it" in r.stderr  # not next to the bag
    r = _import(here / "bag.mcap", "--set", f"mapping={here / 'map.toml'}", "-o", "RUN")
    assert r.exit_code == 0, r.output


def test_without_the_ros_extra_one_line_names_it_and_nothing_is_written(here, monkeypatch):
    from scooplab import extras

    real = extras.installed
    monkeypatch.setattr(extras, "installed", lambda m: m != "mcap_ros2" and real(m))
    monkeypatch.delitem(sys.modules, "scooplab.importing.rosbag2")  # loaded again, as in a fresh process
    r = _import("bag.mcap", "--set", "mapping=map.toml", "-o", "RUN")
    assert r.exit_code == 2
    (line,) = r.stderr.splitlines()
    assert line.startswith("Error: scooplab import rosbag2 needs ") and "not installed" in line
    assert not (here / "RUN").exists()
    assert "needs mcap-ros2-support" in line and "pip install 'scooplab[ros]'" in line


# ------------------------------------------------------------------------------------------ fuzz

FUZZ = settings(max_examples=150, derandomize=True, database=None, deadline=None, print_blob=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
# zstd chunks with CRCs (most damage meets a checksum), and plain chunks without (damage reaches the decoder)
BASES = {"zstd+crc": write_bag(), "plain": write_bag(compression=CompressionType.NONE, crcs=False)}
LIMIT_S = 2.0  # CPU s per read; a good read of the small bag takes a few ms


def _read_or_problem(data: bytes, declared: dict) -> Imported | None:
    """The reader's answer: an Imported that makes a writable trial, or one ImportProblem line (None)."""
    try:
        with time_limit(LIMIT_S):
            imp = rosbag2.read(data, "fuzzed.mcap", declared)
    except ImportProblem as e:
        text = str(e)
        assert text and "\n" not in text
        return None
    assert isinstance(imp, Imported)
    for ch in imp.channels.values():
        assert np.all(np.diff(ch.tick) > 0) and ch.values.shape == (len(ch.tick), len(ch.fields))
    log = imported_log(imp, fmt="rosbag2", path=Path("fuzzed.mcap"), data=data, declared=declared, source=None,
                       run_name="fuzz")
    assert b"".join(bytes(p) for p in encode_trial(log))  # the trial it makes can be written
    return imp


@pytest.fixture(scope="module")
def declared(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzzmap") / "map.toml"
    path.write_text(MAPPING)
    return {"mapping": str(path)}


@pytest.mark.parametrize("base", list(BASES))
def test_fuzz_truncations_give_one_problem_line(base, declared):
    data = BASES[base]
    assert _read_or_problem(data, declared) is not None  # the intact bag reads
    for n in range(0, len(data), 7):
        assert _read_or_problem(data[:n], declared) is None, f"truncated at {n} of {len(data)} bytes but read"


@pytest.mark.parametrize("base", list(BASES))
@FUZZ
@given(data=st.data())
def test_fuzz_byte_flips_give_a_trial_or_one_problem_line(base, declared, data):
    buf = bytearray(BASES[base])
    for _ in range(data.draw(st.integers(1, 6), label="flips")):
        at = data.draw(st.integers(0, len(buf) - 1), label="at")
        buf[at] ^= data.draw(st.integers(1, 255), label="xor")
    _read_or_problem(bytes(buf), declared)
