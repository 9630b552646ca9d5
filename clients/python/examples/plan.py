"""Asks a fwav server for its info and health, plans a 2 m rest-to-rest move,
streams a flatness evaluation of the plan, and runs a short TrackControl
session (with an acknowledged BEGIN_TRACKING), each only if the server
implements it.

    python examples/plan.py 127.0.0.1:50051
"""

import sys

from fwav_client import FwavClient, FwavRpcError, vec3
from fwav_client.v1 import common_pb2, control_pb2, flatness_pb2, planning_pb2


def main(target: str) -> int:
    with FwavClient.connect(target) as client:
        info = client.server_info()
        print(f"fwav {info.server_version} ({info.build}), health {client.health()}")
        print("implemented:", ", ".join(info.implemented_rpcs))
        try:
            answer = client.plan(
                start=planning_pb2.BoundaryState(position_m=vec3(0, 0, 1)),
                goal=planning_pb2.BoundaryState(position_m=vec3(2, 0, 1)),
                segment_durations_s=[4.0],
            )
            print("plan:", planning_pb2.PlanStatus.Name(answer.status),
                  f"max speed {answer.report.max_horizontal_speed_m_per_s:.3f} m/s")
            if answer.HasField("trajectory"):  # only for PLAN_STATUS_OK
                stream = client.stream_flatness(answer.trajectory, 100.0)
                peak = max(s.flap_frequency_hz for s in stream)
                summary = stream.summary
                assert summary is not None
                print(f"flatness: {summary.sample_count} samples,",
                      flatness_pb2.FlatnessStatus.Name(summary.status),
                      f"peak flap frequency {peak:.2f} Hz")
        except FwavRpcError as e:
            print("plan or flatness failed:", e, f"[{e.reason}]" if e.reason else "")
            for v in e.field_violations:
                print(f"  field {v.field}: {v.description}")

        start = control_pb2.SessionStart(
            trajectory=common_pb2.Trajectory(
                segments=[common_pb2.PolynomialSegment(duration_s=2.0, x=[0], y=[0], z=[1])]
            ),
            start_mode=control_pb2.START_MODE_WAIT_FOR_BEGIN,
            origin_policy=common_pb2.ORIGIN_POLICY_ABSOLUTE,
        )
        try:
            with client.track_control(start, timeout_s=10) as session:
                print("session", session.accepted.session_id,
                      "features:", ", ".join(session.supported_features))
                begin = None
                for seq in range(3):
                    if seq == 1:
                        begin = session.send_action(control_pb2.CLIENT_ACTION_BEGIN_TRACKING)
                    state = control_pb2.VehicleState(
                        sequence=seq,
                        sample_time_s=0.02 * seq,
                        position_m=vec3(0, 0, 1),
                        velocity_m_per_s=vec3(0, 0, 0),
                        attitude=common_pb2.Quaternion(w=1),
                        angular_velocity_rad_per_s=vec3(0, 0, 0),
                    )
                    cmd = session.send_state(state)
                    print(f"  command {cmd.sequence} ({control_pb2.ControlMode.Name(cmd.mode)}): "
                          f"flap {cmd.flap_frequency_hz:.2f} Hz, "
                          f"rudder {cmd.rudder_rad:+.3f} rad, elevator {cmd.elevator_rad:+.3f} rad")
                end = session.close()
                result = session.action_result(begin) if begin is not None else None
                print("  BEGIN_TRACKING:",
                      control_pb2.ActionResultCode.Name(result.result) if result else "not acknowledged")
                print("  end:", control_pb2.SessionEndReason.Name(end.reason) if end else "no SessionEnd")
        except FwavRpcError as e:
            print("track_control failed:", e, f"[{e.reason}]" if e.reason else "")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "127.0.0.1:50051"))
