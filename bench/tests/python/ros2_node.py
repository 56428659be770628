"""A ROS 2 node of rmw_zenoh's wire, for bench/tests/ros2.rs: the paper's PD+
(examples/python/pd_plus.py) as a controller that knows nothing of hilbench's protocol.

It is written from rmw_zenoh's design document (ros2/rmw_zenoh, docs/design.md) with
Zenoh for Python (eclipse-zenoh) and rosbags (CDR and the RIHS01 type hashes of ROS 2
Jazzy), as a ROS 2 node would see the bench:

  ros2_node.py ENDPOINT [--float64]    runs until its stdin ends (a test started it)
  ros2_node.py [--float64]             ENDPOINT from HILBENCH_ROS2_ENDPOINT (the bridge
                                       started it: `run --ros2 --controller-cmd`); runs
                                       until SIGTERM
  --states-topic T, --commands-topic T other topics than /joint_states and the command
                                       topic's default
  --domain N                           the ROS 2 domain (default ROS_DOMAIN_ID, else 0)
  --efforts FILE                       one line per JointState received, as it comes:
                                       its stamp (ns) and its efforts (Python's repr)

- joins the Zenoh router at ENDPOINT as a peer (rmw_zenoh's session mode), declares its
  subscription of /joint_states, its publisher of the command topic, then their
  liveliness tokens (@ros2_lv/...), as rmw_zenoh does;
- answers each sensor_msgs/msg/JointState on /joint_states with the PD+ efforts: as a
  JointState on /joint_commands stamped with the sample's stamp (ros2_control's
  topic-based interface), or with --float64 as a std_msgs/msg/Float64MultiArray on
  /effort_controller/commands (JointGroupEffortController's);
- each published sample carries rmw_zenoh's attachment (sequence i64, timestamp i64,
  16, GID).

The type hashes are computed by rosbags, not copied from the bench. Faulty nodes for the
tests (ROS2_NODE_FAULT): `names` (other joint names), `nan` (NaN efforts), `lie` (a CDR
sequence length past the message), `stamp` (the stamp of a tick never sent), `hash` (a
type hash of another distribution), `twice` (each answer sent twice). Prints `ready` once declared, then one line at the
end: the samples it answered.
"""

import math
import os
import signal
import struct
import sys
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "clients", "python"))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "examples", "python"))
import hilbench_client as hc  # noqa: E402
import pd_plus  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"
MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"


def dds_name(typename):
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def data_key(domain, topic, typename, hash_override=None):
    return f"{domain}/{topic.strip('/')}/{dds_name(typename)}/{hash_override or TS.hash_rihs01(typename)}"


def token(domain, zid, eid, kind, node, topic=None, typename=None):
    base = f"@ros2_lv/{domain}/{zid}/0/{eid}/{kind}/%/%/{node}"
    if topic is None:
        return base
    return f"{base}/{topic.replace('/', '%')}/{dds_name(typename)}/{TS.hash_rihs01(typename)}/::,10:,:,:,,"


def option(name):
    if name in sys.argv:
        i = sys.argv.index(name)
        del sys.argv[i]
        return sys.argv.pop(i)
    return None


def main():
    states_topic = option("--states-topic") or "/joint_states"
    commands_topic = option("--commands-topic")
    efforts_file = option("--efforts")
    domain_flag = option("--domain")
    # one line a JointState as it comes (flushed: the file is whole however the node ends)
    efforts = open(efforts_file, "w", buffering=1) if efforts_file else None
    positional = [a for a in sys.argv[1:] if not a.startswith("--")]
    endpoint = positional[0] if positional else os.environ["HILBENCH_ROS2_ENDPOINT"]
    float64 = "--float64" in sys.argv
    fault = os.environ.get("ROS2_NODE_FAULT", "")
    domain = int(domain_flag or os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    os.environ.setdefault("HILBENCH_BENCH_ID", "ros2-node")
    os.environ.setdefault("HILBENCH_CONNECT", endpoint)
    bench = hc.Bench.from_env()
    law, state = pd_plus.make_law(bench), {}
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    zid = str(session.info.zid())
    gid = os.urandom(16)
    seq = [0]
    answered = [0]
    if float64:
        topic, typename = commands_topic or "/effort_controller/commands", MULTI_ARRAY
    else:
        topic, typename = commands_topic or "/joint_commands", JOINT_STATE
    hash_override = "RIHS01_" + "0" * 64 if fault == "hash" else None
    pub = session.declare_publisher(data_key(domain, topic, typename, hash_override))
    # rosbags builds its CDR codecs on first use (about 0.1 s): once before the trial
    np = __import__("numpy")
    Header, Time = TS.types["std_msgs/msg/Header"], TS.types["builtin_interfaces/msg/Time"]
    empty = np.array([], dtype=np.float64)
    warm = TS.types[JOINT_STATE](header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""), name=[],
                                 position=empty, velocity=empty, effort=empty)
    TS.deserialize_cdr(TS.serialize_cdr(warm, JOINT_STATE), JOINT_STATE)
    Layout = TS.types["std_msgs/msg/MultiArrayLayout"]
    TS.serialize_cdr(TS.types[MULTI_ARRAY](layout=Layout(dim=[], data_offset=0), data=empty), MULTI_ARRAY)

    def publish(payload):
        seq[0] += 1
        att = struct.pack("<qqB", seq[0], time.time_ns(), 16) + gid
        pub.put(bytes(payload), attachment=att)

    def on_sample(sample):
        msg = TS.deserialize_cdr(bytes(sample.payload.to_bytes()), JOINT_STATE)
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if efforts:
            efforts.write(f"{t_ns} {' '.join(repr(float(e)) for e in msg.effort)}\n")
        tick = round(t_ns / round(bench.tick_s * 1e9))
        # the encoder's counts from the angles the bench sent (counts x 2 pi / N, exactly)
        counts = tuple(round(q * bench.counts_per_rev[i] / math.tau) for i, q in enumerate(msg.position))
        a = law(hc.Sample(seq=0, tick=tick, counts=counts), state)
        tau = list(a.tau_nm)
        if fault == "nan":
            tau = [float("nan")] * len(tau)
        if float64:
            Layout = TS.types["std_msgs/msg/MultiArrayLayout"]
            out = TS.types[MULTI_ARRAY](layout=Layout(dim=[], data_offset=0), data=__import__("numpy").array(tau))
            payload = TS.serialize_cdr(out, MULTI_ARRAY)
        else:
            stamp = msg.header.stamp
            if fault == "stamp":
                Time = TS.types["builtin_interfaces/msg/Time"]
                stamp = Time(sec=stamp.sec + 1000, nanosec=stamp.nanosec)
            names = [f"other_{n}" for n in msg.name] if fault == "names" else list(msg.name)
            Header = TS.types["std_msgs/msg/Header"]
            np = __import__("numpy")
            out = TS.types[JOINT_STATE](
                header=Header(stamp=stamp, frame_id=""),
                name=names,
                position=np.array([], dtype=np.float64),
                velocity=np.array([], dtype=np.float64),
                effort=np.array(tau, dtype=np.float64),
            )
            payload = bytearray(TS.serialize_cdr(out, JOINT_STATE))
            if fault == "lie":
                # the name sequence's count (after sec, nanosec and frame_id "") says 2^30
                payload[20:24] = struct.pack("<I", 1 << 30)
        publish(payload)
        if fault == "twice":
            publish(payload)
        answered[0] += 1

    sub = session.declare_subscriber(data_key(domain, states_topic, JOINT_STATE), on_sample)
    tokens = [
        session.liveliness().declare_token(token(domain, zid, 0, "NN", "ros2_pd_plus")),
        session.liveliness().declare_token(token(domain, zid, 1, "MS", "ros2_pd_plus", states_topic, JOINT_STATE)),
        session.liveliness().declare_token(token(domain, zid, 2, "MP", "ros2_pd_plus", topic, typename)),
    ]
    print("ready", flush=True)
    if positional:
        # until the test ends it (stdin closed)
        sys.stdin.read()
    else:
        # until the bridge ends it
        def stop(*_):
            raise KeyboardInterrupt

        signal.signal(signal.SIGTERM, stop)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        print(f"ros2_node: answered {answered[0]}", file=sys.stderr, flush=True)
    print(f"answered {answered[0]}", flush=True)
    del tokens, sub
    session.close()


if __name__ == "__main__":
    main()
