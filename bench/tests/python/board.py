"""A board without Zenoh for bench/tests/external.rs: the paper's PD+ (examples/python)
answering the frames `hilbench bridge` sends it.

  board.py udp PORT SCENARIO      one frame per datagram on 127.0.0.1:PORT (0: any; prints it)
  board.py serial SCENARIO        a pseudo-terminal; prints its path, then serves
                                  COBS-framed frames (each ended by a 0 byte)

For each sample frame it sends back the command frame, then the trace frame (none
with HILBENCH_BOARD_NO_TRACE=1: the trace is optional). Faulty boards:
HILBENCH_BOARD_SILENT=1 answers nothing and prints the tick of each sample it gets
(one line each, after the port); HILBENCH_BOARD_NAN_AT=K sends NaN torques from tick K."""

import os
import pty
import select
import socket
import sys
import tty

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "clients", "python"))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "examples", "python"))
import hilbench_client as hc  # noqa: E402
import pd_plus  # noqa: E402


def board_for(scenario_path):
    os.environ.setdefault("HILBENCH_BENCH_ID", "board")
    os.environ.setdefault("HILBENCH_CONNECT", "tcp/127.0.0.1:1")
    os.environ["HILBENCH_SCENARIO"] = scenario_path
    bench = hc.Bench.from_env()
    law, state, seq = pd_plus.make_law(bench), {}, [0]

    nan_at = int(os.environ.get("HILBENCH_BOARD_NAN_AT", "-1"))

    def answer(frame):
        s = hc.decode_sample(frame)
        if os.environ.get("HILBENCH_BOARD_SILENT") == "1":
            print(s.tick, flush=True)
            return []
        a = law(s, state)
        tau = [float("nan")] * 2 if 0 <= nan_at <= s.tick else a.tau_nm
        cmd = hc.encode_command(seq[0], s.tick, tau)
        seq[0] += 1
        if os.environ.get("HILBENCH_BOARD_NO_TRACE") == "1":
            return [cmd]
        trace = hc.encode_trace(hc.Trace(s.tick, a.dq_measured_rad_s, a.qd_dot_rad_s, a.error_rad_s, a.z_rad, a.tau_nm))
        return [cmd, trace]

    return answer


def cobs_encode(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block = bytearray()
    out.append(len(block) + 1)
    out += block
    out.append(0)
    return bytes(out)


def cobs_decode(packet):
    out, i = bytearray(), 0
    while i < len(packet):
        code = packet[i]
        if code == 0 or i + code > len(packet):
            raise ValueError("bad COBS")
        out += packet[i + 1:i + code]
        i += code
        if code < 255 and i < len(packet):
            out.append(0)
    return bytes(out)


def serve_udp(port, scenario):
    answer = board_for(scenario)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", int(port)))
    # port 0: the system gives one; say which
    print(sock.getsockname()[1], flush=True)
    sock.settimeout(60)
    while True:
        try:
            frame, peer = sock.recvfrom(1024)
        except socket.timeout:
            return
        for reply in answer(frame):
            sock.sendto(reply, peer)


def serve_serial(scenario):
    answer = board_for(scenario)
    master, slave = pty.openpty()
    tty.setraw(slave)
    print(os.ttyname(slave), flush=True)
    pending = bytearray()
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            return
        try:
            chunk = os.read(master, 4096)
        except OSError:
            return  # the bridge closed its side
        if not chunk:
            return
        pending += chunk
        while 0 in pending:
            end = pending.index(0)
            packet, pending = bytes(pending[:end]), pending[end + 1:]
            for reply in answer(cobs_decode(packet)):
                os.write(master, cobs_encode(reply))


if __name__ == "__main__":
    if sys.argv[1] == "udp":
        serve_udp(sys.argv[2], sys.argv[3])
    else:
        serve_serial(sys.argv[2])
