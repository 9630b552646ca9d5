"""FwavRpcError decodes google.rpc.ErrorInfo (reason, domain, metadata) and
BadRequest from grpc-status-details-bin. The server tests need a server that
attaches ErrorInfo to every error (domain "fwav.v1")."""

import grpc
import pytest
from google.protobuf import any_pb2
from google.rpc import error_details_pb2, status_pb2

from assertions import assert_invalid_argument
from conftest import hover_trajectory
from fwav_client import ERROR_DOMAIN, FwavRpcError, vec3
from fwav_client.v1 import common_pb2, planning_pb2


class FakeRpcError(grpc.RpcError):
    def __init__(self, code, details, status):
        self._code, self._details, self._status = code, details, status

    def code(self):
        return self._code

    def details(self):
        return self._details

    def trailing_metadata(self):
        return (("grpc-status-details-bin", self._status.SerializeToString()),)


def packed(message):
    a = any_pb2.Any()
    a.Pack(message)
    return a


def test_error_info_and_field_violations_are_decoded():
    status = status_pb2.Status(
        code=grpc.StatusCode.INVALID_ARGUMENT.value[0],
        message="limits.max_acceleration_m_per_s2: must be > 0",
        details=[
            packed(
                error_details_pb2.BadRequest(
                    field_violations=[
                        error_details_pb2.BadRequest.FieldViolation(
                            field="limits.max_acceleration_m_per_s2", description="must be > 0"
                        )
                    ]
                )
            ),
            packed(
                error_details_pb2.ErrorInfo(
                    reason="INVALID_FIELD", domain="fwav.v1", metadata={"field": "limits"}
                )
            ),
        ],
    )
    err = FwavRpcError.from_grpc(
        FakeRpcError(grpc.StatusCode.INVALID_ARGUMENT, status.message, status)
    )
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT
    assert err.reason == "INVALID_FIELD"
    assert err.domain == ERROR_DOMAIN
    assert err.metadata == {"field": "limits"}
    assert err.error_reason == common_pb2.ERROR_REASON_INVALID_FIELD
    assert err.error_info is not None
    assert [(v.field, v.description) for v in err.field_violations] == [
        ("limits.max_acceleration_m_per_s2", "must be > 0")
    ]


def test_unknown_reason_and_missing_details():
    status = status_pb2.Status(
        code=14,
        details=[packed(error_details_pb2.ErrorInfo(reason="SOMETHING_NEW", domain="fwav.v1"))],
    )
    err = FwavRpcError.from_grpc(FakeRpcError(grpc.StatusCode.UNAVAILABLE, "x", status))
    assert err.reason == "SOMETHING_NEW"
    assert err.error_reason == common_pb2.ERROR_REASON_UNSPECIFIED  # open enum
    bare = FwavRpcError(grpc.StatusCode.INTERNAL, "no details")
    assert bare.reason == "" and bare.domain == "" and bare.metadata == {}
    assert bare.error_info is None and bare.field_violations == []


def check_error_info(err, reason):
    assert err.domain == ERROR_DOMAIN, f"no fwav.v1 ErrorInfo on {err}"
    assert err.reason == reason, err
    assert err.error_reason == common_pb2.ErrorReason.Value("ERROR_REASON_" + reason)


def test_invalid_field_carries_error_info(client):
    request = planning_pb2.PlanTrajectoryRequest(
        start=planning_pb2.BoundaryState(position_m=vec3(0, 0, 1)),
        goal=planning_pb2.BoundaryState(position_m=vec3(2, 0, 1)),
        segment_durations_s=[-1.0],
    )
    err = assert_invalid_argument(lambda: client.plan(request), "segment_durations_s")
    check_error_info(err, "INVALID_FIELD")


def test_flatness_invalid_field_carries_error_info(client):
    err = assert_invalid_argument(
        lambda: client.evaluate_flatness(hover_trajectory(), 0.0), "rate_hz"
    )
    check_error_info(err, "INVALID_FIELD")

