"""Fixtures: free loopback ports, a fake daemon handler, a fake IoPort, a running bridge."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from hil_bridge.zenoh import Client, ZenohBridge, local_config
from simrt.runtime import io as sio
from simrt.runtime import shm

RIG = "testrig"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeHandler:
    def __init__(self):
        self.state = "stopped"
        self.calls: list[tuple] = []

    def start(self):
        self.calls.append(("start",))
        if self.state == "running":
            return False, "already running"
        self.state = "running"
        return True, "started"

    def stop(self):
        self.calls.append(("stop",))
        self.state = "stopped"
        return True, "stopped"

    def status(self):
        return {"state": self.state, "scenario": "mbench", "step": 42}

    def scenario(self, name):
        self.calls.append(("scenario", name))
        return True, f"scenario {name}"

    def set_adhesion(self, mu, from_m, to_m):
        self.calls.append(("set_adhesion", mu, from_m, to_m))
        return True, {"mu": mu, "from_m": from_m, "to_m": to_m}

    def rt_stats(self):
        return {"overruns": 0, "max_ns": 812345, "hist": [1, 2, 3]}


class FakeLoop:
    """An IoPort on plain arrays, with the loop's side: publish outputs by name."""

    def __init__(self, n_axles: int = 4, rig=("traction_zero",)):
        rig = list(rig)
        self.io = np.zeros(sio.IoPort.size(n_axles, rig))
        self.lock = np.zeros(sio.N_LOCK, np.int64)
        self.port = sio.IoPort(self.io, self.lock, n_axles=n_axles, rig=rig)

    def publish(self, values: dict[str, float]) -> None:
        p = self.port
        o = 2 * p.n_in
        new = self.io[o:o + p.n_out].copy()
        for name, v in values.items():
            new[p.outputs.index(name)] = v
        shm.seq_write(self.lock, sio.IO_OUT, self.io[o:o + p.n_out], new)


OUTPUTS = {"time": 1.25, "step": 1250.0, "v": 22.2, "s": 27.75, "status": 0.0,
           "axle0.speed": 22.1, "axle0.omega": 48.0, "axle0.slip": 0.0045,
           "axle0.pressure": 2.5e5, "axle3.slip": -0.01,
           "wheel0.q": 62000.0, "wheel0.y": 1500.0, "wheel0.yq": 0.024,
           "wheel7.q": 61000.0}


@pytest.fixture
def handler():
    return FakeHandler()


@pytest.fixture
def loop():
    lp = FakeLoop()
    lp.publish(OUTPUTS)
    return lp


@pytest.fixture
def bridge(handler, loop):
    port = free_port()
    br = ZenohBridge(local_config(port), RIG, loop.port, handler,
                     telemetry_hz=50, setpoint_hz=100)
    br.start()
    br.listen_port = port
    try:
        yield br
    finally:
        br.close()


@pytest.fixture
def client(bridge):
    with Client(bridge.listen_port) as c:
        yield c
