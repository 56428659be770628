"""Checks for bench/tests/foxglove.rs, from the specifications, not from hilbench's code.

  check RUN.mcap LAYOUT.json
      every channel's schema is a JSON Schema of "type": "object" that validates every
      message of the channel (jsonschema, draft 2020-12); every message path of the
      layout names a topic of the recording and a field its schema has
  client ws://ADDR OUT.json TOPIC COUNT
      a Foxglove WebSocket client (foxglove.websocket.v1: serverInfo, advertise,
      subscribe, binary message frames); prints "subscribed" once subscribed to TOPIC,
      then writes the first COUNT messages (timestamp, payload) to OUT.json
  compare OUT.json RUN.mcap TOPIC
      the messages received live equal the recording's, message for message
"""

import asyncio
import json
import re
import struct
import sys


def mcap_messages(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            yield schema, channel, message


def resolve(schema, root):
    while "$ref" in schema:
        ref = schema["$ref"]
        assert ref.startswith("#/"), ref
        node = root
        for part in ref[2:].split("/"):
            node = node[part]
        schema = node
    return schema


def path_exists(schema, root, parts):
    """parts: field names and [index] for arrays."""
    s = resolve(schema, root)
    for p in parts:
        s = resolve(s, root)
        if p.startswith("["):
            if s.get("type") != "array":
                return False
            items = s.get("items")
            if isinstance(items, list):
                return False
            s = items or {}
            if resolve(s, root).get("type") == "array":
                return False  # a nested array: not addressable by the plot panel
        else:
            props = s.get("properties", {})
            if p not in props:
                return False
            s = props[p]
    return True


def check(mcap_path, layout_path):
    import jsonschema
    from mcap.reader import make_reader
    schemas, counts = {}, {}
    with open(mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema", (channel.topic, schema.encoding)
        assert channel.message_encoding == "json", (channel.topic, channel.message_encoding)
        s = json.loads(schema.data)
        assert s.get("type") == "object", f"{channel.topic}: schema is not of type object"
        jsonschema.Draft202012Validator.check_schema(s)
        schemas[channel.topic] = (s, jsonschema.Draft202012Validator(s))
    for schema, channel, message in mcap_messages(mcap_path):
        jsonschema_errors = list(schemas[channel.topic][1].iter_errors(json.loads(message.data)))
        assert not jsonschema_errors, f"{channel.topic}: {jsonschema_errors[0].message}"
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    layout = json.load(open(layout_path))
    paths = []
    for panel in layout["configById"].values():
        paths += [p["value"] for p in panel.get("paths", [])]
        if "topicPath" in panel:
            paths.append(panel["topicPath"])
    assert paths, "the layout addresses no message path"
    for path in paths:
        m = re.match(r"^(/[A-Za-z0-9_/]+?)((?:\.[A-Za-z0-9_]+|\[\d+\])*)$", path)
        assert m, f"not a message path: {path}"
        topic, rest = m.group(1), m.group(2)
        assert topic in schemas, f"{path}: topic {topic} not in the recording ({sorted(schemas)})"
        parts = re.findall(r"\.([A-Za-z0-9_]+)|(\[\d+\])", rest)
        parts = [a or b for a, b in parts]
        s = schemas[topic][0]
        assert path_exists(s, s, parts), f"{path}: no such field in the schema of {topic}"
    print(json.dumps({"messages": counts, "paths": len(paths)}))


async def client(url, out, topic, count):
    import websockets
    for _ in range(100):  # the server may not listen yet
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.websocket.v1"], max_size=None)
            break
        except OSError:
            await asyncio.sleep(0.1)
    else:
        raise SystemExit(f"nothing listens at {url}")
    async with ws:
        assert ws.subprotocol == "foxglove.websocket.v1", ws.subprotocol
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo", info
        channels = {}
        while topic not in channels:
            msg = json.loads(await ws.recv())
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 42, "channelId": channels[topic]["id"]}]}))
        print("subscribed", flush=True)
        got = []
        while len(got) < count:
            frame = await asyncio.wait_for(ws.recv(), timeout=60)
            if isinstance(frame, str):
                continue
            assert frame[0] == 1, frame[0]
            sub, t = struct.unpack_from("<IQ", frame, 1)
            assert sub == 42, sub
            got.append([t, frame[13:].decode()])
        json.dump(got, open(out, "w"))


def compare(out, mcap_path, topic):
    live = json.load(open(out))
    recorded = [[m.log_time, m.data.decode()] for _, c, m in mcap_messages(mcap_path) if c.topic == topic]
    assert len(live) == len(recorded), f"{len(live)} live, {len(recorded)} recorded"
    for a, b in zip(live, recorded):
        assert a == b, f"live {a} != recorded {b}"
    print(json.dumps({"equal": len(live)}))


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "check":
        check(sys.argv[2], sys.argv[3])
    elif cmd == "client":
        asyncio.run(client(sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])))
    elif cmd == "compare":
        compare(sys.argv[2], sys.argv[3], sys.argv[4])
