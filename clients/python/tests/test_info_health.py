"""GetServerInfo and grpc.health.v1."""

import os

import grpc
import pytest

from fwav_client import ALL_RPCS, SERVICES, FwavRpcError
from fwav_client.v1 import common_pb2


def test_server_info_identifies_the_api(info):
    assert info.api_version == "fwav.v1"
    # server_version is the crate version: MAJOR.MINOR.PATCH
    parts = info.server_version.split(".")
    assert len(parts) == 3 and all(p.isdigit() for p in parts), info.server_version
    assert info.build.endswith(("debug", "release")), info.build


def test_server_info_lists_every_rpc_of_the_descriptors_in_order(info):
    # The server implements every RPC of fwav.v1 and lists them in
    # declaration order, as ALL_RPCS (read from the descriptors) does.
    assert tuple(info.implemented_rpcs) == ALL_RPCS


def test_default_vehicle_has_every_field_set(info):
    v = info.default_vehicle
    for f in common_pb2.VehicleParameters.DESCRIPTOR.fields:
        assert v.HasField(f.name), f"default_vehicle.{f.name} is not set"
    # The two values the paper gives.
    assert v.mass_kg == pytest.approx(0.029)
    assert v.gravity_m_per_s2 == pytest.approx(9.8)
    assert 0 <= v.flap_frequency_min_hz < v.flap_frequency_max_hz
    for name in ("inertia_kg_m2",):
        vec = getattr(v, name)
        assert vec.x > 0 and vec.y > 0 and vec.z > 0, name


def test_limits_are_positive_and_reflect_server_flags(info):
    limits = info.limits
    for f in limits.DESCRIPTOR.fields:
        assert getattr(limits, f.name) > 0, f"limits.{f.name}"
    expected = os.environ.get("FWAV_EXPECT_MAX_CONTROL_SESSIONS")
    if expected is None:
        pytest.skip("FWAV_EXPECT_MAX_CONTROL_SESSIONS not set (clients/test.sh sets it)")
    assert limits.max_control_sessions == int(expected)


def test_default_gains_present(info):
    assert info.HasField("default_gains")


def test_health_of_server_and_each_service(client):
    assert client.health() == "SERVING"
    for service in SERVICES:
        assert client.health(service) == "SERVING", service


def test_health_of_unknown_service_is_not_found(client):
    with pytest.raises(FwavRpcError) as e:
        client.health("fwav.v1.NoSuchService")
    assert e.value.code == grpc.StatusCode.NOT_FOUND
