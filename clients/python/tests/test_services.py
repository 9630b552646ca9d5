"""PlanTrajectory, EvaluateFlatness, SimulateFlight and EvaluateTracking:
known answers, and INVALID_ARGUMENT with a field violation for a bad
request. The server implements every RPC (test_info_health checks that
implemented_rpcs equals ALL_RPCS), so none is skipped."""

import math

import pytest

from assertions import assert_invalid_argument
from conftest import hover_trajectory, poly_eval, position_at
from fwav_client import vec3
from fwav_client.v1 import (
    common_pb2,
    evaluation_pb2,
    flatness_pb2,
    planning_pb2,
    simulation_pb2,
)


def rest_to_rest_request(duration_s=4.0):
    return planning_pb2.PlanTrajectoryRequest(
        start=planning_pb2.BoundaryState(position_m=vec3(0, 0, 1)),
        goal=planning_pb2.BoundaryState(position_m=vec3(2, 0, 1)),
        segment_durations_s=[duration_s],
    )


def derivative(coeffs):
    return [k * c for k, c in enumerate(coeffs)][1:]


# --- PlanTrajectory -----------------------------------------------------------


def test_plan_rest_to_rest(client):
    request = rest_to_rest_request()
    answer = client.plan(request)
    assert answer.status == planning_pb2.PLAN_STATUS_OK, answer.reason
    traj = answer.trajectory
    assert sum(s.duration_s for s in traj.segments) == pytest.approx(4.0)
    assert answer.report.total_duration_s == pytest.approx(4.0)
    # Boundary positions, evaluated here from the returned polynomials.
    assert position_at(traj, 0.0) == pytest.approx((0, 0, 1), abs=1e-6)
    assert position_at(traj, 4.0) == pytest.approx((2, 0, 1), abs=1e-6)
    # Rest at both ends.
    seg0, seg1 = traj.segments[0], traj.segments[-1]
    for axis in ("x", "y", "z"):
        assert poly_eval(derivative(getattr(seg0, axis)), 0.0) == pytest.approx(0, abs=1e-6)
        assert poly_eval(derivative(getattr(seg1, axis)), seg1.duration_s) == pytest.approx(
            0, abs=1e-6
        )
    # The certified maximum horizontal speed bounds a dense sampling and is
    # reached by it (to within the sampling step).
    sampled = 0.0
    for seg in traj.segments:
        dx, dy = derivative(seg.x), derivative(seg.y)
        for k in range(401):
            t = seg.duration_s * k / 400
            sampled = max(sampled, math.hypot(poly_eval(dx, t), poly_eval(dy, t)))
    assert sampled <= answer.report.max_horizontal_speed_m_per_s + 1e-6
    assert sampled >= 0.99 * answer.report.max_horizontal_speed_m_per_s
    # Moving 2 m in 4 s needs an average speed of 0.5 m/s.
    assert answer.report.max_horizontal_speed_m_per_s > 0.5


def test_plan_with_solve_time(client):
    request = rest_to_rest_request()
    answer, seconds = client.plan_with_solve_time(request)
    # The same answer, byte for byte, as plan(); the time travels beside it.
    assert answer.SerializeToString() == client.plan(request).SerializeToString()
    assert seconds is not None and 0.0 < seconds < 60.0, seconds


def test_plan_bad_duration_is_invalid_argument_with_field(client):
    request = rest_to_rest_request(duration_s=-1.0)
    assert_invalid_argument(lambda: client.plan(request), "segment_durations_s")


# --- EvaluateFlatness ---------------------------------------------------------


def test_flatness_of_hover_needs_weight_as_thrust(client, info):
    traj = hover_trajectory(duration_s=2.0)
    answer = client.evaluate_flatness(traj, 10.0)
    assert answer.status == flatness_pb2.FLATNESS_STATUS_FEASIBLE, answer.reason
    assert answer.reason == "" and not answer.feasibility.intervals
    times = [s.time_s for s in answer.samples]
    assert times == pytest.approx([k / 10 for k in range(21)])
    v = info.default_vehicle
    weight = v.mass_kg * v.gravity_m_per_s2
    for s in answer.samples:
        assert (s.position_m.x, s.position_m.y, s.position_m.z) == pytest.approx((0, 0, 1))
        assert s.thrust_n == pytest.approx(weight, rel=1e-9)
        assert s.flap_frequency_hz == pytest.approx(
            math.sqrt(weight / v.thrust_coefficient_n_per_hz2), rel=1e-9
        )
        g = s.reduced_attitude
        assert (g.x, g.y, g.z) == pytest.approx((0, 0, 1), abs=1e-9)


def test_flatness_zero_rate_is_invalid_argument_with_field(client):
    traj = hover_trajectory()
    assert_invalid_argument(lambda: client.evaluate_flatness(traj, 0.0), "rate_hz")


# --- EvaluateTracking ---------------------------------------------------------


def line_trajectory():
    """x = 0.5 t m along the inertial x axis at z = 1 m for 2 s."""
    return common_pb2.Trajectory(
        segments=[common_pb2.PolynomialSegment(duration_s=2.0, x=[0.0, 0.5], y=[0.0], z=[1.0])]
    )


def tracking_request(dz):
    samples = [
        evaluation_pb2.RecordedSample(time_s=k / 10, position_m=vec3(0.05 * k, 0, 1 + dz))
        for k in range(21)
    ]
    return evaluation_pb2.EvaluateTrackingRequest(
        trajectory=line_trajectory(),
        samples=samples,
        origin_policy=common_pb2.ORIGIN_POLICY_ABSOLUTE,
    )


def test_tracking_errors_of_a_known_offset(client):
    request = tracking_request(dz=0.1)
    report = client.evaluate_tracking(request).report
    assert report.sample_count == 21
    assert report.duration_s == pytest.approx(2.0)
    # Flown 0.1 m above the reference: e_z = -0.1 m everywhere, nothing else.
    assert report.altitude.max_m == pytest.approx(0.1, abs=1e-9)
    assert report.altitude.rms_m == pytest.approx(0.1, abs=1e-9)
    assert report.along_track.max_m == pytest.approx(0.0, abs=1e-9)
    assert report.cross_track.max_m == pytest.approx(0.0, abs=1e-9)
    assert report.position.rms_m == pytest.approx(0.1, abs=1e-9)


def test_tracking_bad_trajectory_is_invalid_argument_with_field(client):
    request = tracking_request(dz=0.0)
    request.trajectory.segments[0].duration_s = -1.0
    assert_invalid_argument(lambda: client.evaluate_tracking(request), "duration_s")


# --- SimulateFlight -----------------------------------------------------------


def hover_simulation():
    return simulation_pb2.SimulateFlightRequest(
        trajectory=hover_trajectory(duration_s=1.0),
        stabilise_duration_s=0.5,
        hold_duration_s=0.5,
        initial_position_m=vec3(0, 0, 1),
        origin_policy=common_pb2.ORIGIN_POLICY_ABSOLUTE,
        seed=7,
    )


def test_simulated_hover_stays_put(client):
    request = hover_simulation()
    answer = client.simulate_flight(request)
    assert answer.status == simulation_pb2.SIMULATION_STATUS_COMPLETED, answer.reason
    assert answer.reason == ""
    # Stabilise 0.5 s + track 1 s + hold 0.5 s.
    assert answer.stopped_at_s == pytest.approx(2.0, abs=1e-6)
    assert answer.report.sample_count > 0
    assert math.isfinite(answer.report.position.rms_m)
    assert answer.report.position.max_m < 0.5


def test_simulation_bad_trajectory_is_invalid_argument_with_field(client):
    request = hover_simulation()
    request.trajectory.segments[0].duration_s = -1.0
    assert_invalid_argument(lambda: client.simulate_flight(request), "duration_s")


# --- The revised shapes: boundary oneofs, best_attempt, unit-named excess -----

EXCESS_MEMBER = {
    planning_pb2.CONSTRAINT_KIND_HORIZONTAL_SPEED: "excess_m_per_s",
    planning_pb2.CONSTRAINT_KIND_VERTICAL_SPEED: "excess_m_per_s",
    planning_pb2.CONSTRAINT_KIND_HEADING_RATE: "excess_rad_per_s",
    planning_pb2.CONSTRAINT_KIND_ACCELERATION: "excess_m_per_s2",
    planning_pb2.CONSTRAINT_KIND_OBSTACLE: "excess_m",
    planning_pb2.CONSTRAINT_KIND_EQUALITY: "excess_relative",
}


def test_plan_free_goal_velocity_is_a_oneof(client):
    request = rest_to_rest_request()
    request.goal.free_velocity.SetInParent()
    assert request.goal.WhichOneof("velocity") == "free_velocity"
    answer = client.plan(request)
    assert answer.status == planning_pb2.PLAN_STATUS_OK, answer.reason
    assert answer.HasField("trajectory") and not answer.HasField("best_attempt")
    assert position_at(answer.trajectory, 4.0) == pytest.approx((2, 0, 1), abs=1e-6)
    # Freeing the goal velocity changes the optimum (rest to rest fixes it to 0).
    fixed = client.plan(rest_to_rest_request())
    assert list(answer.trajectory.segments[0].x) != pytest.approx(list(fixed.trajectory.segments[0].x))


def test_infeasible_plan_has_best_attempt_not_trajectory(client):
    request = rest_to_rest_request()
    # 2 m in 4 s cannot stay under 0.1 m/s.
    request.limits.max_horizontal_speed_m_per_s = 0.1
    answer = client.plan(request)
    assert answer.status == planning_pb2.PLAN_STATUS_INFEASIBLE
    assert answer.reason
    assert not answer.HasField("trajectory"), "a non-OK answer must not carry a trajectory"
    assert answer.HasField("best_attempt") and answer.best_attempt.segments
    assert answer.violations
    for v in answer.violations:
        member = v.WhichOneof("excess_amount")
        assert member in (None, EXCESS_MEMBER[v.kind]), (v.kind, member)
    speed = [v for v in answer.violations if v.kind == planning_pb2.CONSTRAINT_KIND_HORIZONTAL_SPEED]
    assert speed and speed[0].excess_m_per_s > 0
