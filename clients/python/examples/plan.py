"""Asks a fwav server for its info and health, plans a 2 m rest-to-rest move,
and runs a short TrackControl session, each only if the server implements it.

    python examples/plan.py 127.0.0.1:50051
"""

import sys

from fwav_client import FwavClient, FwavRpcError, vec3
from fwav_client.v1 import common_pb2, control_pb2, planning_pb2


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
        except FwavRpcError as e:
            print("plan failed:", e)
            for v in e.field_violations:
                print(f"  field {v.field}: {v.description}")

        start = control_pb2.SessionStart(
            trajectory=common_pb2.Trajectory(
                segments=[common_pb2.PolynomialSegment(duration_s=2.0, x=[0], y=[0], z=[1])]
            ),
            start_mode=control_pb2.START_MODE_TRACK_IMMEDIATELY,
            origin_policy=control_pb2.ORIGIN_POLICY_ABSOLUTE,
        )
        try:
            with client.track_control(start, timeout_s=10) as session:
                print("session", session.accepted.session_id)
                for seq in range(3):
                    state = control_pb2.VehicleState(
                        sequence=seq,
                        sample_time_s=0.02 * seq,
                        position_m=vec3(0, 0, 1),
                        velocity_m_per_s=vec3(0, 0, 0),
                        attitude=common_pb2.Quaternion(w=1),
                        angular_velocity_rad_per_s=vec3(0, 0, 0),
                    )
                    cmd = session.send_state(state)
                    print(f"  command {cmd.sequence}: flap {cmd.flap_frequency_hz:.2f} Hz, "
                          f"rudder {cmd.rudder_rad:+.3f} rad, elevator {cmd.elevator_rad:+.3f} rad")
                end = session.close()
                print("  end:", control_pb2.SessionEndReason.Name(end.reason))
        except FwavRpcError as e:
            print("track_control failed:", e)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "127.0.0.1:50051"))
