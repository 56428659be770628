"""A faulty external controller for bench/tests/external.rs: the paper's PD+ (examples/python)
whose answers are spoiled as the first argument says: nan (NaN torques from tick 100),
garbage (random bytes instead of commands), silent (answers nothing), late (each answer
8 ms after its sample), future (answers to samples not yet taken), v1 (the commands of
wire protocol 1: two joints without their count, the checksum without the version)."""

import os
import random
import struct
import sys
import time
import zlib

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "clients", "python"))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "examples", "python"))
import hilbench_client as hc  # noqa: E402
import pd_plus  # noqa: E402

mode = sys.argv[1]
bench = hc.Bench.from_env()
law = pd_plus.make_law(bench)


def spoiled_law(s, state):
    if mode == "late":
        time.sleep(0.008)
    a = law(s, state)
    if mode == "nan" and s.tick >= 100:
        a.tau_nm = (float("nan"), float("nan"))
    return a


def frame(seq, tick, tau):
    if mode == "garbage":
        return bytes(random.getrandbits(8) for _ in range(random.randint(0, 40)))
    if mode == "silent":
        return None
    if mode == "future":
        # well formed, but answering a sample the plant has not taken: every one rejected
        return hc.encode_command(seq, tick + 1000, tau)
    if mode == "v1":
        out = bytearray()
        hc.put_varint(out, seq)
        hc.put_varint(out, tick)
        out += struct.pack("<2d", *tau)
        return bytes(out) + struct.pack("<I", zlib.crc32(bytes([hc.TAG_COMMAND]) + bytes(out)))
    return hc.encode_command(seq, tick, tau)


hc.serve(spoiled_law, bench, frame=frame)
