"""Reads a `run --ros2` recording's /joint_states as ROS 2 tools do: the MCAP reader of
the `mcap` package, each message decoded by rosbags' CDR deserialiser for ROS 2 Jazzy's
sensor_msgs/msg/JointState (not the bench's decoder).

usage: ros2_mcap_check.py RUN.mcap

Prints one JSON object: the channel's schema name and encodings, the messages decoded, the
first and last stamps (ns), the joint names, and the last message's position count."""

import json
import sys

from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_JAZZY)
out = {"count": 0}
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages(topics=["/joint_states"]):
        m = ts.deserialize_cdr(message.data, schema.name)
        stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if out["count"] == 0:
            out.update(schema=schema.name, schema_encoding=schema.encoding,
                       message_encoding=channel.message_encoding, first_ns=stamp, names=list(m.name))
        out.update(count=out["count"] + 1, last_ns=stamp, positions=len(m.position),
                   log_time_matches=out.get("log_time_matches", True) and message.log_time == stamp)
print(json.dumps(out))
