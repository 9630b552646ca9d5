"""A contract fake of the fwav server, for testing the clients only.

While an RPC has not landed on main, the real server answers UNIMPLEMENTED
and the client tests can only check that branch. This fake lists every RPC
as implemented and answers the small, known-answer requests the client tests
send, following the API contract (proto/fwav/v1): INVALID_ARGUMENT with a
google.rpc.BadRequest field violation for bad input, one ActuatorCommand per
VehicleState echoing its sequence number, a SessionEnd when the client closes.
Its numbers come from closed forms, not from the paper's algorithms:
  - PlanTrajectory: the rest-to-rest quintic of one segment (no waypoints,
    obstacles or limits);
  - EvaluateFlatness: thrust = m ||a + g e3|| without drag, Gamma along it;
  - EvaluateTracking: the along/cross/altitude errors of the contract;
  - SimulateFlight: a perfect flight (zero errors), never diverging;
  - TrackControl: the hover command (flap frequency of m g), neutral surfaces,
    in the mode the start mode and BEGIN_TRACKING call for.
It exists so that .ci/clients exercises every client's "implemented" code
paths (streams, error details) before the real implementations land. It is
never a substitute for the real server, which the tests always run against too.

    python fake_server.py [--port 0] [--max-sessions N]

prints "fake listening on 127.0.0.1:PORT" and serves until SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import uuid
from concurrent import futures

import grpc
from google.protobuf import any_pb2
from google.rpc import code_pb2, error_details_pb2, status_pb2
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_status import rpc_status

from fwav_client import ALL_RPCS, SERVICES
from fwav_client.v1 import (
    common_pb2,
    control_pb2,
    control_pb2_grpc,
    evaluation_pb2,
    evaluation_pb2_grpc,
    flatness_pb2,
    flatness_pb2_grpc,
    info_pb2,
    info_pb2_grpc,
    planning_pb2,
    planning_pb2_grpc,
    simulation_pb2,
    simulation_pb2_grpc,
)

V = common_pb2.Vector3


def default_vehicle() -> common_pb2.VehicleParameters:
    return common_pb2.VehicleParameters(
        mass_kg=0.029,
        gravity_mps2=9.8,
        inertia_kgm2=V(x=2e-5, y=2e-5, z=1e-5),
        thrust_coefficient_n_per_hz2=0.0023,
        body_drag_n_per_mps2=V(x=0.05, y=0.08, z=0.05),
        vertical_drag_n_per_mps2=V(x=0.05, y=0.05, z=0.05),
        tail_velocity_torque_nm_per_mps2_rad=V(x=1e-4, y=1e-4, z=1e-4),
        tail_flap_torque_nm_per_hz2_rad=V(x=1e-6, y=1e-6, z=1e-6),
        wind_vane_nm_per_mps2_rad=1e-4,
        rate_damping_nm_per_radps=V(x=1e-5, y=1e-5, z=1e-5),
        flap_time_constant_s=0.05,
        rudder_time_constant_s=0.03,
        elevator_time_constant_s=0.03,
        flap_frequency_min_hz=7.0,
        flap_frequency_max_hz=15.0,
        rudder_max_rad=0.7,
        elevator_max_rad=0.5,
    )


VEHICLE = default_vehicle()


def invalid(context: grpc.ServicerContext, field: str, description: str):
    """Aborts with INVALID_ARGUMENT and a BadRequest field violation."""
    detail = any_pb2.Any()
    detail.Pack(
        error_details_pb2.BadRequest(
            field_violations=[
                error_details_pb2.BadRequest.FieldViolation(field=field, description=description)
            ]
        )
    )
    status = status_pb2.Status(
        code=code_pb2.INVALID_ARGUMENT, message=f"{field}: {description}", details=[detail]
    )
    context.abort_with_status(rpc_status.to_status(status))


def check_trajectory(context, traj: common_pb2.Trajectory, path: str) -> None:
    if not traj.segments:
        invalid(context, f"{path}.segments", "must have at least one segment")
    for i, seg in enumerate(traj.segments):
        if not (math.isfinite(seg.duration_s) and seg.duration_s > 0):
            invalid(context, f"{path}.segments[{i}].duration_s", "must be finite and > 0")


def poly(c, t, order=0):
    """Value of the order-th derivative of sum c_k t^k."""
    total = 0.0
    for k, ck in enumerate(c):
        if k < order:
            continue
        factor = math.prod(range(k - order + 1, k + 1))
        total += factor * ck * t ** (k - order)
    return total


def at(traj, t, order=0):
    """Derivative `order` of the trajectory at global time t (clamped)."""
    segs = traj.segments
    for i, seg in enumerate(segs):
        if t <= seg.duration_s or i == len(segs) - 1:
            tl = min(max(t, 0.0), seg.duration_s)
            return (poly(seg.x, tl, order), poly(seg.y, tl, order), poly(seg.z, tl, order))
        t -= seg.duration_s
    raise ValueError("empty trajectory")


class Info(info_pb2_grpc.InfoServiceServicer):
    def __init__(self, max_sessions: int) -> None:
        self.max_sessions = max_sessions

    def GetServerInfo(self, request, context):
        return info_pb2.GetServerInfoResponse(
            server_version="0.0.0",
            api_version="fwav.v1",
            build="contract-fake debug",
            default_vehicle=VEHICLE,
            default_gains=control_pb2.ControllerGains(preset=control_pb2.GAIN_PRESET_PAPER),
            limits=info_pb2.ServerLimits(
                max_segments=10_000,
                max_waypoints=10_000,
                max_obstacles=256,
                max_flatness_samples=1_000_000,
                max_control_sessions=self.max_sessions,
                max_simulation_duration_s=600.0,
                max_recorded_samples=1_000_000,
                max_message_bytes=64 << 20,
            ),
            implemented_rpcs=list(ALL_RPCS),
        )


class Planning(planning_pb2_grpc.PlanningServiceServicer):
    def PlanTrajectory(self, request, context):
        for i, d in enumerate(request.segment_durations_s):
            if not (math.isfinite(d) and d > 0):
                invalid(context, f"segment_durations_s[{i}]", "must be finite and > 0")
        if len(request.segment_durations_s) != 1 or request.waypoints or request.obstacles:
            context.abort(grpc.StatusCode.UNIMPLEMENTED, "fake: one rest-to-rest segment only")
        T = request.segment_durations_s[0]
        p0, p1 = request.start.position_m, request.goal.position_m
        seg = common_pb2.PolynomialSegment(duration_s=T)
        for axis in ("x", "y", "z"):
            a, b = getattr(p0, axis), getattr(p1, axis)
            d = b - a
            getattr(seg, axis).extend([a, 0, 0, 10 * d / T**3, -15 * d / T**4, 6 * d / T**5])
        horizontal = math.hypot(p1.x - p0.x, p1.y - p0.y)
        return planning_pb2.PlanTrajectoryResponse(
            status=planning_pb2.PLAN_STATUS_OK,
            trajectory=common_pb2.Trajectory(segments=[seg]),
            report=planning_pb2.PlanReport(
                max_horizontal_speed_mps=15 / 8 * horizontal / T,
                max_vertical_speed_mps=15 / 8 * abs(p1.z - p0.z) / T,
                segment_durations_s=[T],
                total_duration_s=T,
            ),
        )


class Flatness(flatness_pb2_grpc.FlatnessServiceServicer):
    def EvaluateFlatness(self, request, context):
        check_trajectory(context, request.trajectory, "trajectory")
        rate = request.sampling.rate_hz
        if not (math.isfinite(rate) and rate > 0):
            invalid(context, "sampling.rate_hz", "must be finite and > 0")
        end = sum(s.duration_s for s in request.trajectory.segments)
        times = [k / rate for k in range(int(math.floor(end * rate + 1e-9)) + 1)]
        if times[-1] < end - 1e-12:
            times.append(end)
        m, g, ktf = VEHICLE.mass_kg, VEHICLE.gravity_mps2, VEHICLE.thrust_coefficient_n_per_hz2
        out = flatness_pb2.EvaluateFlatnessResponse()
        for t in times:
            p, a = at(request.trajectory, t), at(request.trajectory, t, 2)
            f = (a[0], a[1], a[2] + g)
            n = math.sqrt(sum(c * c for c in f))
            out.samples.add(
                time_s=t,
                position_m=V(x=p[0], y=p[1], z=p[2]),
                thrust_n=m * n,
                flap_frequency_hz=math.sqrt(m * n / ktf),
                reduced_attitude=V(x=f[0] / n, y=f[1] / n, z=f[2] / n),
                attitude=common_pb2.Quaternion(w=1),
            )
        out.feasibility.feasible = True
        return out


class Evaluation(evaluation_pb2_grpc.EvaluationServiceServicer):
    def EvaluateTracking(self, request, context):
        check_trajectory(context, request.trajectory, "trajectory")
        if not request.samples:
            invalid(context, "samples", "must not be empty")
        errs = {"along": [], "cross": [], "alt": [], "pos": []}
        heading = 0.0
        for s in request.samples:
            pd, vd = at(request.trajectory, s.time_s), at(request.trajectory, s.time_s, 1)
            e = (pd[0] - s.position_m.x, pd[1] - s.position_m.y, pd[2] - s.position_m.z)
            if math.hypot(vd[0], vd[1]) >= 1e-3:
                heading = math.atan2(vd[1], vd[0])
            c, sn = math.cos(heading), math.sin(heading)
            errs["along"].append(e[0] * c + e[1] * sn)
            errs["cross"].append(-e[0] * sn + e[1] * c)
            errs["alt"].append(e[2])
            errs["pos"].append(math.sqrt(sum(x * x for x in e)))

        def stats(xs):
            return common_pb2.ErrorStats(
                max_m=max(abs(x) for x in xs), rms_m=math.sqrt(sum(x * x for x in xs) / len(xs))
            )

        return evaluation_pb2.EvaluateTrackingResponse(
            report=common_pb2.TrackingReport(
                along_track=stats(errs["along"]),
                cross_track=stats(errs["cross"]),
                altitude=stats(errs["alt"]),
                position=stats(errs["pos"]),
                sample_count=len(request.samples),
                duration_s=request.samples[-1].time_s - request.samples[0].time_s,
            )
        )


class Simulation(simulation_pb2_grpc.SimulationServiceServicer):
    def SimulateFlight(self, request, context):
        check_trajectory(context, request.trajectory, "trajectory")
        zero = common_pb2.ErrorStats(max_m=0.0, rms_m=0.0)
        duration = sum(s.duration_s for s in request.trajectory.segments)
        return simulation_pb2.SimulateFlightResponse(
            report=common_pb2.TrackingReport(
                along_track=zero,
                cross_track=zero,
                altitude=zero,
                position=zero,
                sample_count=int(duration * 100) + 1,
                duration_s=duration,
            ),
            diverged=False,
        )


class Control(control_pb2_grpc.ControlServiceServicer):
    def TrackControl(self, request_iterator, context):
        first = next(request_iterator, None)
        if first is None or first.WhichOneof("message") != "start":
            invalid(context, "start", "the first message must be a SessionStart")
        start = first.start
        check_trajectory(context, start.trajectory, "start.trajectory")
        validity = start.command_validity_s if start.HasField("command_validity_s") else 0.1
        yield control_pb2.TrackControlResponse(
            accepted=control_pb2.SessionAccepted(
                session_id=str(uuid.uuid4()),
                trajectory_duration_s=sum(s.duration_s for s in start.trajectory.segments),
            )
        )
        m, g, ktf = VEHICLE.mass_kg, VEHICLE.gravity_mps2, VEHICLE.thrust_coefficient_n_per_hz2
        states = 0
        # Modes of the contract: WAIT_FOR_BEGIN stabilises until BEGIN_TRACKING;
        # STABILISE_THEN_TRACK (the default) for stabilise_duration_s (default 3 s).
        mode_start = start.start_mode
        stabilise_s = start.stabilise_duration_s if start.HasField("stabilise_duration_s") else 3.0
        begun = mode_start == control_pb2.START_MODE_TRACK_IMMEDIATELY
        first_time = None
        for req in request_iterator:
            kind = req.WhichOneof("message")
            if kind == "command":
                if req.command.action == control_pb2.CLIENT_ACTION_BEGIN_TRACKING:
                    begun = True
                continue
            if kind != "state":
                invalid(context, "start", "only the first message may be a SessionStart")
            states += 1
            s = req.state
            if first_time is None:
                first_time = s.sample_time_s
            if mode_start in (control_pb2.START_MODE_UNSPECIFIED, control_pb2.START_MODE_STABILISE_THEN_TRACK):
                begun = begun or s.sample_time_s - first_time >= stabilise_s
            mode = control_pb2.CONTROL_MODE_TRACKING if begun else control_pb2.CONTROL_MODE_STABILISING
            yield control_pb2.TrackControlResponse(
                command=control_pb2.ActuatorCommand(
                    sequence=s.sequence,
                    sample_time_s=s.sample_time_s,
                    valid_until_s=s.sample_time_s + validity,
                    mode=mode,
                    flap_frequency_hz=math.sqrt(m * g / ktf),
                )
            )
        yield control_pb2.TrackControlResponse(
            end=control_pb2.SessionEnd(
                reason=control_pb2.SESSION_END_REASON_CLIENT_CLOSED,
                message="client closed the stream",
                states_received=states,
                commands_sent=states,
            )
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--max-sessions", type=int, default=64)
    args = parser.parse_args()

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
    info_pb2_grpc.add_InfoServiceServicer_to_server(Info(args.max_sessions), server)
    planning_pb2_grpc.add_PlanningServiceServicer_to_server(Planning(), server)
    flatness_pb2_grpc.add_FlatnessServiceServicer_to_server(Flatness(), server)
    evaluation_pb2_grpc.add_EvaluationServiceServicer_to_server(Evaluation(), server)
    simulation_pb2_grpc.add_SimulationServiceServicer_to_server(Simulation(), server)
    control_pb2_grpc.add_ControlServiceServicer_to_server(Control(), server)
    checker = health.HealthServicer()
    for name in ("", *SERVICES):
        checker.set(name, health_pb2.HealthCheckResponse.SERVING)
    health_pb2_grpc.add_HealthServicer_to_server(checker, server)
    port = server.add_insecure_port(f"127.0.0.1:{args.port}")
    server.start()
    print(f"fake listening on 127.0.0.1:{port}", flush=True)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    stop.wait()
    server.stop(grace=1).wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
