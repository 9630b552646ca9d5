"""StreamFlatness and StreamSimulation through SampleStream: the samples
across chunks equal the unary answer's, then the summary; a stream without
a summary (or with a gap) is an IncompleteStreamError.

The tests against the server need a server with the streaming RPCs (feature
"streaming_answers")."""

import grpc
import pytest

from assertions import assert_invalid_argument
from conftest import hover_trajectory
from fwav_client import IncompleteStreamError, SampleStream, WALL_TIME_HEADER, vec3
from fwav_client.v1 import common_pb2, flatness_pb2, simulation_pb2


def hover_simulation(trace_rate_hz=50.0):
    return simulation_pb2.SimulateFlightRequest(
        trajectory=hover_trajectory(duration_s=1.0),
        stabilise_duration_s=0.5,
        hold_duration_s=0.5,
        initial_position_m=vec3(0, 0, 1),
        origin_policy=common_pb2.ORIGIN_POLICY_ABSOLUTE,
        seed=7,
        trace_rate_hz=trace_rate_hz,
    )


def test_stream_flatness_equals_evaluate_flatness(client):
    traj = hover_trajectory(duration_s=2.0)
    unary = client.evaluate_flatness(traj, 10.0)
    stream = client.stream_flatness(traj, 10.0, samples_per_chunk=4)
    samples = list(stream)
    assert stream.summary is not None
    assert [s.SerializeToString() for s in samples] == [
        s.SerializeToString() for s in unary.samples
    ]
    assert stream.chunk_count >= 6  # 21 samples, at most 4 a chunk
    summary = stream.summary
    assert summary.sample_count == 21 == stream.sample_count
    assert summary.status == unary.status == flatness_pb2.FLATNESS_STATUS_FEASIBLE
    assert summary.reason == unary.reason
    assert summary.feasibility == unary.feasibility


def test_collect_flatness_returns_samples_and_summary(client):
    request = flatness_pb2.EvaluateFlatnessRequest(
        trajectory=hover_trajectory(duration_s=1.0),
        sampling=flatness_pb2.Sampling(rate_hz=20.0),
    )
    samples, summary = client.collect_flatness(request)
    assert [s.time_s for s in samples] == pytest.approx([k / 20 for k in range(21)])
    assert summary.sample_count == len(samples)
    assert summary.status == flatness_pb2.FLATNESS_STATUS_FEASIBLE


def test_stream_flatness_bad_rate_is_invalid_argument(client):
    assert_invalid_argument(
        lambda: client.collect_flatness(hover_trajectory(), 0.0), "rate_hz"
    )


def test_stream_simulation_equals_simulate_flight(client):
    request = hover_simulation()
    unary, _ = client.simulate_flight_with_wall_time(request)
    stream = client.stream_simulation(request, samples_per_chunk=16)
    trace = list(stream)
    assert stream.summary is not None
    assert [s.SerializeToString() for s in trace] == [s.SerializeToString() for s in unary.trace]
    summary = stream.summary
    assert summary.sample_count == len(trace) == len(unary.trace) > 16
    assert stream.chunk_count >= -(-len(trace) // 16)  # at most 16 a chunk
    assert summary.status == unary.status == simulation_pb2.SIMULATION_STATUS_COMPLETED
    assert summary.reason == unary.reason
    assert summary.report == unary.report
    assert summary.stopped_at_s == unary.stopped_at_s
    wall = stream.wall_time_s
    assert wall is not None and 0 <= wall < 60, wall


def test_collect_simulation(client):
    trace, summary = client.collect_simulation(hover_simulation(trace_rate_hz=20.0))
    assert summary.status == simulation_pb2.SIMULATION_STATUS_COMPLETED, summary.reason
    assert summary.sample_count == len(trace) > 0
    times = [s.time_s for s in trace]
    assert times == sorted(times)


def test_simulate_flight_wall_time_header(client):
    answer, seconds = client.simulate_flight_with_wall_time(hover_simulation(trace_rate_hz=0.0))
    assert answer.status == simulation_pb2.SIMULATION_STATUS_COMPLETED, answer.reason
    assert seconds is not None and 0 <= seconds < 60, seconds


# --- client-side checks on a scripted stream ---------------------------------


class ScriptedCall:
    """Stands in for a grpc server-streaming call: yields the messages."""

    def __init__(self, messages, trailers=()):
        self._messages = messages
        self._trailers = trailers

    def __iter__(self):
        return iter(self._messages)

    def initial_metadata(self):
        return ()

    def trailing_metadata(self):
        return self._trailers


def chunk(first, times):
    return flatness_pb2.StreamFlatnessResponse(
        chunk=flatness_pb2.FlatnessChunk(
            first_index=first, samples=[flatness_pb2.FlatnessSample(time_s=t) for t in times]
        )
    )


def summary(count):
    return flatness_pb2.StreamFlatnessResponse(
        summary=flatness_pb2.FlatnessSummary(
            status=flatness_pb2.FLATNESS_STATUS_FEASIBLE, sample_count=count
        )
    )


def flatness_stream(call) -> SampleStream[flatness_pb2.FlatnessSample, flatness_pb2.FlatnessSummary]:
    return SampleStream(call, "StreamFlatness")


def test_samples_across_chunks_then_summary():
    call = ScriptedCall(
        [chunk(0, [0.0, 0.1]), chunk(2, [0.2]), summary(3)], trailers=((WALL_TIME_HEADER, "0.25"),)
    )
    stream = flatness_stream(call)
    samples, s = stream.collect()
    assert [x.time_s for x in samples] == [0.0, 0.1, 0.2]
    assert s.sample_count == 3 and stream.chunk_count == 2
    assert stream.wall_time_s == 0.25


def test_stream_without_summary_is_an_error():
    stream = flatness_stream(ScriptedCall([chunk(0, [0.0, 0.1])]))
    with pytest.raises(IncompleteStreamError) as e:
        stream.collect()
    assert "without a summary" in str(e.value)
    assert e.value.code == grpc.StatusCode.INTERNAL
    assert stream.summary is None and stream.sample_count == 2


def test_stream_with_a_gap_is_an_error():
    stream = flatness_stream(ScriptedCall([chunk(0, [0.0]), chunk(2, [0.2]), summary(2)]))
    with pytest.raises(IncompleteStreamError, match="starts at sample 2, expected 1"):
        stream.collect()


def test_summary_count_must_match():
    stream = flatness_stream(ScriptedCall([chunk(0, [0.0]), summary(5)]))
    with pytest.raises(IncompleteStreamError, match="counts 5 samples, 1 were received"):
        list(stream)
