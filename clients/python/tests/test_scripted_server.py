"""The wrapper over real gRPC against a small in-process scripted server that
answers as the contract says (StreamFlatness chunks then a summary with the
fwav-wall-time-s trailer, ActionResults in the next message, ErrorInfo on
errors). It checks the client's side of the wire (trailers, status details,
stream order); the real server's behaviour is checked by the other tests."""

from concurrent import futures

import grpc
import pytest
from google.protobuf import any_pb2
from google.rpc import code_pb2, error_details_pb2, status_pb2
from grpc_status import rpc_status

from conftest import hover_trajectory
from fwav_client import FwavClient, FwavRpcError, IncompleteStreamError
from fwav_client.v1 import (
    common_pb2,
    control_pb2,
    control_pb2_grpc,
    flatness_pb2,
    flatness_pb2_grpc,
)


def rich_status(code, message, reason, field=None, **metadata):
    details = []
    if field is not None:
        bad = error_details_pb2.BadRequest(
            field_violations=[error_details_pb2.BadRequest.FieldViolation(field=field, description=message)]
        )
        details.append(any_pb2.Any())
        details[-1].Pack(bad)
    info = error_details_pb2.ErrorInfo(reason=reason, domain="fwav.v1", metadata=metadata)
    details.append(any_pb2.Any())
    details[-1].Pack(info)
    return rpc_status.to_status(status_pb2.Status(code=code, message=message, details=details))


class Flatness(flatness_pb2_grpc.FlatnessServiceServicer):
    def EvaluateFlatness(self, request, context):
        context.abort(grpc.StatusCode.UNIMPLEMENTED, "scripted server: StreamFlatness only")

    def StreamFlatness(self, request, context):
        rate = request.request.sampling.rate_hz
        if rate <= 0:
            context.abort_with_status(
                rich_status(code_pb2.INVALID_ARGUMENT, "must be > 0", "INVALID_FIELD", "request.sampling.rate_hz")
            )
        n = int(round(2.0 * rate)) + 1
        per = request.samples_per_chunk or n
        samples = [flatness_pb2.FlatnessSample(time_s=k / rate) for k in range(n)]
        for first in range(0, n, per):
            yield flatness_pb2.StreamFlatnessResponse(
                chunk=flatness_pb2.FlatnessChunk(first_index=first, samples=samples[first : first + per])
            )
        if request.samples_per_chunk == 7:  # scripted fault: no summary
            return
        context.set_trailing_metadata((("fwav-wall-time-s", "0.125"),))
        yield flatness_pb2.StreamFlatnessResponse(
            summary=flatness_pb2.FlatnessSummary(status=flatness_pb2.FLATNESS_STATUS_FEASIBLE, sample_count=n)
        )


class Control(control_pb2_grpc.ControlServiceServicer):
    def TrackControl(self, request_iterator, context):
        acks = []
        states = 0
        for req in request_iterator:
            kind = req.WhichOneof("message")
            if kind == "start":
                unknown = [f for f in req.start.required_features if f != "action_ack"]
                if unknown:
                    context.abort_with_status(
                        rich_status(
                            code_pb2.INVALID_ARGUMENT,
                            "unknown features",
                            "UNKNOWN_FEATURE",
                            "start.required_features",
                            features=",".join(unknown),
                        )
                    )
                yield control_pb2.TrackControlResponse(
                    accepted=control_pb2.SessionAccepted(session_id="scripted", supported_features=["action_ack"])
                )
            elif kind == "command":
                acks.append(
                    control_pb2.ActionResult(
                        command_id=req.command.command_id,
                        action=req.command.action,
                        result=control_pb2.ACTION_RESULT_CODE_ACCEPTED,
                    )
                )
            elif kind == "state":
                states += 1
                yield control_pb2.TrackControlResponse(
                    command=control_pb2.ActuatorCommand(
                        sequence=req.state.sequence,
                        trigger=control_pb2.COMMAND_TRIGGER_STATE,
                        action_results=acks,
                    )
                )
                acks = []
        yield control_pb2.TrackControlResponse(
            end=control_pb2.SessionEnd(
                reason=control_pb2.SESSION_END_REASON_CLIENT_CLOSED, states_received=states, action_results=acks
            )
        )


@pytest.fixture(scope="module")
def scripted():
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
    flatness_pb2_grpc.add_FlatnessServiceServicer_to_server(Flatness(), server)
    control_pb2_grpc.add_ControlServiceServicer_to_server(Control(), server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        with FwavClient.connect(f"127.0.0.1:{port}", timeout_s=30.0) as c:
            yield c
    finally:
        server.stop(None)


def test_stream_over_the_wire(scripted):
    stream = scripted.stream_flatness(hover_trajectory(), 10.0, samples_per_chunk=4)
    samples = list(stream)
    assert [s.time_s for s in samples] == pytest.approx([k / 10 for k in range(21)])
    assert stream.chunk_count == 6
    assert stream.summary is not None and stream.summary.sample_count == 21
    assert stream.wall_time_s == 0.125


def test_stream_without_summary_over_the_wire(scripted):
    with pytest.raises(IncompleteStreamError, match="after 21 samples in 3 chunks without a summary"):
        scripted.collect_flatness(hover_trajectory(), 10.0, samples_per_chunk=7)


def test_stream_error_carries_error_info(scripted):
    with pytest.raises(FwavRpcError) as e:
        scripted.collect_flatness(hover_trajectory(), 0.0)
    err = e.value
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT
    assert (err.reason, err.domain) == ("INVALID_FIELD", "fwav.v1")
    assert err.error_reason == common_pb2.ERROR_REASON_INVALID_FIELD
    assert [v.field for v in err.field_violations] == ["request.sampling.rate_hz"]


def state(seq):
    return control_pb2.VehicleState(sequence=seq, sample_time_s=0.01 * seq)


def test_acks_over_the_wire(scripted):
    with scripted.track_control(control_pb2.SessionStart(), timeout_s=10, required_features=["action_ack"]) as s:
        assert s.supported_features == ["action_ack"]
        a = s.send_action(control_pb2.CLIENT_ACTION_BEGIN_TRACKING)
        b = s.send_action(control_pb2.CLIENT_ACTION_HOLD)
        assert (a, b) == (1, 2) and s.pending_actions == [1, 2]
        cmd = s.send_state(state(1))
        assert [r.command_id for r in cmd.action_results] == [1, 2]
        assert s.action_result(1).action == control_pb2.CLIENT_ACTION_BEGIN_TRACKING
        assert s.action_result(2).result == control_pb2.ACTION_RESULT_CODE_ACCEPTED
        assert s.pending_actions == []
        c = s.send_action(control_pb2.CLIENT_ACTION_ABORT, command_id=40)
        end = s.close()
    assert c == 40 and [r.command_id for r in end.action_results] == [40]
    assert s.action_result(40) is not None
    assert [r.command_id for r in s.action_results] == [1, 2, 40]


def test_unknown_feature_over_the_wire(scripted):
    with pytest.raises(FwavRpcError) as e:
        scripted.track_control(control_pb2.SessionStart(), timeout_s=10, required_features=["warp_drive"])
    assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert e.value.reason == "UNKNOWN_FEATURE"
    assert e.value.metadata == {"features": "warp_drive"}
