"""Reader of ROS 2 bags in MCAP (`ros2 bag record -s mcap`): `scooplab import rosbag2 BAG.mcap --set mapping=FILE`.

A bag holds topics, not scooplab channels; a TOML mapping (`--set mapping=rig_topics.toml`, a path relative to
the current directory) says which message fields become which channel fields, and which topics are events:

    scene = "my_rig"             # optional: whose channel names the trial uses (units and labels from it)
    controller = "my_controller" # optional
    paper = "X"                  # optional
    tick_s = 0.001               # s per tick: times are rounded to it (each channel must stay strictly increasing)
    [[field]]
    topic = "/hand/joint_states" # a topic of the bag
    path = "position[0]"         # in the decoded message: attributes and [index]
    channel = "obs"
    name = "L0.pos"
    scale = 0.002777777777777778 # value = message value * scale + offset (defaults 1 and 0)
    unit = "turns"               # optional; a scene that declares the field gives its own (and must agree)
    [[event]]
    topic = "/scoop/collision"   # every message on it is one event of this kind
    kind = "collision_detected"
    [time]
    source = "log"               # "log" (the MCAP log time, default) or "header" (msg.header.stamp)

One channel's fields come from one topic (one clock); one topic may feed several channels. Times are in ns
from the first mapped message; a channel's tick is round(time / tick_s), every message kept at its own time
(irregular sampling stays irregular). An event is at its message's time on the same clock; with
source = "header" a message without a header (std_msgs/msg/Empty) gives its log time. A mapped topic the bag
lacks, or that has no messages, is absent from the trial (named in its notes), never zero.

The bytes are untrusted: the file's structure is first walked with scooplab's defensive MCAP scanner
(`scooplab.log.mcap_scan`: bounded, CRC-checked, chunk sizes capped), then read with the mcap library and
decoded with mcap-ros2-support (the `ros` extra). Every problem is one `ImportProblem` line saying what was
expected.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import re
import struct
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scooplab.extras import require
from scooplab.importing.trials import Imported, ImportProblem, channel
from scooplab.log.mcap_format import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    OP_SCHEMA,
    RESERVED_CHANNELS,
    CorruptMcap,
)
from scooplab.log.mcap_scan import check_data_crc, inflate, iter_records, parse_footer, parse_record, parse_summary
from scooplab.log.trial_log import Event
from scooplab.log.units import Field, Fields

# The reader cannot run without it: checked when the format is loaded (before anything is written), so that a
# missing extra is the CLI's one line naming the extra, once, not one failed source per file.
require("mcap_ros2", what="scooplab import rosbag2")

EXPECTED = "a ROS 2 bag in MCAP (ros2 bag record -s mcap: ros2msg schemas, cdr messages)"
MAPPING_KEYS = {"scene", "controller", "paper", "tick_s", "field", "event", "time"}
FIELD_KEYS = {"topic", "path", "channel", "name", "scale", "offset", "unit", "label"}
EVENT_KEYS = {"topic", "kind"}
TIME_SOURCES = ("log", "header")
_PATH = re.compile(r"[A-Za-z_]\w*(\[\d{1,9}\])*(\.[A-Za-z_]\w*(\[\d{1,9}\])*)*")
_STEP = re.compile(r"([A-Za-z_]\w*)|\[(\d+)\]")
_CHANNEL = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
MAX_TICK = 2**32 - 1  # a trial file's ticks are uint32
MAX_TIME_S = 1.8e10  # and its times below this (`scooplab.log.mcap_write`)


# ------------------------------------------------------------------------------------------ the mapping


@dataclass
class FieldMap:
    """One `[[field]]`: `value = message.<path> * scale + offset`, into `channel`.`name`."""

    topic: str
    path: str
    steps: list[str | int]
    channel: str
    name: str
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    label: str = ""


@dataclass
class Mapping:
    """A parsed mapping file (see the module docstring); `sha256` of its bytes, for the trial's notes."""

    path: Path
    sha256: str
    tick_s: float
    tick_ns: int
    fields: list[FieldMap]
    events: list[tuple[str, str]]  # (topic, kind)
    time_source: str = "log"
    scene: str = ""
    controller: str = ""
    paper: str = ""
    topics: list[str] = field(default_factory=list)  # every mapped topic, in mapping order


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ImportProblem(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _text(where: str, value: Any, *, empty: bool = False) -> str:
    if not isinstance(value, str) or (not empty and not value.strip()):
        raise ImportProblem(f"{where} must be a {'' if empty else 'non-empty '}string, got {value!r}")
    return value


def _tables(doc: dict, key: str, allowed: set[str], src: str) -> list[dict]:
    tables = doc.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ImportProblem(f"mapping {src}: {key} must be [[{key}]] tables")
    for i, t in enumerate(tables, 1):
        unknown = sorted(set(t) - allowed)
        if unknown:
            raise ImportProblem(f"mapping {src}: [[{key}]] number {i} has unknown key(s) {', '.join(unknown)} "
                                f"(expected {', '.join(sorted(allowed))})")
    return tables


def load_mapping(declared: dict[str, Any]) -> Mapping:
    """The mapping file the declared key `mapping` names (relative to the current directory), checked whole."""
    where = declared.get("mapping")
    if where is None:
        raise ImportProblem("no mapping: give --set mapping=FILE.toml (which topics and message fields become "
                            "which channels; see the docs' ROS 2 bags section)")
    if not isinstance(where, str) or not where.strip():
        raise ImportProblem(f"mapping = {where!r}: expected the path of a TOML mapping file")
    path = Path(where).expanduser()
    src = str(where)
    try:
        raw = path.read_bytes()
        doc = tomllib.loads(raw.decode("utf-8"))
    except OSError as e:
        raise ImportProblem(f"mapping {src}: cannot read it ({e.strerror or e})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ImportProblem(f"mapping {src}: not a TOML file ({str(e).splitlines()[0][:80]})") from None
    unknown = sorted(set(doc) - MAPPING_KEYS)
    if unknown:
        raise ImportProblem(f"mapping {src}: unknown key(s) {', '.join(unknown)} "
                            f"(expected {', '.join(sorted(MAPPING_KEYS))})")
    if "tick_s" not in doc:
        raise ImportProblem(f"mapping {src}: no tick_s (s per tick of the trial, e.g. tick_s = 0.001)")
    tick_s = _number(f"mapping {src}: tick_s", doc["tick_s"])
    tick_ns = round(tick_s * 1e9)
    if tick_ns < 1 or abs(tick_ns * 1e-9 - tick_s) > 1e-6 * tick_s:
        raise ImportProblem(f"mapping {src}: tick_s = {tick_s!r} must be a positive whole number of ns "
                            "(e.g. 0.001)")
    time = doc.get("time", {})
    if not isinstance(time, dict) or set(time) - {"source"}:
        raise ImportProblem(f"mapping {src}: [time] takes only source = \"log\" or \"header\"")
    source = time.get("source", "log")
    if source not in TIME_SOURCES:
        raise ImportProblem(f"mapping {src}: [time] source = {source!r}: expected \"log\" (the MCAP log time) or "
                            "\"header\" (msg.header.stamp)")
    fields, seen, clock = [], set(), {}
    for i, t in enumerate(_tables(doc, "field", FIELD_KEYS, src), 1):
        at = f"mapping {src}: [[field]] number {i}"
        missing = [k for k in ("topic", "path", "channel", "name") if k not in t]
        if missing:
            raise ImportProblem(f"{at} has no {', '.join(missing)} (each field names topic, path, channel, name)")
        topic, p = _text(f"{at}: topic", t["topic"]), _text(f"{at}: path", t["path"])
        chan, name = _text(f"{at}: channel", t["channel"]), _text(f"{at}: name", t["name"])
        if not _PATH.fullmatch(p):
            raise ImportProblem(f"{at}: path = {p!r}: expected attributes and [index], e.g. \"position[0]\" or "
                                "\"pose.position.z\"")
        if not _CHANNEL.fullmatch(chan) or chan in RESERVED_CHANNELS:
            raise ImportProblem(f"{at}: channel = {chan!r}: expected a name of letters, digits and _ (not "
                                f"{', '.join(sorted(RESERVED_CHANNELS))}: their topics are taken)")
        if name in ("tick", "time_s") or any(c.isspace() for c in name):
            raise ImportProblem(f"{at}: name = {name!r}: expected a field name without spaces (tick and time_s "
                                "are every channel's own)")
        if clock.setdefault(chan, topic) != topic:
            raise ImportProblem(f"{at}: channel {chan!r} gets fields from {clock[chan]} and {topic}: the fields of "
                                "one channel must come from one topic (one clock); map the other to another channel")
        if (chan, name) in seen:
            raise ImportProblem(f"{at}: {chan} {name} is mapped twice")
        seen.add((chan, name))
        steps = [m.group(1) if m.group(1) else int(m.group(2)) for m in _STEP.finditer(p)]
        fields.append(FieldMap(topic, p, steps, chan, name,
                               _number(f"{at}: scale", t.get("scale", 1.0)),
                               _number(f"{at}: offset", t.get("offset", 0.0)),
                               _text(f"{at}: unit", t.get("unit", ""), empty=True),
                               _text(f"{at}: label", t.get("label", ""), empty=True)))
    events = []
    for i, t in enumerate(_tables(doc, "event", EVENT_KEYS, src), 1):
        at = f"mapping {src}: [[event]] number {i}"
        if "topic" not in t or "kind" not in t:
            raise ImportProblem(f"{at} needs topic and kind")
        kind = _text(f"{at}: kind", t["kind"])
        if kind == "outcome":
            raise ImportProblem(f"{at}: kind \"outcome\" is the trial's label (--set outcome=...), not an event")
        events.append((_text(f"{at}: topic", t["topic"]), kind))
    if not fields and not events:
        raise ImportProblem(f"mapping {src}: no [[field]] or [[event]] tables: nothing to import")
    meta = {k: _text(f"mapping {src}: {k}", doc.get(k, ""), empty=True) for k in ("scene", "controller", "paper")}
    topics = list(dict.fromkeys([f.topic for f in fields] + [t for t, _ in events]))
    return Mapping(path=path, sha256=hashlib.sha256(raw).hexdigest(), tick_s=tick_s, tick_ns=tick_ns, fields=fields,
                   events=events, time_source=source, topics=topics, **meta)


def _declarations(m: Mapping) -> dict[str, dict[str, Field]]:
    """Channel name -> {field name: Field} the scene (and controller) declare; key "" for any channel."""
    from scooplab import registry

    out: dict[str, dict[str, Field]] = {"": {}}
    if m.scene:
        if m.scene not in registry.scenes():
            raise ImportProblem(f"mapping {m.path}: scene = {m.scene!r} is not installed (installed: "
                                f"{', '.join(sorted(registry.scenes())) or 'none'})")
        plant = registry.plant_class(m.scene)
        for chan, attr in (("obs", "obs_fields"), ("truth", "truth_fields")):
            fields = getattr(plant, attr, ())
            out[chan] = {s.name: s for s in getattr(fields, "specs", ())}
    if m.controller:
        if m.controller not in registry.controllers():
            raise ImportProblem(f"mapping {m.path}: controller = {m.controller!r} is not installed (installed: "
                                f"{', '.join(sorted(registry.controllers())) or 'none'})")
        fields = getattr(registry.controllers()[m.controller], "COMMAND_FIELDS", ())
        out["cmd"] = {s.name: s for s in getattr(fields, "specs", ())}
    for chan in ("cmd", "truth", "obs"):  # a channel of another name (obs_arm) takes any declaration, obs first
        out[""].update(out.get(chan, {}))
    return out


def _criterion(scene: str) -> str:
    """The labelling criterion of `scene`'s experiment (a rig's labelling one), under which a declared
    outcome stands; "" when it has none."""
    from scooplab import registry

    if not scene:
        return ""
    return next((n for n, c in registry.criteria().items()
                 if scene in getattr(c, "SCENES", ()) and getattr(c, "LABELLED", False)), "")


def _channel_fields(m: Mapping, chan: str, maps: list[FieldMap], declared: dict[str, dict[str, Field]]) -> Fields:
    """The channel's Fields: units and labels from the scene's declaration where it has the field, else the
    mapping's; a mapping unit that contradicts the scene's is refused (a scale forgotten)."""
    own = declared.get(chan) or declared[""]
    specs = []
    for f in maps:
        d = own.get(f.name) or declared[""].get(f.name)
        if d is not None and f.unit and f.unit != d.unit:
            raise ImportProblem(f"mapping {m.path}: {chan} {f.name} has unit = {f.unit!r}, but scene {m.scene} "
                                f"declares {d.unit!r}: scale the value to {d.unit} and drop unit (or leave it "
                                f"{d.unit!r})")
        specs.append(Field(f.name, d.unit if d else f.unit, (d.label if d else "") or f.label))
    return Fields(specs)


# ------------------------------------------------------------------------------------------ the bag


def _records(data: bytes, end: int):
    """(buffer, opcode, body start, body end) of every record of the data section, those inside chunks too
    (each chunk inflated bounded and CRC-checked, one at a time)."""
    from mcap.records import Chunk

    for op, a, b in iter_records(data, 8, end):
        if op == OP_CHUNK:
            inner = inflate(parse_record(Chunk, data, a, b))
            for iop, ia, ib in iter_records(inner, 0, len(inner)):
                yield inner, iop, ia, ib
        else:
            yield data, op, a, b


def _channels(data: bytes) -> dict[str, list[tuple[Any, Any]]]:
    """Walk the whole file with scooplab's defensive scanner (magics, footer, CRCs, bounded chunk inflation,
    every record inside its bounds), so that the mcap library after it meets only a sound file; returns
    topic -> [(Channel, Schema or None)] of every channel the file registers (a topic two publishers' types
    share may have several)."""
    from mcap.records import Channel, Schema

    if data[:8] != MAGIC:
        if data[:16] == b"SQLite format 3\x00":
            raise ImportProblem(f"a ROS 2 bag in SQLite (.db3), not MCAP: record with ros2 bag record -s mcap, or "
                                f"convert it (ros2 bag convert); expected {EXPECTED}")
        if b"rosbag2_bagfile_information" in data[:4096]:
            raise ImportProblem("the bag's metadata.yaml: give the .mcap file(s) inside the bag's directory")
        raise ImportProblem(f"not an MCAP file (no MCAP magic at the start): expected {EXPECTED}")
    try:
        footer_pos, footer = parse_footer(data, len(data))
    except CorruptMcap as e:
        raise ImportProblem(f"truncated or damaged: {e}; a bag whose recorder was killed can be rebuilt with "
                            f"`mcap recover`; expected a complete MCAP file") from None
    end = footer.summary_start or footer_pos
    schemas, chans = {}, {}
    try:
        check_data_crc(data, end)
        summary = parse_summary(data, footer_pos, footer)  # the mcap library seeks by its indexes: CRC-checked
        for buf, rop, ra, rb in _records(data, end):
            if rop == OP_SCHEMA:
                s = parse_record(Schema, buf, ra, rb)
                schemas[s.id] = s
            elif rop == OP_CHANNEL:
                c = parse_record(Channel, buf, ra, rb)
                chans[c.id] = c
            elif rop == OP_MESSAGE:  # a Channel record comes before its first message (the spec's order)
                (cid,) = struct.unpack_from("<H", buf, ra) if rb - ra >= 2 else (None,)
                if cid not in chans:
                    raise CorruptMcap(f"a message at byte {ra} on channel {cid}, which no Channel record before it "
                                      "registers")
        if summary is not None:  # and it must say what the data section says (a summary may have no CRC)
            for c in summary.channels.values():
                if c.schema_id and c.schema_id not in summary.schemas or chans.get(c.id, c) != c:
                    raise CorruptMcap(f"the summary's channel {c.id} ({c.topic[:40]!r}) is not the data section's")
    except CorruptMcap as e:
        raise ImportProblem(f"damaged MCAP file: {e}; expected {EXPECTED}") from None
    except Exception as e:  # a record body the mcap.records parsers refuse (a bad length, UTF-8)
        raise ImportProblem(f"damaged MCAP file ({_why(e)}); expected {EXPECTED}") from None
    out: dict[str, list[tuple[Any, Any]]] = {}
    for c in chans.values():
        out.setdefault(c.topic, []).append((c, schemas.get(c.schema_id)))
    return out


def _why(e: Exception) -> str:
    text = (str(e).strip().splitlines() or [""])[0][:80]
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _check_encoding(topic: str, chan: Any, schema: Any) -> None:
    found = f"message encoding {chan.message_encoding!r}"
    if schema is None:
        raise ImportProblem(f"topic {topic} has no schema ({found}): expected {EXPECTED}")
    found += f", schema {schema.name!r} in {schema.encoding!r}"
    if chan.message_encoding != "cdr" or schema.encoding != "ros2msg":
        hint = " (IDL schemas are not supported by mcap-ros2-support)" if schema.encoding == "ros2idl" else ""
        raise ImportProblem(f"topic {topic} is not ROS 2 ({found}){hint}: expected {EXPECTED}")


def _fields_of(obj: Any) -> str:
    names = getattr(type(obj), "__slots__", None) or (list(vars(obj)) if hasattr(obj, "__dict__") else [])
    return ", ".join(names) if names else f"no fields (a {type(obj).__name__})"


def _value(msg: Any, steps: list[str | int], topic: str, path: str, k: int) -> Any:
    """`msg.<path>` (attributes and [index]); ImportProblem naming what the message has instead."""
    obj, done = msg, ""
    for s in steps:
        if isinstance(s, int):
            if not isinstance(obj, (list, tuple, bytes, bytearray, np.ndarray)) or s >= len(obj):
                has = f"{len(obj)} item(s)" if hasattr(obj, "__len__") and not isinstance(obj, str) else "no items"
                raise ImportProblem(f"topic {topic}: message {k + 1} has no {done or 'message'}[{s}] for path "
                                    f"{path!r} ({done or 'it'} has {has})")
            obj = obj[s]
            done += f"[{s}]"
        else:
            # only a decoded message's own fields (its __slots__), never a method of a list or str
            nxt = getattr(obj, s, None) if s in (getattr(type(obj), "__slots__", None) or ()) else None
            if nxt is None:
                raise ImportProblem(f"topic {topic}: message {k + 1} ({getattr(msg, '_type', '?')}) has no "
                                    f"{(done + '.' if done else '') + s} for path {path!r} ({done or 'it'} has "
                                    f"{_fields_of(obj)})")
            obj = nxt
            done += ("." if done else "") + s
    return obj


def _stamp_ns(msg: Any) -> int | None:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    sec, nsec = getattr(stamp, "sec", None), getattr(stamp, "nanosec", None)
    if isinstance(sec, int) and isinstance(nsec, int):
        return sec * 1_000_000_000 + nsec
    return None


def _number_at(msg: Any, f: FieldMap, k: int) -> float:
    v = _value(msg, f.steps, f.topic, f.path, k)
    if isinstance(v, bool):
        v = float(v)
    if not isinstance(v, (int, float)):
        raise ImportProblem(f"topic {f.topic}: path {f.path!r} is a {type(v).__name__}, not a number: name a number "
                            "field (e.g. position[0])")
    return float(v) * f.scale + f.offset


@dataclass
class Topic:
    """What one mapped topic gave: each message's time (ns, in log-time order) and its mapped fields' values."""

    times: list[int] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)  # in the order of `fields`
    fields: list[FieldMap] = field(default_factory=list)


def _parse_schema(factory: Any, topic: str, chan: Any, schema: Any) -> None:
    """Parse a mapped channel's ros2msg schema before any message: a definition the parser refuses is named as
    such (its parser prints to stderr: kept out of the user's terminal, its first line put in the problem)."""
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said):
            factory.decoder_for(chan.message_encoding, schema)
    except Exception as e:
        why = (said.getvalue().strip().splitlines() or [_why(e)])[0]
        raise ImportProblem(f"topic {topic}: its schema {schema.name!r} is not a ros2msg definition mcap-ros2-support "
                            f"can parse ({why[:100]})") from None


def _decode(data: bytes, m: Mapping, present: list[str],
            in_bag: dict[str, list[tuple[Any, Any]]]) -> tuple[dict[str, Topic], list[str]]:
    """Decode the mapped topics' messages (only those) and keep only their times and mapped values, so that a
    long bag's decoded messages are not all held at once; returns (topic -> Topic, notes)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    for t in present:
        for chan, schema in in_bag[t]:
            _parse_schema(factory, t, chan, schema)
    out = {t: Topic(fields=[f for f in m.fields if f.topic == t]) for t in present}
    header_less = set()
    try:
        # the same factory: it keeps each schema's parsed decoder, so the reader parses none again
        reader = make_reader(io.BytesIO(data), validate_crcs=True, decoder_factories=[factory])
        for _schema, chan, message, msg in reader.iter_decoded_messages(topics=present, log_time_order=True):
            topic = out[chan.topic]
            t = message.log_time
            if m.time_source == "header":
                stamp = _stamp_ns(msg)
                if stamp is None:
                    if topic.fields:
                        raise ImportProblem(f"topic {chan.topic} has messages without header.stamp: [time] source = "
                                            "\"header\" needs stamped messages (use source = \"log\")")
                    header_less.add(chan.topic)  # an event topic (std_msgs/msg/Empty): its log time
                elif stamp == 0:
                    raise ImportProblem(f"topic {chan.topic}: message {len(topic.times) + 1} has header.stamp 0 "
                                        "(never set by its publisher): use [time] source = \"log\"")
                else:
                    t = stamp
            k = len(topic.times)
            topic.rows.append([_number_at(msg, f, k) for f in topic.fields])
            topic.times.append(t)
    except ImportProblem:
        raise
    except Exception as e:  # a payload or schema the decoder refuses: the file's bytes, not this code
        n = sum(len(t.times) for t in out.values())
        raise ImportProblem(f"a message after the first {n} does not decode with its schema ({_why(e)}): the bag is "
                            f"damaged, or a schema is not its publisher's; expected {EXPECTED}") from None
    return out, [f"events of {t} at their log time (no header.stamp)" for t in sorted(header_less)]


def _tick(t: int, t0: int, m: Mapping) -> int:
    return (t - t0 + m.tick_ns // 2) // m.tick_ns


def _fits(what: str, t: int, t0: int, m: Mapping) -> None:
    """A time (ns) that lies too far after the first for a trial (uint32 ticks, times < 1.8e10 s) is refused.
    Python ints: a log time is a uint64 and may not fit numpy's int64."""
    tick = _tick(t, t0, m)
    if tick > MAX_TICK or tick * m.tick_s >= MAX_TIME_S:
        raise ImportProblem(f"{what} lies {(t - t0) / 1e9:.6g} s after the first mapped message: more than a trial "
                            f"holds (2**32 ticks of tick_s = {m.tick_s:g} s, or 1.8e10 s); a header.stamp or log "
                            "time far from the others?")


def _ticks(what: str, times: list[int], t0: int, m: Mapping) -> np.ndarray:
    """A channel's ticks: its times (ns) from `t0` rounded to tick_s, checked to fit a trial and to increase."""
    if times:
        _fits(what, max(times), t0, m)
    ticks = [_tick(t, t0, m) for t in times]
    for i in range(len(ticks) - 1):
        if ticks[i + 1] < ticks[i]:
            raise ImportProblem(f"{what}: message {i + 2} is stamped {(times[i] - times[i + 1]) / 1e9:.9g} s before "
                                f"message {i + 1} (header.stamp goes back in time): use [time] source = \"log\"")
        if ticks[i + 1] == ticks[i]:
            raise ImportProblem(f"{what}: messages {i + 1} and {i + 2} fall in one tick of tick_s = {m.tick_s:g} s "
                                f"(at {(times[i] - t0) / 1e9:.9g} s and {(times[i + 1] - t0) / 1e9:.9g} s): give a "
                                "smaller tick_s")
    return np.array(ticks, dtype=np.int64)


def read(data: bytes, name: str, declared: dict[str, Any]) -> Imported:
    """One MCAP bag -> Imported, through the declared mapping (see the module docstring).

    Raises:
        ImportProblem: one line naming what was expected (a bad mapping, a file that is not a complete ROS 2
            MCAP bag, a mapped topic whose messages lack a path, times that collide at tick_s).
    """
    m = load_mapping(declared)
    declarations = _declarations(m)
    in_bag = _channels(data)
    present = [t for t in m.topics if t in in_bag]
    if not present:
        have = ", ".join(sorted(in_bag)[:8]) + (" ..." if len(in_bag) > 8 else "") or "no topics"
        raise ImportProblem(f"no mapped topic in the bag (mapped: {', '.join(m.topics)}; the bag has: {have}): "
                            f"expected the topics of mapping {m.path}")
    for t in present:
        for chan, schema in in_bag[t]:
            _check_encoding(t, chan, schema)
    topics, notes = _decode(data, m, present, in_bag)
    notes.insert(0, f"mapping {m.path} (sha256 {m.sha256[:12]}): {len(m.fields)} field(s), {len(m.events)} "
                    f"event(s), {m.time_source} time, tick_s {m.tick_s:g}")
    absent = [t for t in m.topics if t not in in_bag]
    empty = [t for t in present if not topics[t].times]
    if absent:
        notes.append(f"mapped topics not in the bag (absent from the trial): {', '.join(absent)}")
    if empty:
        notes.append(f"mapped topics without messages (absent from the trial): {', '.join(empty)}")
    if len(empty) == len(present):
        raise ImportProblem(f"the mapped topics in the bag ({', '.join(present)}) have no messages: expected a bag "
                            "with data")
    t0 = min(min(topics[t].times) for t in present if topics[t].times)

    chans = {}
    for chan in dict.fromkeys(f.channel for f in m.fields):
        maps = [f for f in m.fields if f.channel == chan]
        topic = topics.get(maps[0].topic)
        if topic is None or not topic.times:
            continue
        ticks = _ticks(f"channel {chan!r} (topic {maps[0].topic})", topic.times, t0, m)
        cols = [topic.fields.index(f) for f in maps]
        values = np.array(topic.rows, dtype=np.float64)[:, cols]
        chans[chan] = channel([f.name for f in maps], ticks, values, m.tick_s,
                              _channel_fields(m, chan, maps, declarations))
    events = []
    for t_name, kind in m.events:
        for t in topics[t_name].times if t_name in topics else ():
            _fits(f"event {kind} (topic {t_name})", t, t0, m)  # events may share a tick: no increase asked
            tick = _tick(t, t0, m)
            events.append(Event(tick=tick, time_s=tick * m.tick_s, kind=kind,
                                detail={"source": f"a message on {t_name}", "topic": t_name}))
    events.sort(key=lambda e: e.tick)
    return Imported(layout=f"mcap ros2, {m.time_source} time", tick_s=m.tick_s, channels=chans, events=events,
                    scene=m.scene, controller=m.controller, paper=m.paper, notes=notes, start_unix_s=t0 / 1e9,
                    criterion=_criterion(m.scene), options=("mapping",))
