"""Reads a `run --ros2` recording's /joint_states as ROS 2 tools do: the MCAP reader of
the `mcap` package, each message decoded by rosbags' CDR deserialiser for ROS 2 Jazzy's
sensor_msgs/msg/JointState (not the bench's decoder).

usage: ros2_mcap_check.py RUN.mcap [TOPIC [EFFORTS]]

Prints one JSON object: the channel's schema name and encodings, the messages decoded, the
first and last stamps (ns), the joint names, and the last message's position count. With
EFFORTS (a ROS 2 node's file of "stamp effort..." lines, ros2_node.py --efforts): how many
of its lines it checked, and whether each effort equals, bit for bit, the recording's
effort of the same stamp (the torque the plant applied)."""

import json
import sys

from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_JAZZY)
topic = sys.argv[2] if len(sys.argv) > 2 else "/joint_states"
recorded = {}
out = {"count": 0}
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages(topics=[topic]):
        m = ts.deserialize_cdr(message.data, schema.name)
        stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if out["count"] == 0:
            out.update(schema=schema.name, schema_encoding=schema.encoding,
                       message_encoding=channel.message_encoding, first_ns=stamp, names=list(m.name))
        out.update(count=out["count"] + 1, last_ns=stamp, positions=len(m.position),
                   log_time_matches=out.get("log_time_matches", True) and message.log_time == stamp)
        recorded[stamp] = [float(e) for e in m.effort]
if len(sys.argv) > 3:
    checked, equal, nonzero = 0, True, 0
    for line in open(sys.argv[3]):
        stamp, *efforts = line.split()
        live = [float(e) for e in efforts]
        checked += 1
        nonzero += any(e != 0.0 for e in live)
        equal = equal and recorded.get(int(stamp)) == live
    out.update(efforts_checked=checked, efforts_equal=equal, efforts_nonzero=nonzero)
print(json.dumps(out))
