"""A test client of the Foxglove WebSocket protocol (``foxglove.sdk.v1``), on ``websockets``:
server info, channel and service advertisements, subscriptions, message data decoded by the
schema each channel advertises (protobuf descriptor sets, JSON schemas), service calls."""

from __future__ import annotations

import asyncio
import base64
import json
import struct

import jsonschema
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE, OP_SERVICE_REQUEST, OP_SERVICE_RESPONSE = 1, 2, 3  # binary opcodes (each way)


class Client:
    def __init__(self, ws):
        self.ws = ws
        self.info: dict = {}
        self.channels: dict[int, dict] = {}  # id -> advertised channel
        self.services: dict[str, dict] = {}  # name -> advertised service
        self.subs: dict[int, int] = {}  # subscription id -> channel id
        self.decoders: dict[int, object] = {}
        self.messages: list[tuple[str, int, object]] = []  # (topic, log time ns, decoded)
        self.replies: dict[int, bytes] = {}
        self.failures: dict[int, str] = {}
        self.text: list[dict] = []
        self._call = 0

    @classmethod
    async def connect(cls, port: int) -> Client:
        # close_timeout: the server may not answer a close handshake while it streams
        ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                      max_size=2**26, close_timeout=0.5)
        assert ws.subprotocol == SUBPROTOCOL
        c = cls(ws)
        await c.pump(until=lambda: c.info and c.channels and c.services, timeout=5.0)
        return c

    def topic(self, name: str) -> dict:
        return next(ch for ch in self.channels.values() if ch["topic"] == name)

    async def subscribe(self, *topics: str) -> None:
        subs = []
        for t in topics:
            ch = self.topic(t)
            sid = len(self.subs) + 1
            self.subs[sid] = ch["id"]
            subs.append({"id": sid, "channelId": ch["id"]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def call(self, service: str, payload: bytes, timeout: float = 5.0) -> dict:
        """A service call; the decoded JSON reply (or {"failure": message})."""
        svc = self.services[service]
        self._call += 1
        cid, enc = self._call, b"json"
        await self.ws.send(struct.pack("<BIII", OP_SERVICE_REQUEST, svc["id"], cid, len(enc))
                           + enc + payload)
        await self.pump(until=lambda: cid in self.replies or cid in self.failures,
                        timeout=timeout)
        if cid in self.failures:
            return {"failure": self.failures[cid]}
        return json.loads(self.replies[cid])

    async def pump(self, until=None, timeout: float = 1.0) -> None:
        """Read and decode until ``until()`` holds or ``timeout`` (s) passes."""
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while not (until and until()):
            left = end - loop.time()
            if left <= 0:
                if until:
                    raise TimeoutError("the server did not send what was awaited")
                return
            try:
                raw = await asyncio.wait_for(self.ws.recv(), left)
            except TimeoutError:
                continue
            self._take(raw)

    def _take(self, raw) -> None:
        if isinstance(raw, str):
            m = json.loads(raw)
            self.text.append(m)
            op = m.get("op")
            if op == "serverInfo":
                self.info = m
            elif op == "advertise":
                for ch in m["channels"]:
                    self.channels[ch["id"]] = ch
                    self.decoders[ch["id"]] = _decoder(ch)
            elif op == "advertiseServices":
                for s in m["services"]:
                    self.services[s["name"]] = s
            elif op == "serviceCallFailure":
                self.failures[m["callId"]] = m["message"]
            return
        op = raw[0]
        if op == OP_MESSAGE:
            sid, t_ns = struct.unpack_from("<IQ", raw, 1)
            ch = self.channels[self.subs[sid]]
            self.messages.append((ch["topic"], t_ns, self.decoders[ch["id"]](raw[13:])))
        elif op == OP_SERVICE_RESPONSE:
            _sid, cid, n = struct.unpack_from("<III", raw, 1)
            self.replies[cid] = raw[13 + n:]

    def of(self, topic: str) -> list:
        return [m for t, _, m in self.messages if t == topic]

    async def close(self) -> None:
        if self.subs:
            await self.ws.send(json.dumps({"op": "unsubscribe",
                                           "subscriptionIds": list(self.subs)}))
        await self.ws.close()

    def abort(self) -> None:
        """Drop the TCP connection without a closing handshake."""
        self.ws.transport.abort()


def _decoder(ch: dict):
    """A function bytes -> decoded message, by the channel's advertised schema."""
    if ch["encoding"] == "protobuf":
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))
        return lambda b: MessageToDict(cls.FromString(b), preserving_proto_field_name=True)
    assert ch["encoding"] == "json", ch
    schema = json.loads(ch["schema"]) if ch.get("schema") else None

    def dec(b):
        msg = json.loads(b)
        if schema:
            jsonschema.validate(msg, schema)
        return msg
    return dec
