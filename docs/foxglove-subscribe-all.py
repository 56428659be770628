import asyncio, json, sys, websockets
async def main(url):
    for _ in range(100):
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.websocket.v1"], max_size=None); break
        except OSError: await asyncio.sleep(0.1)
    n = 0
    async with ws:
        await ws.recv()
        adv = json.loads(await ws.recv())
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]} for c in adv["channels"]]}))
        try:
            while True:
                m = await asyncio.wait_for(ws.recv(), timeout=15); n += 1
        except Exception: pass
    print(n)
asyncio.run(main(sys.argv[1]))
