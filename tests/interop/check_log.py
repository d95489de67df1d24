#!/usr/bin/env python3
"""Check that a bedload log follows LOG-FORMAT.md (format 1), with third-party readers only.

    check_log.py LOG.mcap [--schemas DIR] [--cap N | --validate-all]

Exit status: 0 when every check passes; 1 when any fails (all failures are
collected, grouped by category, and printed; the last line names the first
failing category); 2 for bad arguments. Used by the Rust integration tests,
which run it as a subprocess and print its output on failure. Needs the PyPI
packages `mcap`, `msgpack`, `jsonschema` (and `zstandard` for zstd chunks);
see requirements.txt.

What is checked:

- File: read twice, with the seeking reader (`mcap.reader.make_reader`, via
  the summary and chunk indexes) and with the non-seeking reader with CRC
  validation (`NonSeekingReader(f, validate_crcs=True)`, every record in file
  order, chunk and data-section CRCs checked). Header library starts with
  `bedload `. Summary, Statistics and chunk indexes present, chunks zstd;
  chunk, data-section and summary CRCs non-zero (the summary CRC is
  recomputed here, which the mcap package does not do).
- Counts: messages per topic agree between both readers (count and a CRC of
  each topic's message bytes in order) and with the Statistics record's
  channel_message_counts; the other Statistics counts and the message time
  range agree with the file.
- Channels and schemas: every channel has a Schema record (schema_id != 0) of
  encoding `jsonschema`, the schema named for its topic, whose data is
  byte-identical to `schemas/<name>.json` and is a valid JSON Schema; data
  channels use message encoding `msgpack` or `json` (`log.encoding`), scene
  channels `json`.
- Messages: log_time == publish_time; for data messages
  log_time == round(t * 1e9) (half away from zero, as Rust rounds); log_time
  non-decreasing within each topic in file order. Every data message is
  decoded with `msgpack.unpackb(raw=False)` or `json.loads` and type-checked field by field
  (Python `float` for f64, `int` for integers, `bool` for bool, lists of
  those, every State list as long as `id`, floats finite). JSON Schema
  validation (jsonschema, against the schema in the message's Schema record)
  is slow, so it covers the first N messages of each topic (N = --cap,
  default 2000) plus the last one; --validate-all validates every message;
  the type and semantic checks are cheap and run on every message. Scene
  messages (JSON) are validated against `schemas/foxglove.SceneUpdate.json`
  under the same cap, and all of them get
  a cheap check (frame `world`, entity timestamps {sec, nsec} equal to the
  log_time, the bed topic one message at t = 0 with unlimited lifetime).
- Metadata: `bedload.run` (format == "1", software, seed, preset, config
  parses as a JSON object with particle.diameter > 0), `bedload.sizing`
  (q_b, mean_u_spt, n_particles, length, n_bed, tau_star, implied_q_b),
  `bedload.stage.spt` / `bedload.stage.mpt` (n_particles, length, n_bed, dt,
  duration): every value a string, numeric ones parse as float (counts and
  the seed as integers); each name at most once. `bedload.run` is required,
  `bedload.stage.STAGE` for each stage that has channels, `bedload.sizing`
  when the MPT stage is present.
- Semantics (from the format text, cheap, on every message): State steps
  0, 1, 2, ... with t = step * dt, ids strictly ascending and as many as the
  stage's n_particles, x in [0, L) and x = xu mod L, multi <= number of
  particles; events inside their step ((step-1)*dt <= t <= step*dt; for
  ParticleCollision t = (step-1+r_c)*dt, 0 <= r_c <= 1, i < j; times to
  within 1e-3 dt), written before
  the State of their step, ids among the stage's particles, BedCollision xi
  in [0, 1) and present in all or none of a topic's messages; the SPT stage
  starts with a pick-up at t = 0, step 0, and MPT has no pick-up at step 0.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import struct
import sys
import zlib
from collections import defaultdict
from pathlib import Path

try:
    import jsonschema
    import msgpack
    from mcap.reader import NonSeekingReader, make_reader
except ImportError as e:  # pragma: no cover - environment problem, not a log problem
    print(f"check_log.py: missing Python package: {e}. Install tests/interop/requirements.txt.", file=sys.stderr)
    sys.exit(2)

DEFAULT_SCHEMAS = Path(__file__).resolve().parent.parent.parent / "schemas"
DEFAULT_CAP = 2000
MAX_SHOWN = 12  # failures shown per category

MSGPACK, JSON, JSONSCHEMA = "msgpack", "json", "jsonschema"
SCENE = "foxglove.SceneUpdate"
STAGES = ("spt", "mpt")

DATA = (MSGPACK, JSON)  # log.encoding: the data channels are one or the other

# topic suffix -> (schema name, message encodings allowed)
TOPICS = {
    "state": ("bedload.State", DATA),
    "bed": ("bedload.BedCollision", DATA),
    "pickup": ("bedload.Pickup", DATA),
    "collision": ("bedload.ParticleCollision", DATA),  # /mpt only
    "flow": ("bedload.FlowProfile", DATA),  # /mpt only, coupled runs (MODEL.md 12): JSON Schema checked
    "scene/particles": (SCENE, (JSON,)),
    "scene/bed": (SCENE, (JSON,)),
    "scene/flow": (SCENE, (JSON,)),  # /mpt only, coupled runs
    "scene/plots": (SCENE, (JSON,)),  # the plotted values of the frames
    "scene/contacts": (SCENE, (JSON,)),  # the plotted values of the bed contacts
    "scene/collisions": (SCENE, (JSON,)),  # /mpt only: of the particle collisions
}
MPT_ONLY = {"collision", "flow", "scene/flow", "scene/collisions"}

F, I, B, LF, LI = "f64", "int", "bool", "[f64]", "[int]"
FIELDS = {
    "bedload.State": {"t": F, "step": I, "id": LI, "x": LF, "xu": LF, "y": LF, "u": LF, "v": LF, "multi": I,
                      "blocked": I, "capped": I},
    "bedload.BedCollision": {
        "t": F, "step": I, "id": I, "x": F, "xu": F, "y": F, "u_in": F, "v_in": F, "u_out": F,
        "v_out": F, "theta_in": F, "alpha": F, "xi": F, "stopped": B,
    },
    "bedload.Pickup": {"t": F, "step": I, "id": I, "x": F, "xu": F, "y": F, "u": F, "v": F},
    "bedload.ParticleCollision": {
        "t": F, "step": I, "i": I, "j": I, "r_c": F, "phi": F, "xi": F, "yi": F, "xj": F, "yj": F,
        "ui_in": F, "vi_in": F, "uj_in": F, "vj_in": F, "ui_out": F, "vi_out": F, "uj_out": F, "vj_out": F,
    },
}
OPTIONAL = {"bedload.BedCollision": {"xi"}, "bedload.State": {"blocked", "capped"}}

STAGE_KEYS = ("n_particles", "length", "n_bed", "dt", "duration")
METADATA = {
    "bedload.run": ("format", "software", "seed", "preset", "config"),
    "bedload.sizing": ("q_b", "mean_u_spt", "n_particles", "length", "n_bed", "tau_star", "implied_q_b"),
    "bedload.stage.spt": STAGE_KEYS,
    "bedload.stage.mpt": STAGE_KEYS,
    "bedload.end": ("completed",),  # an addition to format 1: how the run ended
    # graded sediment (MODEL.md 18), only with more than one size class
    "bedload.grains": ("classes", "d_m", "d_g", "d_m_realised", "d_g_realised", "sand_fraction", "bed", "length", "hiding"),
}
NUMERIC = {
    "bedload.run": ("format", "seed"),
    "bedload.grains": ("d_m", "d_g", "d_m_realised", "d_g_realised", "sand_fraction", "length"),
}
INTEGER_KEYS = {"format", "seed", "n_particles", "n_bed"}

FOOTER_LEN = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc
MAGIC_LEN = 8


def rust_round_ns(t: float) -> int:
    """round(t * 1e9) as Rust's f64::round (half away from zero) then `as u64`."""
    x = t * 1e9
    f = math.floor(x)
    return int(f) + (1 if x - f >= 0.5 else 0)


def parse_topic(topic: str):
    """'/mpt/scene/bed' -> ('mpt', 'scene/bed'); None if not a format-1 topic."""
    parts = topic.split("/", 2)
    if len(parts) != 3 or parts[0] != "" or parts[1] not in STAGES or parts[2] not in TOPICS:
        return None
    if parts[2] in MPT_ONLY and parts[1] != "mpt":
        return None
    return parts[1], parts[2]


class Failures:
    """Failures collected by category, in the order categories first fail."""

    def __init__(self):
        self.by_cat: dict[str, list[str]] = {}
        self.counts: dict[str, int] = defaultdict(int)
        self.warnings: list[str] = []

    def add(self, cat: str, msg: str):
        self.counts[cat] += 1
        lst = self.by_cat.setdefault(cat, [])
        if len(lst) < MAX_SHOWN:
            lst.append(msg)

    def check(self, ok: bool, cat: str, msg: str) -> bool:
        if not ok:
            self.add(cat, msg)
        return ok

    def warn(self, msg: str):
        self.warnings.append(msg)

    def __bool__(self):
        return bool(self.by_cat)


# ---------------------------------------------------------------------------------------------
# message checks


def type_errors(obj, schema_name: str):
    """Exact Python types of the known fields (extra fields are allowed). Returns a list of errors."""
    errs = []
    if not isinstance(obj, dict):
        return [f"not a map but {type(obj).__name__}"]
    spec = FIELDS[schema_name]
    optional = OPTIONAL.get(schema_name, ())
    for key, kind in spec.items():
        if key not in obj:
            if key not in optional:
                errs.append(f"missing field {key!r}")
            continue
        v = obj[key]
        if kind == F:
            if type(v) is not float:
                errs.append(f"{key}: expected float (f64), got {type(v).__name__} {v!r}")
            elif not math.isfinite(v):
                errs.append(f"{key}: not finite: {v!r}")
        elif kind == I:
            if type(v) is not int or v < 0:
                errs.append(f"{key}: expected unsigned int, got {type(v).__name__} {v!r}")
        elif kind == B:
            if type(v) is not bool:
                errs.append(f"{key}: expected bool, got {type(v).__name__} {v!r}")
        else:
            if type(v) is not list:
                errs.append(f"{key}: expected list, got {type(v).__name__}")
                continue
            types = set(map(type, v))
            want = float if kind == LF else int
            if types - {want}:
                errs.append(f"{key}: expected list of {want.__name__}, found {sorted(t.__name__ for t in types)}")
            elif kind == LF and v and not math.isfinite(sum(v)):
                errs.append(f"{key}: contains a non-finite value")
            elif kind == LI and v and min(v) < 0:
                errs.append(f"{key}: negative id")
    if schema_name == "bedload.State" and type(obj.get("id")) is list:
        n = len(obj["id"])
        for key in ("x", "xu", "y", "u", "v"):
            if type(obj.get(key)) is list and len(obj[key]) != n:
                errs.append(f"{key}: length {len(obj[key])} != len(id) {n}")
    return errs


def scene_errors(obj, log_time: int, is_bed: bool):
    """Cheap structural checks of a SceneUpdate, run on every scene message."""
    if not isinstance(obj, dict):
        return [f"not a JSON object but {type(obj).__name__}"]
    errs = []
    ents = obj.get("entities")
    if not isinstance(ents, list) or not isinstance(obj.get("deletions"), list):
        return ["entities and deletions must be arrays"]
    want = {"sec": log_time // 1_000_000_000, "nsec": log_time % 1_000_000_000}
    for e in ents:
        if not isinstance(e, dict):
            errs.append("entity is not an object")
            continue
        eid = e.get("id")
        if e.get("frame_id") != "world":
            errs.append(f"entity {eid!r}: frame_id {e.get('frame_id')!r}, expected 'world'")
        ts = e.get("timestamp")
        if not (isinstance(ts, dict) and type(ts.get("sec")) is int and type(ts.get("nsec")) is int):
            errs.append(f"entity {eid!r}: timestamp must be {{sec, nsec}} integers, got {ts!r}")
        elif ts != want and {k: ts[k] for k in ("sec", "nsec")} != want:
            errs.append(f"entity {eid!r}: timestamp {ts} != log_time {want}")
        lt = e.get("lifetime")
        if not (isinstance(lt, dict) and type(lt.get("sec")) is int and type(lt.get("nsec")) is int):
            errs.append(f"entity {eid!r}: lifetime must be {{sec, nsec}} integers, got {lt!r}")
        elif is_bed and (lt["sec"], lt["nsec"]) != (0, 0):
            errs.append(f"entity {eid!r}: the bed's lifetime must be unlimited (0), got {lt}")
    return errs


class StageState:
    """What the semantic checks remember per stage while reading in file order."""

    def __init__(self, meta: dict | None):
        self.dt = meta.get("dt") if meta else None
        self.length = meta.get("length") if meta else None
        self.n = meta.get("n_particles") if meta else None
        # MODEL.md 15 (bed.exchange = "rate"): N changes, ids are never reused
        self.exchange = bool(meta) and meta.get("exchange") == "rate"
        self.last_step = None  # step of the last State written
        self.ids: set[int] | None = None
        self.max_id = -1  # the largest id seen in a State
        self.entrained: set[int] = set()  # entrained in the current step
        self.xi_seen: dict[str, set[bool]] = defaultdict(set)
        # MODEL.md 18: a graded stage's classes (None: one class), by id
        self.n_classes: int | None = None
        self.class_of: dict[int, int] = {}
        self.spt_start_pickup = False


def check_x(f: Failures, where: str, key: str, x, xu, L):
    if L is None:
        return
    if not (0.0 <= x < L):
        f.add("semantics", f"{where}: {key} = {x!r} not in [0, L = {L!r})")
    if xu is not None:
        k = (xu - x) / L
        if abs(k - round(k)) > 1e-6:
            f.add("semantics", f"{where}: {key} = {x!r} is not xu = {xu!r} wrapped into [0, {L!r})")


def semantics(f: Failures, st: StageState, stage: str, kind: str, obj: dict, where: str):
    dt, L = st.dt, st.length
    # loose enough for t accumulated step by step in f64, tight enough to catch an off-by-one step
    tol = 1e-3 * dt if dt else None
    t, step = obj.get("t"), obj.get("step")
    if kind == "state":
        ids = obj["id"]
        if st.last_step is None:
            f.check(step == 0 and t == 0.0, "semantics", f"{where}: the first State must be step 0 at t = 0, got step {step}, t {t!r}")
        else:
            f.check(step == st.last_step + 1, "semantics", f"{where}: State step {step} after step {st.last_step} (one State per step)")
        st.last_step = step
        if tol is not None:
            f.check(abs(t - step * dt) <= tol, "semantics", f"{where}: t = {t!r} but step * dt = {step * dt!r}")
        f.check(all(a < b for a, b in zip(ids, ids[1:])), "semantics", f"{where}: ids not strictly ascending")
        if st.exchange:
            # the grains that join are exactly the step's entrainments, with
            # ids above every id seen before (never reused); the exchange counts
            if st.ids is not None:
                new = set(ids) - st.ids
                f.check(new == st.entrained, "semantics",
                        f"{where}: grains {sorted(new)} joined, entrained were {sorted(st.entrained)}")
                f.check(all(i > st.max_id for i in new), "semantics", f"{where}: an id is reused")
            for key in ("blocked", "capped"):
                f.check(type(obj.get(key)) is int and obj[key] >= 0, "semantics",
                        f"{where}: exchange log without a count {key!r}")
            st.entrained = set()
            if ids:
                st.max_id = max(st.max_id, max(ids))
        elif st.n is not None:
            f.check(len(ids) == st.n, "semantics", f"{where}: {len(ids)} particles, bedload.stage.{stage} n_particles = {st.n}")
        f.check(obj["multi"] <= len(ids), "semantics", f"{where}: multi = {obj['multi']} > {len(ids)} particles")
        if L is not None:
            xs, xus = obj["x"], obj["xu"]
            if xs and not (min(xs) >= 0.0 and max(xs) < L):
                f.add("semantics", f"{where}: x outside [0, L = {L!r}): min {min(xs)!r}, max {max(xs)!r}")
            for k, (x, xu) in enumerate(zip(xs, xus)):
                q = (xu - x) / L
                if abs(q - round(q)) > 1e-6:
                    f.add("semantics", f"{where}: particle {ids[k]}: x = {x!r} is not xu = {xu!r} wrapped into [0, {L!r})")
                    break
        if st.n_classes is not None:
            cls = obj.get("class")
            if f.check(isinstance(cls, list) and len(cls) == len(ids), "semantics",
                       f"{where}: a graded State needs `class`, one per particle"):
                for pid, c in zip(ids, cls):
                    f.check(0 <= c < st.n_classes, "semantics", f"{where}: particle {pid} of class {c}")
                    f.check(st.class_of.setdefault(pid, c) == c, "semantics", f"{where}: particle {pid} changed class")
            f.check(type(obj.get("overlaps")) is int, "semantics", f"{where}: a graded State needs `overlaps`")
        else:
            f.check("class" not in obj and "overlaps" not in obj, "semantics",
                    f"{where}: `class` or `overlaps` in a stage of one class")
        st.ids = set(ids)
        return

    # events
    is_spt_start = stage == "spt" and kind == "pickup" and step == 0
    if is_spt_start:
        f.check(t == 0.0 and st.last_step is None, "semantics",
                f"{where}: an SPT pick-up at step 0 must be the stage start (t = 0, before State step 0), got t {t!r}")
        st.spt_start_pickup = True
    else:
        if stage == "mpt" and kind == "pickup" and step == 0:
            f.add("semantics", f"{where}: MPT initial placements are not pick-ups (pick-up at step 0)")
        f.check(step >= 1, "semantics", f"{where}: event at step {step}; events belong to steps >= 1")
        f.check(st.last_step is not None and st.last_step == step - 1, "semantics",
                f"{where}: event of step {step} written after State step {st.last_step} (events come before the State of their step)")
        if tol is not None and step >= 1:
            lo, hi = (step - 1) * dt, step * dt
            f.check(lo - tol <= t <= hi + tol, "semantics", f"{where}: t = {t!r} outside its step [{lo!r}, {hi!r}]")
    if kind == "collision":
        i, j, r_c = obj["i"], obj["j"], obj["r_c"]
        f.check(i < j, "semantics", f"{where}: i = {i} must be the lower id (j = {j})")
        f.check(0.0 <= r_c <= 1.0, "semantics", f"{where}: r_c = {r_c!r} not in [0, 1]")
        if tol is not None:
            want = (step - 1 + r_c) * dt
            f.check(abs(t - want) <= tol, "semantics", f"{where}: t = {t!r} but (step - 1 + r_c) * dt = {want!r}")
        ids = (i, j)
        check_x(f, where, "xi", obj["xi"], None, L)
        check_x(f, where, "xj", obj["xj"], None, L)
    else:
        ids = (obj["id"],)
        check_x(f, where, "x", obj["x"], obj["xu"], L)
    if kind == "bed":
        has = "xi" in obj
        st.xi_seen[where.split(" #")[0]].add(has)
        if has:
            f.check(0.0 <= obj["xi"] < 1.0, "semantics", f"{where}: xi = {obj['xi']!r} not in [0, 1)")
    if st.n_classes is not None:
        keys = {"collision": ("class_i", "class_j"), "bed": ("class",), "pickup": ("class",)}[kind]
        for pid, key in zip(ids, keys):
            c = obj.get(key)
            if f.check(type(c) is int and 0 <= c < st.n_classes, "semantics", f"{where}: {key} = {c!r}"):
                if kind == "pickup" and st.exchange:
                    st.class_of[pid] = c
                elif pid in st.class_of:
                    f.check(st.class_of[pid] == c, "semantics", f"{where}: {key} = {c} but the State says {st.class_of[pid]}")
        if kind == "bed":
            f.check(type(obj.get("sphere")) is int and type(obj.get("hidden")) is bool, "semantics",
                    f"{where}: a graded bed contact needs `sphere` and `hidden`")
    else:
        for key in ("class", "class_i", "class_j", "sphere", "hidden"):
            f.check(key not in obj, "semantics", f"{where}: `{key}` in a stage of one class")
    if st.exchange and kind == "pickup":
        f.check(obj.get("cause") == "entrainment", "semantics",
                f"{where}: a pick-up in an exchange stage must be an entrainment, got cause {obj.get('cause')!r}")
        f.check(obj["id"] > st.max_id, "semantics", f"{where}: entrained grain {obj['id']} reuses an id")
        st.entrained.add(obj["id"])
        return
    if st.ids is not None:
        for pid in ids:
            f.check(pid in st.ids, "semantics", f"{where}: particle {pid} is not in the stage's State ids")


# ---------------------------------------------------------------------------------------------
# file-level passes


def file_records(f: Failures, path: Path, reader):
    """Header, summary, statistics, CRCs. Returns the summary (or None)."""
    try:
        header = reader.get_header()
        f.check(header.library.startswith("bedload "), "file", f"header library {header.library!r} does not start with 'bedload '")
    except Exception as e:
        f.add("file", f"cannot read the header: {e!r}")
        header = None
    try:
        summary = reader.get_summary()
    except Exception as e:
        f.add("file", f"cannot read the summary: {e!r}")
        return header, None
    if summary is None:
        f.add("file", "no summary section (the file must have summary, statistics and indexes)")
        return header, None
    f.check(summary.statistics is not None, "file", "no Statistics record in the summary")
    f.check(len(summary.chunk_indexes) > 0, "file", "no chunk indexes (the file must be chunked and indexed)")
    for ci in summary.chunk_indexes:
        if ci.compression != "zstd":
            f.add("file", f"chunk at offset {ci.chunk_start_offset}: compression {ci.compression!r}, expected 'zstd'")
    with open(path, "rb") as fh:
        size = fh.seek(0, io.SEEK_END)
        # footer and summary CRC
        fh.seek(size - MAGIC_LEN - FOOTER_LEN)
        foot = fh.read(FOOTER_LEN)
        op, length, summary_start, summary_offset_start, summary_crc = struct.unpack("<BQQQI", foot)
        if f.check(op == 0x02 and length == 20, "file", "malformed footer"):
            if summary_crc == 0:
                f.add("file", "summary CRC is 0 (not computed)")
            elif summary_start:
                fh.seek(summary_start)
                data = fh.read(size - MAGIC_LEN - FOOTER_LEN - summary_start) + foot[:-4]
                calc = zlib.crc32(data)
                f.check(calc == summary_crc, "file", f"summary CRC mismatch (stored {summary_crc:08X}, computed {calc:08X})")
            # data end record just before the summary
            if summary_start >= 13:
                fh.seek(summary_start - 13)
                de = fh.read(13)
                dop, dlen, dcrc = struct.unpack("<BQI", de)
                if f.check(dop == 0x0F and dlen == 4, "file", "no DataEnd record just before the summary"):
                    f.check(dcrc != 0, "file", "data section CRC is 0 (not computed)")
        for ci in summary.chunk_indexes:
            fh.seek(ci.chunk_start_offset + 1 + 8 + 8 + 8 + 8)
            (crc,) = struct.unpack("<I", fh.read(4))
            if crc == 0:
                f.add("file", f"chunk at offset {ci.chunk_start_offset}: uncompressed CRC is 0 (not computed)")
    return header, summary


def seeking_pass(f: Failures, reader):
    counts: dict[str, int] = defaultdict(int)
    digests: dict[str, int] = defaultdict(int)
    try:
        for _schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            digests[channel.topic] = zlib.crc32(message.data, digests[channel.topic])
    except Exception as e:
        f.add("file", f"seeking reader failed after {sum(counts.values())} messages: {e!r}")
    return counts, digests


def grains_checks(f: Failures, g: dict, sizing: dict | None):
    """bedload.grains (MODEL.md 18a): the class table and the bed row agree."""
    try:
        classes, bed = json.loads(g.get("classes", "null")), json.loads(g.get("bed", "null"))
    except json.JSONDecodeError as e:
        f.add("metadata", f"bedload.grains: classes or bed is not JSON: {e}")
        return
    if not f.check(isinstance(classes, list) and isinstance(bed, list), "metadata",
                   "bedload.grains: classes and bed must be JSON arrays"):
        return
    for i, c in enumerate(classes):
        f.check(isinstance(c, dict) and set(c) == {"diameter", "bed_fraction", "realised_fraction", "n_bed"},
                "metadata", f"bedload.grains: class {i} = {c!r}")
    n = len(classes)
    f.check(n >= 2, "metadata", f"bedload.grains with {n} classes (written only with more than one)")
    f.check(all(isinstance(k, int) and 0 <= k < n for k in bed), "metadata", "bedload.grains: a bed class index out of range")
    for i, c in enumerate(classes):
        if isinstance(c, dict):
            f.check(c.get("n_bed") == sum(1 for k in bed if k == i), "metadata",
                    f"bedload.grains: class {i} n_bed = {c.get('n_bed')!r}, the bed row has {sum(1 for k in bed if k == i)}")
    if classes and all(isinstance(c, dict) for c in classes) and "length" in g:
        total = sum(classes[k]["diameter"] for k in bed if isinstance(k, int) and 0 <= k < n)
        f.check(abs(total - g["length"]) <= 1e-9 * g["length"], "metadata",
                f"bedload.grains: length {g['length']!r} is not the sum of the bed's diameters {total!r}")
    if sizing is not None and "n_bed" in sizing:
        f.check(sizing["n_bed"] == len(bed), "metadata",
                f"bedload.sizing n_bed = {sizing['n_bed']} but the bed row has {len(bed)} spheres")
    g["n_classes"] = n


def metadata_checks(f: Failures, reader, summary, path: Path):
    """Returns {name: {key: value}} with numbers parsed, for the semantic checks."""
    parsed: dict[str, dict] = {}
    records = []
    try:
        records = list(reader.iter_metadata())
    except Exception as e:
        if summary is not None:
            f.add("metadata", f"cannot read metadata: {e!r}")
            return parsed, 0
        # no usable summary (already reported): read the metadata records in the data section
        try:
            with open(path, "rb") as fh:
                for rec in NonSeekingReader(fh).iter_metadata():
                    records.append(rec)
        except Exception:
            pass  # the truncation itself is reported by the non-seeking pass
    seen = defaultdict(int)
    for rec in records:
        seen[rec.name] += 1
        if rec.name not in METADATA:
            f.warn(f"metadata record {rec.name!r} is not in format 1 (allowed, not checked)")
            continue
        vals = {}
        for key, value in rec.metadata.items():
            if not (isinstance(key, str) and isinstance(value, str)):
                f.add("metadata", f"{rec.name}: {key!r} = {value!r}: keys and values must be strings")
        for key in METADATA[rec.name]:
            if key not in rec.metadata:
                f.add("metadata", f"{rec.name}: missing key {key!r}")
                continue
            value = rec.metadata[key]
            numeric = rec.name not in ("bedload.run", "bedload.end", "bedload.grains") or key in NUMERIC.get(rec.name, ())
            if not numeric:
                vals[key] = value
                continue
            try:
                num = float(value)
                if not math.isfinite(num):
                    raise ValueError("not finite")
                if key in INTEGER_KEYS:
                    num = int(value)
                vals[key] = num
            except (ValueError, TypeError):
                kind = "an integer" if key in INTEGER_KEYS else "a number"
                f.add("metadata", f"{rec.name}: {key} = {value!r} does not parse as {kind}")
        if rec.name.startswith("bedload.stage.") and "exchange" in rec.metadata:
            vals["exchange"] = rec.metadata["exchange"]  # MODEL.md 15
        parsed[rec.name] = vals
    grains = parsed.get("bedload.grains")
    if grains is not None:
        grains_checks(f, grains, parsed.get("bedload.sizing"))
    for name, n in seen.items():
        f.check(n == 1, "metadata", f"metadata {name!r} written {n} times")
    run = parsed.get("bedload.run")
    if f.check(run is not None, "metadata", "no bedload.run metadata record") and run:
        f.check(run.get("format") == 1 and records_value(records, "bedload.run", "format") == "1", "metadata",
                f"bedload.run format = {records_value(records, 'bedload.run', 'format')!r}, expected '1'")
        f.check(bool(run.get("software")), "metadata", "bedload.run software is empty")
        if "config" in run:
            try:
                cfg = json.loads(run["config"])
                if f.check(isinstance(cfg, dict), "metadata", "bedload.run config is not a JSON object"):
                    d = (cfg.get("particle") or {}).get("diameter") if isinstance(cfg.get("particle"), dict) else None
                    f.check(isinstance(d, (int, float)) and not isinstance(d, bool) and d > 0, "metadata",
                            f"bedload.run config particle.diameter = {d!r}, expected a positive number (m)")
            except json.JSONDecodeError as e:
                f.add("metadata", f"bedload.run config is not JSON: {e}")
    return parsed, len(records)


def required_metadata(f: Failures, parsed: dict, stages_present: set[str]):
    for stage in sorted(stages_present):
        f.check(f"bedload.stage.{stage}" in parsed, "metadata", f"stage {stage} has channels but no bedload.stage.{stage} metadata")
    if "mpt" in stages_present:
        f.check("bedload.sizing" in parsed, "metadata", "no bedload.sizing metadata (written after the SPT stage)")


def records_value(records, name, key):
    for r in records:
        if r.name == name:
            return r.metadata.get(key)
    return None


def load_schema_files(f: Failures, schemas_dir: Path):
    files = {}
    for name in sorted({s for s, _ in TOPICS.values()}):
        p = schemas_dir / f"{name}.json"
        try:
            raw = p.read_bytes()
            obj = json.loads(raw)
            cls = jsonschema.validators.validator_for(obj, default=jsonschema.Draft202012Validator)
            cls.check_schema(obj)
            files[name] = (raw, cls(obj))
        except Exception as e:
            f.add("schemas", f"{p}: {e}")
    return files


# ---------------------------------------------------------------------------------------------


def check_channel(f: Failures, ch, sc, schema_files: dict, schemas_dir: Path, topic_info: dict, seen_topics: set, source: str):
    """One channel and its Schema record `sc` (None if absent). Fills topic_info[topic]."""
    where = f"channel {ch.id} {ch.topic!r}"
    if not f.check(ch.topic not in seen_topics, "channels", f"{where}: topic has more than one channel"):
        return
    seen_topics.add(ch.topic)
    parsed = parse_topic(ch.topic)
    if parsed is None:
        f.warn(f"{where}: not a format-1 topic (not checked)")
        return
    want_schema, want_enc = TOPICS[parsed[1]]
    topic_info[ch.topic] = (want_schema, ch.message_encoding)
    f.check(ch.message_encoding in want_enc, "channels", f"{where}: message encoding {ch.message_encoding!r}, expected one of {want_enc!r}")
    if not f.check(ch.schema_id != 0, "channels", f"{where}: no Schema record (schema_id 0)"):
        return
    if not f.check(sc is not None, "channels", f"{where}: schema id {ch.schema_id} not in the {source}"):
        return
    f.check(sc.encoding == JSONSCHEMA, "schemas", f"{where}: schema encoding {sc.encoding!r}, expected 'jsonschema'")
    f.check(sc.name == want_schema, "schemas", f"{where}: schema {sc.name!r}, expected {want_schema!r}")
    if sc.name in schema_files:
        f.check(sc.data == schema_files[sc.name][0], "schemas",
                f"{where}: Schema record data of {sc.name!r} is not byte-identical to {schemas_dir / (sc.name + '.json')}")
    try:
        obj = json.loads(sc.data)
        f.check(isinstance(obj, dict) and obj.get("title") == sc.name, "schemas", f"{where}: schema title is not {sc.name!r}")
    except Exception as e:
        f.add("schemas", f"{where}: Schema record data is not JSON: {e}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Check a bedload MCAP log against LOG-FORMAT.md (format 1).")
    ap.add_argument("log", type=Path, help="the .mcap file")
    ap.add_argument("--schemas", type=Path, default=DEFAULT_SCHEMAS, help="schemas/ directory (default: the repo's)")
    ap.add_argument("--cap", type=int, default=DEFAULT_CAP, help="JSON-Schema-validate the first N messages per topic plus the last (default 2000)")
    ap.add_argument("--validate-all", action="store_true", help="JSON-Schema-validate every message")
    args = ap.parse_args(argv)
    cap = math.inf if args.validate_all else args.cap
    if not args.log.is_file():
        print(f"check_log.py: no such file: {args.log}", file=sys.stderr)
        return 2

    f = Failures()
    schema_files = load_schema_files(f, args.schemas)

    # ---- pass 1: seeking reader ---------------------------------------------------------
    with open(args.log, "rb") as fh:
        try:
            reader = make_reader(fh)
        except Exception as e:
            print(f"bedload log check: {args.log}\nFAILED: [file] not an MCAP file: {type(e).__name__}: {e}")
            return 1
        header, summary = file_records(f, args.log, reader)
        seek_counts, seek_digests = seeking_pass(f, reader) if summary else ({}, {})
        channels = dict(summary.channels) if summary else {}
        schemas = dict(summary.schemas) if summary else {}
        meta, n_meta_records = metadata_checks(f, reader, summary, args.log)

    # channels and schemas (from the summary; from the data section if there is no summary)
    topic_info = {}  # topic -> (schema name, encoding)
    seen_topics = set()
    for cid, ch in sorted(channels.items()):
        check_channel(f, ch, schemas.get(ch.schema_id), schema_files, args.schemas, topic_info, seen_topics, "summary")

    # ---- pass 2: non-seeking reader, CRCs validated, every record in file order -------
    counts: dict[str, int] = defaultdict(int)
    digests: dict[str, int] = defaultdict(int)
    validated: dict[str, int] = defaultdict(int)
    last: dict[str, tuple] = {}
    last_time: dict[str, int] = {}
    first_time: dict[str, int] = {}
    stage_state = {s: StageState(meta.get(f"bedload.stage.{s}")) for s in STAGES}
    if "bedload.grains" in meta and "n_classes" in meta["bedload.grains"]:
        stage_state["mpt"].n_classes = meta["bedload.grains"]["n_classes"]
    ns_channels_checked = set()
    ns_channels = {}
    ns_failed = False
    total = 0
    t_min, t_max = None, None

    record_validators: dict[bytes, object] = {}

    def validator_for(schema_name, record):
        """msgpack data: the schema from the Schema record's data (checked above to be
        byte-identical to schemas/); scene messages: schemas/foxglove.SceneUpdate.json."""
        if schema_name == SCENE or record is None:
            entry = schema_files.get(schema_name)
            return entry[1] if entry else None
        if record.data not in record_validators:
            try:
                obj = json.loads(record.data)
                cls = jsonschema.validators.validator_for(obj, default=jsonschema.Draft202012Validator)
                cls.check_schema(obj)
                record_validators[record.data] = cls(obj)
            except Exception as e:
                f.add("schemas", f"Schema record {record.name!r} is not a valid JSON Schema: {str(e)[:300]}")
                record_validators[record.data] = None
        return record_validators[record.data]

    def validate(topic, schema_name, record, obj, where):
        validator = validator_for(schema_name, record)
        if validator is None:
            return
        errs = sorted(validator.iter_errors(obj), key=lambda e: list(e.absolute_path))
        for e in errs[:3]:
            path = "/".join(map(str, e.absolute_path)) or "(root)"
            f.add("json-schema", f"{where}: {path}: {e.message[:300]}")
        validated[topic] += 1

    try:
        with open(args.log, "rb") as fh:
            ns_reader = NonSeekingReader(fh, validate_crcs=True)
            for schema, ch, msg in ns_reader.iter_messages(log_time_order=False):
                topic = ch.topic
                n = counts[topic]
                counts[topic] += 1
                total += 1
                digests[topic] = zlib.crc32(msg.data, digests[topic])
                where = f"{topic} #{n}"
                if ch.id not in ns_channels_checked:
                    ns_channels_checked.add(ch.id)
                    ns_channels[ch.id] = ch
                    if summary is None:
                        check_channel(f, ch, schema, schema_files, args.schemas, topic_info, seen_topics, "data section")
                    else:
                        sch = channels.get(ch.id)
                        f.check(sch is not None and (sch.topic, sch.message_encoding, sch.schema_id) == (ch.topic, ch.message_encoding, ch.schema_id),
                                "channels", f"{where}: channel {ch.id} in the data section differs from the summary")
                        f.check(schema is not None and schema.name in schema_files and schema.data == schema_files[schema.name][0],
                                "schemas", f"{where}: data-section Schema record of channel {ch.id} is missing or not byte-identical to schemas/")
                lt = msg.log_time
                t_min = lt if t_min is None else min(t_min, lt)
                t_max = lt if t_max is None else max(t_max, lt)
                f.check(lt == msg.publish_time, "timestamps", f"{where}: log_time {lt} != publish_time {msg.publish_time}")
                if topic in last_time:
                    f.check(lt >= last_time[topic], "timestamps", f"{where}: log_time {lt} < previous {last_time[topic]} on the topic")
                else:
                    first_time[topic] = lt
                last_time[topic] = lt
                info = topic_info.get(topic)
                if info is None:
                    continue
                schema_name, enc = info
                stage, kind = parse_topic(topic)
                # decode
                try:
                    if enc == MSGPACK:
                        obj = msgpack.unpackb(msg.data, raw=False)
                    elif enc == JSON:
                        obj = json.loads(msg.data.decode("utf-8"))
                    else:
                        continue  # wrong encoding already reported
                except Exception as e:
                    f.add("decode", f"{where}: cannot decode as {enc}: {type(e).__name__}: {str(e)[:200]}")
                    continue
                if n < cap:
                    validate(topic, schema_name, schema, obj, where)
                else:
                    last[topic] = (obj, where, schema)
                if schema_name == SCENE:
                    for e in scene_errors(obj, lt, kind == "scene/bed"):
                        f.add("scene", f"{where}: {e}")
                    if kind == "scene/bed":
                        f.check(n == 0 and lt == 0, "scene", f"{where}: /STAGE/scene/bed has one message, at t = 0 (log_time {lt})")
                    continue
                if enc not in DATA or schema_name not in FIELDS:
                    continue
                errs = type_errors(obj, schema_name)
                for e in errs:
                    f.add("types", f"{where}: {e}")
                if errs:
                    if kind == "state" and type(obj.get("step")) is int:
                        stage_state[stage].last_step = obj["step"]  # keep the step sequence checks in step
                    continue
                t = obj["t"]
                f.check(lt == rust_round_ns(t), "timestamps", f"{where}: log_time {lt} != round(t * 1e9) = {rust_round_ns(t)} (t = {t!r})")
                semantics(f, stage_state[stage], stage, kind, obj, where)
    except Exception as e:
        ns_failed = True
        f.add("file", f"non-seeking reader (CRC validation on) failed after {total} messages: {type(e).__name__}: {e}")

    all_channels = {**ns_channels, **channels}
    stages_present = {p[0] for c in all_channels.values() if (p := parse_topic(c.topic))}
    for stage in sorted(stages_present):
        f.check(f"/{stage}/state" in seen_topics, "channels", f"stage {stage} has channels but no /{stage}/state")
    required_metadata(f, meta, stages_present)

    for topic, (obj, where, record) in last.items():
        validate(topic, topic_info[topic][0], record, obj, where)

    # per-stage closing checks
    if "spt" in stages_present and "/spt/state" in counts:
        f.check(stage_state["spt"].spt_start_pickup, "semantics", "/spt/pickup has no stage-start pick-up at t = 0, step 0")
    for stage in STAGES:
        for topic, flags in stage_state[stage].xi_seen.items():
            f.check(len(flags) == 1, "semantics", f"{topic}: xi present in some BedCollision messages and absent in others")

    # ---- counts: seeking vs non-seeking vs Statistics -----------------------------------
    topics_all = sorted(set(counts) | set(seek_counts) | {c.topic for c in channels.values()})
    stats = summary.statistics if summary else None
    stat_counts = {}
    if stats is not None:
        for cid, c in stats.channel_message_counts.items():
            ch = channels.get(cid)
            if f.check(ch is not None, "counts", f"Statistics counts messages of unknown channel {cid}"):
                stat_counts[ch.topic] = c
    # (skipped when a reader failed: its counts are partial, and the failure is reported above)
    seek_failed = "file" in f.by_cat and any(m.startswith("seeking reader failed") for m in f.by_cat["file"])
    for topic in topics_all if summary and not (ns_failed or seek_failed) else ():
        a, b = seek_counts.get(topic, 0), counts.get(topic, 0)
        f.check(a == b, "counts", f"{topic}: seeking reader {a} messages, non-seeking reader {b}")
        if a == b:
            f.check(seek_digests.get(topic, 0) == digests.get(topic, 0), "counts", f"{topic}: the two readers return different message bytes")
        if stats is not None:
            s = stat_counts.get(topic, 0)
            f.check(s == b, "counts", f"{topic}: Statistics channel_message_counts {s}, file has {b}")
    if stats is not None and not (ns_failed or seek_failed):
        f.check(stats.message_count == total, "counts", f"Statistics message_count {stats.message_count}, file has {total}")
        f.check(stats.channel_count == len(channels), "counts", f"Statistics channel_count {stats.channel_count}, summary has {len(channels)} channels")
        f.check(stats.schema_count == len(schemas), "counts", f"Statistics schema_count {stats.schema_count}, summary has {len(schemas)} schemas")
        f.check(stats.metadata_count == n_meta_records, "counts", f"Statistics metadata_count {stats.metadata_count}, file has {n_meta_records}")
        f.check(stats.chunk_count == len(summary.chunk_indexes), "counts", f"Statistics chunk_count {stats.chunk_count}, {len(summary.chunk_indexes)} chunk indexes")
        if total:
            f.check((stats.message_start_time, stats.message_end_time) == (t_min, t_max), "counts",
                    f"Statistics time range {stats.message_start_time}..{stats.message_end_time}, messages span {t_min}..{t_max}")

    # ---- report ------------------------------------------------------------------------
    print(f"bedload log check: {args.log}")
    if header is not None:
        print(f"  header library: {header.library!r}")
    print(f"  metadata: {', '.join(sorted(meta)) or '(none)'}")
    w = max([len(t) for t in topics_all] + [5])
    print(f"  {'topic':<{w}}  {'schema':<26} {'encoding':<8} {'messages':>9} {'validated':>9}  time span (s)")
    for topic in topics_all:
        schema_name, enc = topic_info.get(topic, ("?", "?"))
        span = f"{first_time[topic] / 1e9:.6g} .. {last_time[topic] / 1e9:.6g}" if topic in first_time else "-"
        print(f"  {topic:<{w}}  {schema_name:<26} {enc:<8} {counts.get(topic, 0):>9} {validated.get(topic, 0):>9}  {span}")
    print(f"  {total} messages; JSON Schema validation: {'all' if cap == math.inf else f'first {args.cap} + last'} per topic; types and semantics: all")
    for wmsg in f.warnings:
        print(f"  warning: {wmsg}")
    if not f:
        print("OK")
        return 0
    for cat, msgs in f.by_cat.items():
        print(f"FAIL [{cat}] {f.counts[cat]} failure(s):")
        for m in msgs:
            print(f"    {m}")
        if f.counts[cat] > len(msgs):
            print(f"    ... and {f.counts[cat] - len(msgs)} more")
    first = next(iter(f.by_cat))
    print(f"FAILED: {sum(f.counts.values())} failure(s) in {len(f.by_cat)} categor{'y' if len(f.by_cat) == 1 else 'ies'}; first: [{first}] {f.by_cat[first][0]}")
    return 1


if __name__ == "__main__":
    sys.exit(main())
