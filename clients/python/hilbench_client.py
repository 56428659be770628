"""A hilbench controller client in one file: the loop's frames, the CRC, the liveliness
token and a serve loop around a law given as a function.

Needs only eclipse-zenoh (1.10.x) and the standard library. The wire protocol it speaks
is docs/protocol.md of the hilbench repository; the launcher passes the bench in the
environment (``hilbench run --controller-cmd "python3 my_law.py"``):

- HILBENCH_BENCH_ID: the bench id (keys under hil/<id>/)
- HILBENCH_CONNECT: comma-separated Zenoh endpoints to connect to
- HILBENCH_SCENARIO: the run's scenario file (TOML)

A law is a function ``law(sample, state) -> Answer``, called once per fresh sample in
tick order; ``state`` is a dict it may keep anything in.
"""

from __future__ import annotations

import json
import math
import os
import struct
import sys
import threading
import time
import tomllib
import zlib
from dataclasses import dataclass, field
from typing import Callable, Optional

import zenoh

# The wire protocol's version and the message tags, mixed into each frame's CRC
# (docs/protocol.md, "Frames"). Protocol 2: every joint array carries its length.
PROTOCOL = 2
TAG_SAMPLE, TAG_COMMAND, TAG_STATUS, TAG_TRACE, TAG_EVENT, TAG_CONTROL = 1, 2, 3, 4, 5, 6
MAX_PAYLOAD_BYTES = 512
MAX_JOINTS = 8
RUN_EVENT_STARTED, RUN_EVENT_DONE = 0, 1


class FrameError(ValueError):
    """A payload that is not one well-formed frame of the expected type."""


# --- postcard primitives -------------------------------------------------------------

def put_varint(out: bytearray, v: int) -> None:
    """Unsigned LEB128, as postcard writes u16/u32/u64."""
    if v < 0:
        raise ValueError("varint of a negative number")
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return


def get_varint(buf: bytes, pos: int, max_bytes: int = 5) -> tuple[int, int]:
    v, shift = 0, 0
    for i in range(max_bytes):
        if pos >= len(buf):
            raise FrameError("varint runs past the end")
        b = buf[pos]
        pos += 1
        v |= (b & 0x7F) << shift
        if not b & 0x80:
            return v, pos
        shift += 7
    raise FrameError("varint too long")


def zigzag(v: int) -> int:
    return (v << 1) ^ (v >> 31)


def unzigzag(v: int) -> int:
    return (v >> 1) ^ -(v & 1)


def get_f64(buf: bytes, pos: int) -> tuple[float, int]:
    if pos + 8 > len(buf):
        raise FrameError("f64 runs past the end")
    return struct.unpack_from("<d", buf, pos)[0], pos + 8


def seal(tag: int, body: bytes) -> bytes:
    """A frame: the postcard body, then CRC-32 (IEEE) over the protocol byte, the tag
    byte and the body."""
    return bytes(body) + struct.pack("<I", zlib.crc32(bytes([PROTOCOL, tag]) + bytes(body)))


def put_f64s(out: bytearray, xs) -> None:
    """A joint array: its length (a varint), then the f64 values."""
    put_varint(out, len(xs))
    out += struct.pack(f"<{len(xs)}d", *xs)


def get_f64s(buf: bytes, pos: int) -> tuple[tuple[float, ...], int]:
    n, pos = get_varint(buf, pos)
    if n > MAX_JOINTS:
        raise FrameError(f"{n} joints: at most {MAX_JOINTS}")
    xs = []
    for _ in range(n):
        x, pos = get_f64(buf, pos)
        xs.append(x)
    return tuple(xs), pos


def open_frame(tag: int, frame: bytes) -> bytes:
    """The body of a frame of type ``tag``; FrameError if its checksum fails."""
    if len(frame) > MAX_PAYLOAD_BYTES:
        raise FrameError(f"payload of {len(frame)} bytes exceeds the limit")
    if len(frame) < 4:
        raise FrameError("shorter than a frame")
    body, crc = frame[:-4], frame[-4:]
    if struct.pack("<I", zlib.crc32(bytes([PROTOCOL, tag]) + body)) != crc:
        if struct.pack("<I", zlib.crc32(bytes([tag]) + body)) == crc:
            raise FrameError(f"a frame of protocol 1: this client speaks protocol {PROTOCOL}")
        raise FrameError("checksum mismatch")
    return body


# --- the loop's messages -------------------------------------------------------------

@dataclass
class Sample:
    seq: int
    tick: int
    # one encoder count per joint (n joints: 2 on the paper's arm)
    counts: tuple[int, ...]
    # (q_1..q_n, dq_1..dq_n) when the scenario sends the exact state, else None
    exact: Optional[tuple[float, ...]] = None


def decode_sample(frame: bytes) -> Sample:
    body = open_frame(TAG_SAMPLE, frame)
    seq, p = get_varint(body, 0)
    tick, p = get_varint(body, p)
    n, p = get_varint(body, p)
    if not 1 <= n <= MAX_JOINTS:
        raise FrameError(f"{n} joints")
    counts = []
    for _ in range(n):
        c, p = get_varint(body, p)
        counts.append(unzigzag(c))
    if p >= len(body):
        raise FrameError("no Option tag")
    exact = None
    if body[p] == 1:
        q, p = get_f64s(body, p + 1)
        dq, p = get_f64s(body, p)
        if len(q) != n or len(dq) != n:
            raise FrameError("exact state of another joint count")
        exact = q + dq
    elif body[p] == 0:
        p += 1
    else:
        raise FrameError("bad Option tag")
    if p != len(body):
        raise FrameError(f"{len(body) - p} trailing bytes")
    return Sample(seq, tick, tuple(counts), exact)


def encode_sample(s: Sample) -> bytes:
    out = bytearray()
    for v in (s.seq, s.tick, len(s.counts), *(zigzag(c) for c in s.counts)):
        put_varint(out, v)
    if s.exact is None:
        out.append(0)
    else:
        out.append(1)
        n = len(s.counts)
        put_f64s(out, s.exact[:n])
        put_f64s(out, s.exact[n:])
    return seal(TAG_SAMPLE, out)


def encode_command(seq: int, tick: int, tau_nm: tuple[float, ...]) -> bytes:
    out = bytearray()
    put_varint(out, seq)
    put_varint(out, tick)
    put_f64s(out, tau_nm)
    return seal(TAG_COMMAND, out)


def decode_command(frame: bytes) -> tuple[int, int, tuple[float, ...]]:
    body = open_frame(TAG_COMMAND, frame)
    seq, p = get_varint(body, 0)
    tick, p = get_varint(body, p)
    tau, p = get_f64s(body, p)
    if p != len(body):
        raise FrameError("trailing bytes")
    return seq, tick, tau


@dataclass
class Trace:
    """What the controller did with sample ``tick`` (for the monitor)."""
    tick: int
    dq_measured_rad_s: tuple[float, ...]
    qd_dot_rad_s: tuple[float, ...]
    error_rad_s: tuple[float, ...]
    z_rad: tuple[float, ...]
    tau_nm: tuple[float, ...]
    compute_ns: int = 0
    rejected: int = 0


def encode_trace(t: Trace) -> bytes:
    out = bytearray()
    put_varint(out, t.tick)
    for xs in (t.dq_measured_rad_s, t.qd_dot_rad_s, t.error_rad_s, t.z_rad, t.tau_nm):
        put_f64s(out, xs)
    put_varint(out, min(t.compute_ns, 2**32 - 1))
    put_varint(out, t.rejected)
    return seal(TAG_TRACE, out)


def event_kind(frame: bytes) -> int:
    """RUN_EVENT_STARTED or RUN_EVENT_DONE (the variant index of a RunEvent frame)."""
    body = open_frame(TAG_EVENT, frame)
    kind, _ = get_varint(body, 0)
    return kind


@dataclass
class Answer:
    """A law's answer to one sample: the torques (one per joint), and what it saw (for
    the trace; left out, zeros)."""
    tau_nm: tuple[float, ...]
    dq_measured_rad_s: Optional[tuple[float, ...]] = None
    qd_dot_rad_s: Optional[tuple[float, ...]] = None
    error_rad_s: Optional[tuple[float, ...]] = None
    z_rad: Optional[tuple[float, ...]] = None


# --- the bench -------------------------------------------------------------------------

@dataclass
class Bench:
    bench_id: str
    connect: list[str]
    scenario: dict
    counts_per_rev: tuple[int, ...]
    tick_s: float
    ticks: int

    @staticmethod
    def from_env() -> "Bench":
        missing = [v for v in ("HILBENCH_BENCH_ID", "HILBENCH_CONNECT", "HILBENCH_SCENARIO") if not os.environ.get(v)]
        if missing:
            raise SystemExit(f"hilbench client: {', '.join(missing)} not set (hilbench run --controller-cmd sets them)")
        path = os.environ["HILBENCH_SCENARIO"]
        with open(path, "rb") as f:
            scenario = tomllib.load(f)
        tick_ns = scenario.get("timing", {}).get("tick_ns", 2_500_000)
        counts = scenario.get("sensor", {}).get("encoder_counts", [1_024_000, 655_360])
        duration_s = scenario.get("duration_s", 10.0)
        tick_s = tick_ns / 1e9
        return Bench(
            bench_id=os.environ["HILBENCH_BENCH_ID"],
            connect=[e for e in os.environ["HILBENCH_CONNECT"].split(",") if e],
            scenario=scenario,
            counts_per_rev=tuple(int(c) for c in counts),
            tick_s=tick_s,
            ticks=round(duration_s * 1e9 / tick_ns),
        )

    def key(self, leaf: str) -> str:
        return f"hil/{self.bench_id}/{leaf}"

    @property
    def joints(self) -> int:
        """The arm's joints n (one encoder resolution per joint in the scenario)."""
        return len(self.counts_per_rev)

    def position_rad(self, s: Sample) -> tuple[float, ...]:
        """The joint angles of a sample: encoder counts, or the exact state."""
        n = self.joints
        if len(s.counts) != n:
            raise FrameError(f"a sample of {len(s.counts)} joints on a bench of {n}")
        if any(self.counts_per_rev):
            return tuple(s.counts[i] * math.tau / self.counts_per_rev[i] for i in range(n))
        if s.exact is None:
            raise FrameError("the scenario has no encoder but the sample has no exact state")
        return s.exact[:n]

    def t_s(self, tick: int) -> float:
        """t_k in seconds, as the bench computes it (integer nanoseconds, then seconds)."""
        return tick * round(self.tick_s * 1e9) / 1e9


def _wait_for(session: zenoh.Session, key: str, timeout_s: float) -> None:
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        replies = session.liveliness().get(key, timeout=1.0)
        if any(r.ok is not None for r in replies):
            return
        time.sleep(0.01)
    raise SystemExit(f"hilbench client: nothing holds {key} within {timeout_s} s")


def serve(law: Callable[[Sample, dict], Answer], bench: Optional[Bench] = None, stats: Optional[dict] = None,
          frame: Callable[[int, int, tuple], Optional[bytes]] = encode_command) -> dict:
    """Serves ``law`` on the bench until the plant ends the trial; returns counters.

    ``frame(seq, tick, tau)`` makes the command's payload (None: send nothing); tests
    replace it to play a faulty controller."""
    bench = bench or Bench.from_env()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(bench.connect))
    session = zenoh.open(conf)
    command = session.declare_publisher(
        bench.key("command"), congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.REAL_TIME, express=True)
    trace = session.declare_publisher(
        bench.key("trace"), congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.DATA)
    counters = stats if stats is not None else {}
    counters.update(answered=0, stale=0, rejected=0)
    state: dict = {}
    done = threading.Event()
    newest = [-1]
    seq = [0]
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        start = time.perf_counter_ns()
        try:
            s = decode_sample(sample.payload.to_bytes())
        except FrameError:
            counters["rejected"] += 1
            return
        with lock:
            if s.tick > bench.ticks:
                counters["rejected"] += 1
                return
            if s.tick <= newest[0]:
                counters["stale"] += 1  # overtaken or a duplicate: not answered
                return
            newest[0] = s.tick
            a = law(s, state)
            payload = frame(seq[0], s.tick, a.tau_nm)
            if payload is not None:
                command.put(payload)
            seq[0] = (seq[0] + 1) % 2**32
            counters["answered"] += 1
            elapsed = time.perf_counter_ns() - start
            zeros = (0.0,) * len(a.tau_nm)
            seen = [x if x is not None else zeros for x in (a.dq_measured_rad_s, a.qd_dot_rad_s, a.error_rad_s, a.z_rad)]
            trace.put(encode_trace(Trace(s.tick, *seen, a.tau_nm, elapsed, counters["rejected"])))

    def on_event(sample: zenoh.Sample) -> None:
        try:
            if event_kind(sample.payload.to_bytes()) == RUN_EVENT_DONE:
                done.set()
        except FrameError:
            pass

    subs = [session.declare_subscriber(bench.key("sample"), on_sample),
            session.declare_subscriber(bench.key("event"), on_event)]
    # the plant starts once it sees our token: by then it must hear our commands and
    # the monitor our traces (both declare their subscribers before their tokens)
    _wait_for(session, bench.key("alive/plant/**"), 30.0)
    _wait_for(session, bench.key("alive/monitor/**"), 30.0)
    token = session.liveliness().declare_token(bench.key(f"alive/controller/py{os.getpid()}-{time.time_ns() % 10**12}"))
    plant_gone_since = None
    while not done.wait(0.05):
        alive = any(r.ok is not None for r in session.liveliness().get(bench.key("alive/plant/**"), timeout=0.5))
        plant_gone_since = None if alive else (plant_gone_since or time.monotonic())
        if plant_gone_since and time.monotonic() - plant_gone_since > 2.0:
            print(f"hilbench client: the plant of bench {bench.bench_id} is gone", file=sys.stderr)
            counters["plant_lost"] = True
            break
    token.undeclare()
    for s in subs:
        s.undeclare()
    session.close()
    return counters
