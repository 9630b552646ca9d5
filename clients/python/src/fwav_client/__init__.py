"""Python client for the fwav.v1 gRPC API.

- :class:`FwavClient`: one channel to a ``fwav serve`` with helpers
  (``server_info``, ``supports``, ``health``, ``plan``,
  ``plan_with_solve_time``, ``evaluate_flatness``, ``stream_flatness``,
  ``collect_flatness``, ``simulate_flight``,
  ``simulate_flight_with_wall_time``, ``stream_simulation``,
  ``collect_simulation``, ``evaluate_tracking``, ``track_control``) and the
  raw generated stubs.
- :class:`ControlSession` (command ids and their ``ActionResult`` s),
  :class:`SampleStream` (samples across chunks, then the summary),
  :class:`FwavRpcError` (code, ``ErrorInfo`` reason/domain/metadata,
  BadRequest field violations).
- :mod:`fwav_client.v1`: the generated messages and stubs (grpcio-tools),
  e.g. ``fwav_client.v1.planning_pb2.PlanTrajectoryRequest``.

Example::

    from fwav_client import FwavClient, vec3
    from fwav_client.v1 import planning_pb2 as planning

    with FwavClient.connect("127.0.0.1:50051") as client:
        print(client.server_info().server_version, client.health())
        answer = client.plan(
            start=planning.BoundaryState(position_m=vec3(0, 0, 1)),
            goal=planning.BoundaryState(position_m=vec3(2, 0, 1)),
            segment_durations_s=[4.0],
        )
"""

from fwav_client.client import (
    ALL_RPCS,
    ERROR_DOMAIN,
    SERVICES,
    SOLVE_TIME_HEADER,
    WALL_TIME_HEADER,
    ControlSession,
    FieldViolation,
    FwavClient,
    FwavRpcError,
    IncompleteStreamError,
    SampleStream,
    SessionEnded,
    trajectory_from_json,
    vec3,
)

__version__ = "0.1.0"

__all__ = [
    "ALL_RPCS",
    "ERROR_DOMAIN",
    "SERVICES",
    "SOLVE_TIME_HEADER",
    "WALL_TIME_HEADER",
    "ControlSession",
    "FieldViolation",
    "FwavClient",
    "FwavRpcError",
    "IncompleteStreamError",
    "SampleStream",
    "SessionEnded",
    "trajectory_from_json",
    "vec3",
]
