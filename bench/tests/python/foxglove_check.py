"""Checks for bench/tests/foxglove.rs, from the specifications, not from hilbench's code.

  check RUN.mcap LAYOUT.json
      every channel's schema is a JSON Schema of "type": "object" that validates every
      message of the channel (jsonschema, draft 2020-12); every message path of the
      layout names a topic of the recording and a field its schema has
  client ws://ADDR OUT.json TOPIC COUNT
      a Foxglove WebSocket client (foxglove.websocket.v1: serverInfo, advertise,
      subscribe, binary message frames); prints "subscribed" once subscribed to TOPIC,
      then writes the first COUNT messages (timestamp, payload) to OUT.json, and the
      close frame that ends the connection (RFC 6455: code, reason) to OUT.json.close
  violate ws://ADDR
      three connections that break the rules and one that closes: a request over the
      server's 1 MiB, a text frame that is not UTF-8, a frame with a reserved bit set,
      and a close; prints the close code and reason of each, as the server sent them
      (JSON)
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
        # the trial's end closes the connection, with a close frame
        try:
            while True:
                await asyncio.wait_for(ws.recv(), timeout=60)
        except websockets.ConnectionClosed:
            pass
        json.dump({"code": ws.close_code, "reason": ws.close_reason}, open(out + ".close", "w"))


def raw_text_frame(payload, rsv1=False):
    """A client's text frame (FIN, opcode 1, masked: RFC 6455 section 5.2) of `payload`
    as it is, UTF-8 or not; `rsv1`: with the first reserved bit set, which no extension
    was agreed for (a protocol error, section 5.2)."""
    import os
    mask = os.urandom(4)
    first = 0x81 | (0x40 if rsv1 else 0)
    return bytes([first, 0x80 | len(payload)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def raw_close_after(url, frame):
    """Over a plain socket: the opening handshake, `frame`, then the server's frames up
    to its close frame: its code and reason (None: the connection ended without one)."""
    import base64
    import os
    import socket
    host, port = url.removeprefix("ws://").rsplit(":", 1)
    s = socket.create_connection((host, int(port)), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n").encode())
    data = b""
    while b"\r\n\r\n" not in data:
        more = s.recv(4096)
        assert more, f"the connection ended in the handshake: {data!r}"
        data += more
    assert data.startswith(b"HTTP/1.1 101"), data[:40]
    data = data.split(b"\r\n\r\n", 1)[1]
    s.sendall(frame)

    def take(n):
        nonlocal data
        while len(data) < n:
            more = s.recv(65536)
            if not more:
                raise EOFError
            data += more
        out, data = data[:n], data[n:]
        return out

    try:
        while True:
            b0, b1 = take(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", take(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", take(8))[0]
            payload = take(n)
            if b0 & 0x0F == 8:
                code = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else None
                return {"code": code, "reason": payload[2:].decode()}
    except (EOFError, OSError):
        return {"code": None, "reason": ""}
    finally:
        s.close()


async def violate(url):
    import websockets
    closes = {}

    async def connect():
        return await websockets.connect(url, subprotocols=["foxglove.websocket.v1"], max_size=None, close_timeout=5)

    async def closed_by_server(ws, send):
        try:
            await send(ws)
            while True:
                await asyncio.wait_for(ws.recv(), timeout=10)
        except websockets.ConnectionClosed:
            pass
        return {"code": ws.close_code, "reason": ws.close_reason}

    ws = await connect()
    closes["oversized"] = await closed_by_server(ws, lambda ws: ws.send("x" * (2 << 20)))
    closes["not_utf8"] = raw_close_after(url, raw_text_frame(b"\xff\xfe"))
    closes["reserved_bits"] = raw_close_after(url, raw_text_frame(b"{}", rsv1=True))
    ws = await connect()
    await ws.close()
    closes["client_close"] = {"code": ws.close_code, "reason": ws.close_reason}
    print(json.dumps(closes))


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
    elif cmd == "violate":
        asyncio.run(violate(sys.argv[2]))
    elif cmd == "compare":
        compare(sys.argv[2], sys.argv[3], sys.argv[4])
