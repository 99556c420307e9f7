"""``simrt bench hil``: the bridges' latency and throughput, and the loop with them running.

- CAN round trip in steps: a stand-in loop publishes a step counter in axle 1's speed every
  step (2 kHz); an echo ECU on the bus answers each new speed with a vent command on
  axle 1 (odd speeds) or none (even); the steps between the output that carried a value
  and the input step that saw its answer are the bridge path's latency (TX period, bus,
  ECU, RX cycle), what a WSP loop pays on top of the ECU's own reaction.
- CAN frames/s: valid WSP_Valves frames (counter, CRC) sent as fast as the bus takes them.
- zenoh command round trip: ``status`` queries to a bridge, ms.
- The loop's lateness without and with the bridges (CAN bridge, reference ECU, zenoh): the
  same rig run twice in one call.
- The loop's lateness without and with the Foxglove live view serving one client that
  subscribes to every channel (the same rig, run twice in one call); the messages per second
  that client received per channel; the CPU share of the server (its reader thread, and the
  supervisor process that hosts the server, against the run without it).
"""

from __future__ import annotations

import asyncio
import json
import resource
import socket
import struct
import tempfile
import threading
import time
from pathlib import Path

import can
import numpy as np
import websockets

from hil_bridge.can.bridge import CanBridge
from hil_bridge.can.codec import Codec
from hil_bridge.can.remote import start_server
from hil_bridge.zenoh.bridge import ZenohBridge
from hil_bridge.zenoh.client import Client
from hil_bridge.zenoh.config import local_config
from simrt.config import ROOT
from simrt.runtime import shm
from simrt.runtime.io import IO_OUT, N_LOCK, IoPort
from simrt.runtime.supervisor import Supervisor, load_rig


def _port():
    rig = ["traction_nm", "brake_pa"]
    io = np.zeros(IoPort.size(4, rig))
    lock = np.zeros(N_LOCK, np.int64)
    return IoPort(io, lock, 4, rig)


def _publish(port, values: dict):
    o = 2 * port.n_in
    buf = np.array([values.get(n, 0.0) for n in port.outputs])
    shm.seq_write(port.lock, IO_OUT, port.io[o:o + port.n_out], buf)


def _echo(url, stop):
    """An ECU that answers each new AxleSpeed1 (km/h) with vent (odd) or none (even)."""
    bus = can.Bus(interface="remote", channel=url)
    codec = Codec()
    last = None
    try:
        while not stop.is_set():
            msg = bus.recv(0.05)
            if msg is None:
                continue
            dec = codec.decode(msg, time.monotonic())
            if dec is None or dec.name != "SIM_AxleSpeeds12":
                continue
            v = round(dec.values["AxleSpeed1"] * 100)
            if v != last:
                last = v
                bus.send(codec.encode("WSP_Valves", {"Valve1": 2 if v % 2 else 0, "Valve2": 0,
                                                     "Valve3": 0, "Valve4": 0}))
    finally:
        bus.shutdown()


def can_latency(seconds: float = 5.0) -> dict:
    port = _port()
    server = start_server("bench", 0)
    stop = threading.Event()
    echo = threading.Thread(target=_echo, args=(server.url, stop), daemon=True)
    echo.start()
    bridge = CanBridge(port, server.bus_config(), axles=4)
    th = threading.Thread(target=bridge.run, args=(stop,), daemon=True)
    th.start()
    lat, sent = [], {}
    period = 5e-4
    t0 = time.monotonic()
    step, value, last_wsp = 0, 0, 0.0
    try:
        while time.monotonic() - t0 < seconds:
            step += 1
            if step % 100 == 0:  # a new value every 50 ms (the answer must arrive first)
                value += 1
                sent[value % 2] = step
            _publish(port, {"step": step, "axle0.speed": value / 3.6 / 100.0, "v": 30.0})
            wsp = port.read_inputs()["axle0.wsp"]
            if wsp != last_wsp:
                lat.append(step - sent[1 if wsp == 2 else 0])
                last_wsp = wsp
            time.sleep(max(0.0, t0 + step * period - time.monotonic()))
    finally:
        stop.set()
        th.join(5)
        echo.join(5)
        stats = bridge.stats()
        bridge.close()
        server.stop()
    lat = np.array(lat[1:] or [np.nan])
    return {"steps_median": float(np.median(lat)), "steps_p99": float(np.percentile(lat, 99)),
            "ms_median": float(np.median(lat)) * period * 1e3, "samples": int(lat.size),
            "bridge_tx_period_ms": 10.0, "bridge_rx_ok": stats["rx_ok"]}


def can_throughput(seconds: float = 3.0) -> dict:
    port = _port()
    server = start_server("flood", 0)
    stop = threading.Event()
    bridge = CanBridge(port, server.bus_config(), axles=4, startup_grace_s=60)
    th = threading.Thread(target=bridge.run, args=(stop,), daemon=True)
    th.start()
    bus = can.Bus(interface="remote", channel=server.url)
    codec = Codec()
    n = 0
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < seconds:
            bus.send(codec.encode("WSP_Valves", {"Valve1": 0, "Valve2": 0, "Valve3": 0,
                                                 "Valve4": 0}))
            n += 1
        time.sleep(0.5)
    finally:
        stop.set()
        th.join(5)
        stats = bridge.stats()
        bridge.close()
        bus.shutdown()
        server.stop()
    return {"sent_per_s": round(n / seconds), "received_ok_per_s": round(stats["rx_ok"] / seconds),
            "rejected": {k: v for k, v in stats["rx_rejected"].items() if v},
            "note": "python-can-remote on loopback: the bus, not the bridge, may be the limit"}


def zenoh_round_trip(n: int = 200) -> dict:
    class _H:
        def start(self):
            return True, "ok"

        def stop(self):
            return True, "ok"

        def status(self):
            return {"state": "running"}

        def scenario(self, name):
            return False, "no"

        def set_adhesion(self, mu, a, b):
            return False, "no"

    zport = _free_port()
    br = ZenohBridge(local_config(zport), "bench", None, _H())
    br.start()
    ms = []
    try:
        cl = None
        for _ in range(50):
            try:
                cl = Client(zport)
                break
            except Exception:
                time.sleep(0.1)
        for _ in range(n):
            t = time.perf_counter()
            cl.ctl("status", {}, rig="bench")
            ms.append((time.perf_counter() - t) * 1e3)
        cl.close()
    finally:
        br.close()
    a = np.array(ms[5:])
    return {"median_ms": round(float(np.median(a)), 3),
            "p99_ms": round(float(np.percentile(a, 99)), 3), "n": n}


def loop_with_bridges(seconds: float = 10.0) -> dict:
    """The same rig (Manchester wagon, table contact, two-core, 2 kHz) without and with the
    CAN bridge, the reference ECU and the zenoh bridge."""
    out = {}
    zport = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        for name, on in (("without", False), ("with", True)):
            sup = Supervisor(embedded_rig(seconds, tmp, can={"enabled": on}, ecu={"wsp": on},
                                          zenoh={"enabled": on, "listen_port": zport},
                                          foxglove={"enabled": False}),
                             env={}, out=Path(tmp))
            sup.run()
            out[name] = _rt_figures(sup)
    return out


def embedded_rig(seconds: float, out_dir, **sections):
    """The embedded rig config running ``seconds`` s (no stop-below rule), recording into
    out_dir; ``sections``: per config section (``can``, ``foxglove``, ...) its changed keys."""
    base = load_rig(ROOT / "config" / "rigs" / "embedded.toml")
    update = {"run": base.run.model_copy(update={"duration_s": seconds,
                                                 "stop_below_m_s": None}),
              "record": base.record.model_copy(update={"dir": str(out_dir)})}
    update.update({k: getattr(base, k).model_copy(update=v) for k, v in sections.items()})
    return base.model_copy(update=update)


def _rt_figures(sup) -> dict:
    rt = sup.summary["rt"]
    return {k: rt.get(k) for k in ("lateness_us", "compute_us", "overruns", "steps")}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _subscriber(port: int, counts: dict, stop: threading.Event) -> None:
    """A Foxglove client (foxglove.sdk.v1) subscribed to every channel, counting per topic
    messages, bytes, first and last arrival (monotonic s) until ``stop`` or the server goes."""
    async def go():
        for _ in range(600):
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{port}", max_size=2**26,
                                              subprotocols=["foxglove.sdk.v1"],
                                              close_timeout=0.5)
                break
            except OSError:
                await asyncio.sleep(0.05)
        else:
            return
        topics = {}
        try:
            while not stop.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), 0.2)
                except TimeoutError:
                    continue
                if isinstance(raw, str):
                    m = json.loads(raw)
                    if m.get("op") == "advertise":
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in m["channels"]]
                        topics.update({c["id"]: c["topic"] for c in m["channels"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif raw[0] == 1:
                    t = topics[struct.unpack_from("<I", raw, 1)[0]]
                    now = time.monotonic()
                    n, b, first, _ = counts.get(t, (0, 0, now, now))
                    counts[t] = (n + 1, b + len(raw), first, now)
        except websockets.ConnectionClosed:
            pass
        finally:
            await ws.close()
    asyncio.run(go())


def loop_with_live(seconds: float = 10.0, pairs: int = 2) -> dict:
    """The embedded rig (Manchester wagon, table contact, 2 kHz; CAN off) without and with
    the Foxglove live view and one client subscribed to everything, ``pairs`` times
    alternately (a shared host's lateness varies from run to run more than the view moves
    it): each run's figures, and the ratios of the medians over the pairs."""
    runs = [_live_pair(seconds) for _ in range(pairs)]
    out = {"runs": runs}
    for q in ("p50", "p99"):
        med = {}
        for name in ("without", "with"):
            vals = [(r[name]["lateness_us"] or {}).get(q) for r in runs]
            vals = [v for v in vals if v]
            med[name] = float(np.median(vals)) if vals else None
        out[f"lateness_{q}_us_median"] = med
        out[f"lateness_{q}_ratio"] = (round(med["with"] / med["without"], 2)
                                      if med["with"] and med["without"] else None)
    last = runs[-1]["with"]
    out["received_per_s"] = last.get("received_per_s")
    out["received_kb_per_s"] = last.get("received_kb_per_s")
    out["server_cpu_share"] = round(float(np.median([r["server_cpu_share"] for r in runs])), 3)
    out["server_reader_cpu_share"] = round(float(np.median(
        [r["with"]["server_reader_cpu_share"] for r in runs])), 3)
    return out


def _live_pair(seconds: float) -> dict:
    """One run without and one with the live view (see ``loop_with_live``)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, on in (("without", False), ("with", True)):
            port = _free_port()
            cfg = embedded_rig(seconds, tmp, can={"enabled": False}, ecu={"wsp": False},
                               foxglove={"enabled": on, "port": port})
            counts: dict = {}
            stop = threading.Event()
            client = threading.Thread(target=_subscriber, args=(port, counts, stop),
                                      daemon=True)
            if on:
                client.start()
            sup = Supervisor(cfg, env={}, out=Path(tmp))
            r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            sup.run()
            r1, wall = resource.getrusage(resource.RUSAGE_SELF), time.monotonic() - t0
            stop.set()
            if on:
                client.join(5)
            res = {**_rt_figures(sup),
                   "supervisor_cpu_share": round((r1.ru_utime + r1.ru_stime - r0.ru_utime
                                                  - r0.ru_stime) / wall, 3)}
            if on:
                fox = sup.summary.get("foxglove", {})
                res["server_reader_cpu_share"] = round(fox.get("reader_cpu_s", 0.0) / wall, 3)
                span = {t: max(c[3] - c[2], 1e-9) for t, c in counts.items()}
                res["received_per_s"] = {t: round((c[0] - 1) / span[t], 1)
                                         for t, c in sorted(counts.items()) if c[0] > 1}
                res["received_kb_per_s"] = {t: round(c[1] / span[t] / 1e3, 1)
                                            for t, c in sorted(counts.items()) if c[0] > 1}
                res["published"] = fox.get("published")
            out[name] = res
    out["server_cpu_share"] = round(out["with"]["supervisor_cpu_share"]
                                    - out["without"]["supervisor_cpu_share"], 3)
    return out


def hil(quick: bool = False) -> dict:
    sec = 3.0 if quick else 10.0
    res = {"can_round_trip": can_latency(2.0 if quick else 5.0),
           "can_throughput": can_throughput(1.0 if quick else 3.0),
           "zenoh_command": zenoh_round_trip(50 if quick else 200),
           "loop_lateness": loop_with_bridges(sec),
           "live_view": loop_with_live(sec, 1 if quick else 3)}
    w, wo = res["loop_lateness"]["with"], res["loop_lateness"]["without"]
    res["goal"] = "the loop's lateness percentiles unchanged (within noise) with the bridges"
    res["lateness_p50_ratio"] = (round(w["lateness_us"]["p50"] / wo["lateness_us"]["p50"], 2)
                                 if w["lateness_us"] and wo["lateness_us"] else None)
    res["lateness_p99_ratio"] = (round(w["lateness_us"]["p99"] / wo["lateness_us"]["p99"], 2)
                                 if w["lateness_us"] and wo["lateness_us"] else None)
    return res
