"""The TrackControl bidirectional stream: open a session, send a
SessionStart and a few states; expect SessionAccepted, one ActuatorCommand
per state echoing its sequence number, and a SessionEnd after the client
closes."""

import grpc
import pytest

from assertions import assert_invalid_argument
from conftest import hover_trajectory
from fwav_client import FwavRpcError, vec3
from fwav_client.v1 import common_pb2, control_pb2

VALIDITY_S = 0.2


def session_start(duration_s=2.0):
    return control_pb2.SessionStart(
        trajectory=hover_trajectory(duration_s=duration_s),
        start_mode=control_pb2.START_MODE_TRACK_IMMEDIATELY,
        origin_policy=common_pb2.ORIGIN_POLICY_ABSOLUTE,
        command_validity_s=VALIDITY_S,
        watchdog_timeout_s=5.0,
        session_label="python-client-test",
    )


def hover_state(seq, t):
    """At rest at the reference (0, 0, 1) m, level."""
    return control_pb2.VehicleState(
        sequence=seq,
        sample_time_s=t,
        position_m=vec3(0, 0, 1),
        velocity_m_per_s=vec3(0, 0, 0),
        attitude=common_pb2.Quaternion(w=1, x=0, y=0, z=0),
        angular_velocity_rad_per_s=vec3(0, 0, 0),
    )


SEQUENCES = [(10, 0.00), (11, 0.02), (12, 0.04)]


def test_raw_stream_start_and_states(client, info):
    """Drives the generated stub directly: all requests are queued up front."""
    requests = [control_pb2.TrackControlRequest(start=session_start())] + [
        control_pb2.TrackControlRequest(state=hover_state(s, t)) for s, t in SEQUENCES
    ]
    call = client.control.TrackControl(iter(requests), timeout=30)
    replies = list(call)
    kinds = [r.WhichOneof("message") for r in replies]
    assert kinds == ["accepted", "command", "command", "command", "end"], kinds
    assert replies[0].accepted.session_id
    assert replies[0].accepted.trajectory_duration_s == pytest.approx(2.0)
    for (seq, t), reply in zip(SEQUENCES, replies[1:4]):
        assert reply.command.sequence == seq
        assert reply.command.sample_time_s == pytest.approx(t)
    end = replies[-1].end
    assert end.reason == control_pb2.SESSION_END_REASON_CLIENT_CLOSED
    assert end.states_received == 3 and end.commands_sent == 3 and end.bad_states == 0


def test_session_helper_lock_step(client, info):
    v = info.default_vehicle
    with client.track_control(session_start(), timeout_s=30) as session:
        assert session.accepted.session_id
        for seq, t in SEQUENCES:
            cmd = session.send_state(hover_state(seq, t))
            assert cmd.sequence == seq
            assert cmd.sample_time_s == pytest.approx(t)
            assert cmd.valid_until_s == pytest.approx(t + VALIDITY_S)
            assert cmd.mode == control_pb2.CONTROL_MODE_TRACKING, cmd.failsafe_reason
            assert v.flap_frequency_min_hz <= cmd.flap_frequency_hz <= v.flap_frequency_max_hz
            assert abs(cmd.rudder_rad) <= v.rudder_max_rad
            assert abs(cmd.elevator_rad) <= v.elevator_max_rad
        end = session.close()
    assert end is not None
    assert end.reason == control_pb2.SESSION_END_REASON_CLIENT_CLOSED
    assert end.states_received == len(SEQUENCES)
    assert end.commands_sent == len(SEQUENCES)


def test_bad_session_start_is_invalid_argument_with_field(client):
    start = session_start()
    start.trajectory.segments[0].duration_s = -1.0
    assert_invalid_argument(lambda: client.track_control(start, timeout_s=30), "duration_s")


def test_wait_for_begin_stabilises_until_begin_tracking(client):
    start = session_start()
    start.start_mode = control_pb2.START_MODE_WAIT_FOR_BEGIN
    with client.track_control(start, timeout_s=30) as session:
        for seq, t in SEQUENCES[:2]:
            cmd = session.send_state(hover_state(seq, t))
            assert cmd.sequence == seq
            assert cmd.mode == control_pb2.CONTROL_MODE_STABILISING, cmd.failsafe_reason
        session.send_action(control_pb2.CLIENT_ACTION_BEGIN_TRACKING)
        seq, t = SEQUENCES[2]
        cmd = session.send_state(hover_state(seq, t))
        assert cmd.sequence == seq
        assert cmd.mode == control_pb2.CONTROL_MODE_TRACKING, cmd.failsafe_reason
        end = session.close()
    assert end.reason == control_pb2.SESSION_END_REASON_CLIENT_CLOSED
    assert end.states_received == 3 and end.commands_sent == 3


# --- command ids and their ActionResults; required features ------------------
# The acknowledgement and feature-refusal tests need a server with the
# "action_ack" feature and SessionStart.required_features checking.


def wait_for_begin_start():
    start = session_start()
    start.start_mode = control_pb2.START_MODE_WAIT_FOR_BEGIN
    return start


def test_command_ids_count_up_from_one(client):
    with client.track_control(wait_for_begin_start(), timeout_s=30) as session:
        assert session.send_action(control_pb2.CLIENT_ACTION_HOLD) == 1
        assert session.send_action(control_pb2.CLIENT_ACTION_HOLD) == 2
        assert session.send_action(control_pb2.CLIENT_ACTION_HOLD, command_id=77) == 77
        assert session.send_action(control_pb2.CLIENT_ACTION_HOLD) == 3
        with pytest.raises(ValueError):
            session.send_action(control_pb2.CLIENT_ACTION_HOLD, command_id=-1)
        assert session.pending_actions == [1, 2, 77, 3]
        session.close()


def test_begin_tracking_is_acknowledged_in_the_next_command(client):
    with client.track_control(wait_for_begin_start(), timeout_s=30) as session:
        seq, t = SEQUENCES[0]
        cmd = session.send_state(hover_state(seq, t))
        assert cmd.mode == control_pb2.CONTROL_MODE_STABILISING
        assert not cmd.action_results
        command_id = session.send_action(control_pb2.CLIENT_ACTION_BEGIN_TRACKING)
        assert session.action_result(command_id) is None
        assert session.pending_actions == [command_id]
        seq, t = SEQUENCES[1]
        cmd = session.send_state(hover_state(seq, t))
        assert cmd.mode == control_pb2.CONTROL_MODE_TRACKING, cmd.failsafe_reason
        assert [r.command_id for r in cmd.action_results] == [command_id]
        result = session.action_result(command_id)
        assert result is not None
        assert result.action == control_pb2.CLIENT_ACTION_BEGIN_TRACKING
        assert result.result == control_pb2.ACTION_RESULT_CODE_ACCEPTED, result.message
        assert session.pending_actions == []
        assert cmd.trigger == control_pb2.COMMAND_TRIGGER_STATE
        end = session.close()
    assert end.reason == control_pb2.SESSION_END_REASON_CLIENT_CLOSED


def test_action_before_close_is_acknowledged_in_session_end(client):
    with client.track_control(session_start(), timeout_s=30) as session:
        seq, t = SEQUENCES[0]
        session.send_state(hover_state(seq, t))
        # Already tracking: BEGIN_TRACKING restarts tracking (ACCEPTED, with a message).
        command_id = session.send_action(control_pb2.CLIENT_ACTION_BEGIN_TRACKING)
        end = session.close()
    assert end is not None
    assert [r.command_id for r in end.action_results] == [command_id]
    result = session.action_result(command_id)
    assert result is not None and result.result == control_pb2.ACTION_RESULT_CODE_ACCEPTED
    assert result.message
    assert session.action_results == list(end.action_results)


def test_required_features_the_server_supports_are_accepted(client, info):
    features = list(info.supported_features)
    assert "action_ack" in features, features
    with client.track_control(
        session_start(), timeout_s=30, required_features=features
    ) as session:
        assert set(features) <= set(session.supported_features)
        session.close()


def test_unknown_required_feature_is_refused(client):
    start = session_start()
    with pytest.raises(FwavRpcError) as e:
        client.track_control(
            start, timeout_s=30, required_features=["action_ack", "no_such_feature_for_tests"]
        )
    # The caller's SessionStart is not changed by the option.
    assert list(start.required_features) == []
    err = e.value
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT, err
    assert err.domain == "fwav.v1", err
    assert err.reason == "UNKNOWN_FEATURE", err
    assert err.metadata.get("features", "").split(",") == ["no_such_feature_for_tests"], err.metadata
