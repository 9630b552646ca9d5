"""A small hand-written convenience layer over the generated fwav.v1 stubs.

Principal types: :class:`FwavClient` (one channel, every service),
:class:`ControlSession` (a TrackControl stream in lock step: one state out,
one command back) and :class:`FwavRpcError` (a failed call with its gRPC code
and the ``google.rpc.BadRequest`` field violations the server attached).

Units are SI and frames follow the API (inertial z up); see
``proto/fwav/v1/common.proto``.
"""

from __future__ import annotations

import json
import queue
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Optional, Sequence, Tuple, Union

import grpc
from google.protobuf import json_format
from google.rpc import error_details_pb2, status_pb2
from grpc_health.v1 import health_pb2, health_pb2_grpc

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

#: Fully qualified names of every RPC of the v1 API (as in
#: ``GetServerInfoResponse.implemented_rpcs``).
ALL_RPCS = (
    "fwav.v1.PlanningService/PlanTrajectory",
    "fwav.v1.FlatnessService/EvaluateFlatness",
    "fwav.v1.ControlService/TrackControl",
    "fwav.v1.SimulationService/SimulateFlight",
    "fwav.v1.EvaluationService/EvaluateTracking",
    "fwav.v1.InfoService/GetServerInfo",
)

#: gRPC service names the server reports in grpc.health.v1.
SOLVE_TIME_HEADER = "fwav-solve-time-s"
"""Response header of ``PlanTrajectory`` with the server's solve time in s
(the answer itself is byte-identical for the same request, so the time
travels beside it)."""

SERVICES = (
    "fwav.v1.PlanningService",
    "fwav.v1.FlatnessService",
    "fwav.v1.ControlService",
    "fwav.v1.SimulationService",
    "fwav.v1.EvaluationService",
    "fwav.v1.InfoService",
)

_DETAILS_KEY = "grpc-status-details-bin"


@dataclass
class FieldViolation:
    """One ``google.rpc.BadRequest.FieldViolation``: the request field path
    (e.g. ``segment_durations_s[0]``) and what is wrong with it."""

    field: str
    description: str


class FwavRpcError(Exception):
    """A failed fwav call.

    Attributes:
        code: the gRPC status code.
        message: the status message.
        field_violations: the BadRequest field violations decoded from the
            ``grpc-status-details-bin`` trailer (empty when there are none).
        status: the decoded ``google.rpc.Status``, or None without details.
    """

    def __init__(
        self,
        code: grpc.StatusCode,
        message: str,
        field_violations: Sequence[FieldViolation] = (),
        status: Optional[status_pb2.Status] = None,
    ) -> None:
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message
        self.field_violations = list(field_violations)
        self.status = status

    @classmethod
    def from_grpc(cls, err: grpc.RpcError) -> "FwavRpcError":
        """Builds the error from a grpc call error, decoding its rich status."""
        code = err.code() if hasattr(err, "code") else grpc.StatusCode.UNKNOWN
        message = err.details() if hasattr(err, "details") else str(err)
        trailers = err.trailing_metadata() if hasattr(err, "trailing_metadata") else None
        status = None
        violations: list[FieldViolation] = []
        for key, value in trailers or ():
            if key == _DETAILS_KEY:
                status = status_pb2.Status.FromString(value)
                for any_detail in status.details:
                    bad = error_details_pb2.BadRequest()
                    if any_detail.Is(bad.DESCRIPTOR) and any_detail.Unpack(bad):
                        violations.extend(
                            FieldViolation(v.field, v.description) for v in bad.field_violations
                        )
        return cls(code, message or "", violations, status)


class SessionEnded(Exception):
    """The server ended a TrackControl session (its ``SessionEnd`` is in
    :attr:`end`) while the client expected another message."""

    def __init__(self, end: control_pb2.SessionEnd) -> None:
        reason = control_pb2.SessionEndReason.Name(end.reason)
        super().__init__(f"session ended: {reason}: {end.message}")
        self.end = end


def vec3(x: float, y: float, z: float) -> common_pb2.Vector3:
    """A ``Vector3`` (unit and frame are those of the field it goes into)."""
    return common_pb2.Vector3(x=x, y=y, z=z)


def trajectory_from_json(source: Union[str, Mapping[str, Any]]) -> common_pb2.Trajectory:
    """Parses a trajectory in proto3 JSON (a path, a JSON string or a dict),
    e.g. a file of ``shared/data/trajectories``."""
    if isinstance(source, Mapping):
        data = source
    elif source.lstrip().startswith("{"):
        data = json.loads(source)
    else:
        with open(source, encoding="utf-8") as f:
            data = json.load(f)
    return json_format.ParseDict(data, common_pb2.Trajectory())


class ControlSession:
    """One TrackControl stream, used in lock step.

    Opened by :meth:`FwavClient.track_control`, which sends the
    ``SessionStart`` and waits for ``SessionAccepted`` (in :attr:`accepted`).
    :meth:`send_state` sends one ``VehicleState`` and returns the
    ``ActuatorCommand`` that answers it; :meth:`close` half-closes the stream
    and returns the server's ``SessionEnd``. Use it as a context manager.
    Not thread-safe: drive a session from one thread.
    """

    _CLOSE = object()

    def __init__(
        self,
        stub: control_pb2_grpc.ControlServiceStub,
        start: control_pb2.SessionStart,
        timeout_s: Optional[float],
        metadata: Optional[Sequence[tuple[str, str]]] = None,
    ) -> None:
        self._requests: "queue.Queue[object]" = queue.Queue()
        self._closed = False
        self.end: Optional[control_pb2.SessionEnd] = None
        self._requests.put(control_pb2.TrackControlRequest(start=start))
        self._call = stub.TrackControl(self._iter(), timeout=timeout_s, metadata=metadata)
        first = self._next()
        if first.WhichOneof("message") != "accepted":
            self.cancel()
            raise FwavRpcError(
                grpc.StatusCode.INTERNAL,
                f"expected SessionAccepted, got {first.WhichOneof('message')}",
            )
        #: The server's ``SessionAccepted``.
        self.accepted: control_pb2.SessionAccepted = first.accepted

    def _iter(self) -> Iterator[control_pb2.TrackControlRequest]:
        while True:
            item = self._requests.get()
            if item is self._CLOSE:
                return
            yield item  # type: ignore[misc]

    def _next(self) -> control_pb2.TrackControlResponse:
        try:
            return next(self._call)
        except StopIteration:
            self._finish()
            raise FwavRpcError(
                grpc.StatusCode.INTERNAL, "stream closed without a SessionEnd"
            ) from None
        except grpc.RpcError as e:
            self._finish()
            raise FwavRpcError.from_grpc(e) from e

    def _finish(self) -> None:
        # Lets the request iterator (consumed on a grpc thread) return.
        if not self._closed:
            self._closed = True
            self._requests.put(self._CLOSE)

    def send_state(self, state: control_pb2.VehicleState) -> control_pb2.ActuatorCommand:
        """Sends one measured state and returns the command answering it.

        Raises :class:`SessionEnded` if the server ends the session instead,
        and :class:`FwavRpcError` if the stream fails."""
        if self._closed:
            raise RuntimeError("session is closed")
        self._requests.put(control_pb2.TrackControlRequest(state=state))
        msg = self._next()
        kind = msg.WhichOneof("message")
        if kind == "end":
            self.end = msg.end
            self._finish()
            raise SessionEnded(msg.end)
        if kind != "command":
            raise FwavRpcError(grpc.StatusCode.INTERNAL, f"expected a command, got {kind}")
        return msg.command

    def send_action(self, action: "control_pb2.ClientAction.ValueType") -> None:
        """Sends a ``ClientCommand`` (e.g. ``CLIENT_ACTION_BEGIN_TRACKING``);
        it has no direct answer."""
        if self._closed:
            raise RuntimeError("session is closed")
        self._requests.put(
            control_pb2.TrackControlRequest(command=control_pb2.ClientCommand(action=action))
        )

    def close(self) -> Optional[control_pb2.SessionEnd]:
        """Half-closes the stream and returns the server's ``SessionEnd``
        (None if the server ended the stream without one)."""
        if not self._closed:
            self._finish()
            while True:
                try:
                    msg = next(self._call)
                except StopIteration:
                    break
                except grpc.RpcError as e:
                    raise FwavRpcError.from_grpc(e) from e
                if msg.WhichOneof("message") == "end":
                    self.end = msg.end
        return self.end

    def cancel(self) -> None:
        """Cancels the stream at once."""
        self._finish()
        self._call.cancel()

    def __enter__(self) -> "ControlSession":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.cancel()


class FwavClient:
    """A client for every fwav.v1 service over one channel.

    >>> client = FwavClient.connect("127.0.0.1:50051")   # doctest: +SKIP
    >>> client.server_info().api_version                  # doctest: +SKIP
    'fwav.v1'

    The raw generated stubs are attributes (``planning``, ``flatness``,
    ``control``, ``simulation``, ``evaluation``, ``info``, ``health``) for
    anything the helpers do not cover. Every helper raises
    :class:`FwavRpcError` on a failed call.
    """

    def __init__(
        self,
        channel: grpc.Channel,
        *,
        timeout_s: Optional[float] = 60.0,
        metadata: Optional[Sequence[tuple[str, str]]] = None,
    ) -> None:
        self.channel = channel
        self.timeout_s = timeout_s
        self.metadata = list(metadata) if metadata else None
        self.planning = planning_pb2_grpc.PlanningServiceStub(channel)
        self.flatness = flatness_pb2_grpc.FlatnessServiceStub(channel)
        self.control = control_pb2_grpc.ControlServiceStub(channel)
        self.simulation = simulation_pb2_grpc.SimulationServiceStub(channel)
        self.evaluation = evaluation_pb2_grpc.EvaluationServiceStub(channel)
        self.info = info_pb2_grpc.InfoServiceStub(channel)
        self.health_stub = health_pb2_grpc.HealthStub(channel)
        self._info: Optional[info_pb2.GetServerInfoResponse] = None

    @classmethod
    def connect(
        cls,
        target: str = "127.0.0.1:50051",
        *,
        ready_timeout_s: float = 10.0,
        max_message_bytes: int = 64 * 1024 * 1024,
        timeout_s: Optional[float] = 60.0,
        credentials: Optional[grpc.ChannelCredentials] = None,
    ) -> "FwavClient":
        """Opens a channel to ``target`` (``host:port``; plaintext unless
        ``credentials`` are given) and waits until it is ready."""
        options = [
            ("grpc.max_receive_message_length", max_message_bytes),
            ("grpc.max_send_message_length", max_message_bytes),
        ]
        if credentials is None:
            channel = grpc.insecure_channel(target, options=options)
        else:
            channel = grpc.secure_channel(target, credentials, options=options)
        try:
            grpc.channel_ready_future(channel).result(timeout=ready_timeout_s)
        except grpc.FutureTimeoutError:
            channel.close()
            raise FwavRpcError(
                grpc.StatusCode.UNAVAILABLE,
                f"no fwav server reachable at {target} within {ready_timeout_s} s",
            ) from None
        return cls(channel, timeout_s=timeout_s)

    def close(self) -> None:
        """Closes the channel."""
        self.channel.close()

    def __enter__(self) -> "FwavClient":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def _unary(self, method, request):
        try:
            return method(request, timeout=self.timeout_s, metadata=self.metadata)
        except grpc.RpcError as e:
            raise FwavRpcError.from_grpc(e) from e

    # --- info and health ---------------------------------------------------

    def server_info(self, *, refresh: bool = True) -> info_pb2.GetServerInfoResponse:
        """``GetServerInfo``: versions, defaults, limits, implemented RPCs.
        With ``refresh=False`` a cached answer is reused."""
        if refresh or self._info is None:
            self._info = self._unary(self.info.GetServerInfo, info_pb2.GetServerInfoRequest())
        return self._info

    def implements(self, rpc: str) -> bool:
        """Whether the server implements ``rpc`` (a fully qualified name such
        as ``fwav.v1.ControlService/TrackControl``, or just ``TrackControl``)."""
        names = self.server_info(refresh=False).implemented_rpcs
        return any(n == rpc or n.endswith("/" + rpc) for n in names)

    def health(self, service: str = "") -> str:
        """grpc.health.v1 ``Check``; returns the status name (``SERVING``,
        ``NOT_SERVING``, ...). ``service`` empty: the server as a whole."""
        resp = self._unary(self.health_stub.Check, health_pb2.HealthCheckRequest(service=service))
        return health_pb2.HealthCheckResponse.ServingStatus.Name(resp.status)

    # --- the numerical services -------------------------------------------

    def plan(
        self, request: Optional[planning_pb2.PlanTrajectoryRequest] = None, **fields: Any
    ) -> planning_pb2.PlanTrajectoryResponse:
        """``PlanTrajectory``. Pass a request, or its fields as keywords
        (``start=``, ``goal=``, ``waypoints=``, ``segment_durations_s=``, ...).
        An infeasible problem is an answer (``status``), not an error."""
        if request is None:
            request = planning_pb2.PlanTrajectoryRequest(**fields)
        elif fields:
            raise TypeError("give a request or fields, not both")
        return self._unary(self.planning.PlanTrajectory, request)

    def plan_with_solve_time(
        self, request: Optional[planning_pb2.PlanTrajectoryRequest] = None, **fields: Any
    ) -> Tuple[planning_pb2.PlanTrajectoryResponse, Optional[float]]:
        """:meth:`plan`, also returning the server's solve time in s (the
        :data:`SOLVE_TIME_HEADER` response header; ``None`` if the server or
        a proxy did not send it)."""
        if request is None:
            request = planning_pb2.PlanTrajectoryRequest(**fields)
        elif fields:
            raise TypeError("give a request or fields, not both")
        try:
            response, call = self.planning.PlanTrajectory.with_call(
                request, timeout=self.timeout_s, metadata=self.metadata
            )
        except grpc.RpcError as e:
            raise FwavRpcError.from_grpc(e) from e
        seconds = None
        for key, value in call.initial_metadata() or ():
            if key == SOLVE_TIME_HEADER:
                try:
                    seconds = float(value)
                except ValueError:
                    seconds = None
        return response, seconds

    def evaluate_flatness(
        self,
        trajectory: common_pb2.Trajectory,
        rate_hz: float,
        *,
        vehicle: Optional[common_pb2.VehicleParameters] = None,
        start_s: Optional[float] = None,
        end_s: Optional[float] = None,
    ) -> flatness_pb2.EvaluateFlatnessResponse:
        """``EvaluateFlatness``: samples ``trajectory`` at ``rate_hz`` (Hz)
        between ``start_s`` and ``end_s`` (s; default the whole trajectory)."""
        sampling = flatness_pb2.Sampling(rate_hz=rate_hz)
        if start_s is not None:
            sampling.start_s = start_s
        if end_s is not None:
            sampling.end_s = end_s
        request = flatness_pb2.EvaluateFlatnessRequest(trajectory=trajectory, sampling=sampling)
        if vehicle is not None:
            request.vehicle.CopyFrom(vehicle)
        return self._unary(self.flatness.EvaluateFlatness, request)

    def simulate_flight(
        self, request: simulation_pb2.SimulateFlightRequest
    ) -> simulation_pb2.SimulateFlightResponse:
        """``SimulateFlight``."""
        return self._unary(self.simulation.SimulateFlight, request)

    def evaluate_tracking(
        self, request: evaluation_pb2.EvaluateTrackingRequest
    ) -> evaluation_pb2.EvaluateTrackingResponse:
        """``EvaluateTracking``."""
        return self._unary(self.evaluation.EvaluateTracking, request)

    def track_control(
        self,
        start: control_pb2.SessionStart,
        *,
        timeout_s: Optional[float] = None,
    ) -> ControlSession:
        """Opens a ``TrackControl`` session: sends ``start``, waits for
        ``SessionAccepted`` and returns the :class:`ControlSession`.
        ``timeout_s`` bounds the whole session (default: none)."""
        return ControlSession(self.control, start, timeout_s, self.metadata)
