"""Shared fixtures: a client connected to the fwav server named by FWAV_ADDR
(clients/test.sh starts one: `target/debug/fwav serve` on a free loopback
port) and helpers that build requests and check answers."""

import os

import pytest

from fwav_client import FwavClient, vec3
from fwav_client.v1 import common_pb2


def pytest_configure(config):
    if not os.environ.get("FWAV_ADDR"):
        raise pytest.UsageError(
            "FWAV_ADDR is not set: run clients/test.sh, or start `fwav serve` and "
            "export FWAV_ADDR=127.0.0.1:PORT"
        )


@pytest.fixture(scope="session")
def client():
    with FwavClient.connect(os.environ["FWAV_ADDR"], timeout_s=120.0) as c:
        yield c


@pytest.fixture(scope="session")
def info(client):
    return client.server_info()


def hover_trajectory(duration_s=2.0, z=1.0):
    """A trajectory that holds (0, 0, z) m for duration_s seconds."""
    return common_pb2.Trajectory(
        segments=[common_pb2.PolynomialSegment(duration_s=duration_s, x=[0.0], y=[0.0], z=[z])]
    )


def poly_eval(coeffs, t):
    """Value of sum c_k t^k (ascending powers), evaluated independently of the server."""
    return sum(c * t**k for k, c in enumerate(coeffs))


def position_at(traj, t):
    """Position (m) of a piecewise-polynomial trajectory at global time t (s)."""
    for seg in traj.segments:
        if t <= seg.duration_s or seg is traj.segments[-1]:
            tl = min(t, seg.duration_s)
            return (poly_eval(seg.x, tl), poly_eval(seg.y, tl), poly_eval(seg.z, tl))
        t -= seg.duration_s
    raise ValueError("empty trajectory")


__all__ = ["hover_trajectory", "poly_eval", "position_at", "vec3"]
