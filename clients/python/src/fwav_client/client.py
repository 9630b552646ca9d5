"""A small hand-written convenience layer over the generated fwav.v1 stubs.

Principal types: :class:`FwavClient` (one channel, every service),
:class:`ControlSession` (a TrackControl stream in lock step: one state out,
one command back; client commands carry ids and their ``ActionResult``
acknowledgements are kept), :class:`SampleStream` (the samples of a
StreamFlatness or StreamSimulation call across its chunks, then its summary)
and :class:`FwavRpcError` (a failed call with its gRPC code, the
``google.rpc.ErrorInfo`` reason and the ``google.rpc.BadRequest`` field
violations the server attached).

Units are SI and frames follow the API (inertial z up); see
``proto/fwav/v1/common.proto``.
"""

from __future__ import annotations

import json
import queue
from dataclasses import dataclass
from types import TracebackType
from typing import (
    Any,
    Dict,
    Generic,
    Iterable,
    Iterator,
    List,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    TypeVar,
    Union,
    cast,
)

import grpc
from google.protobuf import json_format
from google.protobuf.descriptor import ServiceDescriptor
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
    fleet_pb2,
    fleet_pb2_grpc,
    info_pb2,
    info_pb2_grpc,
    planning_pb2,
    planning_pb2_grpc,
    simulation_pb2,
    simulation_pb2_grpc,
)

#: The generated modules of the v1 files, in the order the API declares
#: them (common, planning, flatness, control, simulation, evaluation, fleet,
#: info):
#: :data:`ALL_RPCS` and :data:`SERVICES` are read from their descriptors.
_PROTO_MODULES = (
    common_pb2,
    planning_pb2,
    flatness_pb2,
    control_pb2,
    simulation_pb2,
    evaluation_pb2,
    fleet_pb2,
    info_pb2,
)


def _service_descriptors() -> Tuple[ServiceDescriptor, ...]:
    """The services of :data:`_PROTO_MODULES`, in declaration order."""
    return tuple(
        s
        for m in _PROTO_MODULES
        for s in sorted(m.DESCRIPTOR.services_by_name.values(), key=lambda s: s.index)
    )


#: Fully qualified names of every RPC of the v1 API, as in
#: ``GetServerInfoResponse.implemented_rpcs``
#: (``"fwav.v1.PlanningService/PlanTrajectory"``, ...): from the generated
#: descriptors, in declaration order (file, service, method).
ALL_RPCS: Tuple[str, ...] = tuple(
    f"{s.full_name}/{m.name}" for s in _service_descriptors() for m in s.methods
)

SOLVE_TIME_HEADER = "fwav-solve-time-s"
"""Response header of ``PlanTrajectory`` with the server's solve time in s
(the answer itself is byte-identical for the same request, so the time
travels beside it)."""

WALL_TIME_HEADER = "fwav-wall-time-s"
"""Response header of ``SimulateFlight`` (a trailer of ``StreamSimulation``)
with the wall-clock time of the simulation in s."""

ERROR_DOMAIN = "fwav.v1"
"""``google.rpc.ErrorInfo.domain`` of every error the fwav server sends."""

#: gRPC service names the server reports in grpc.health.v1
#: (``"fwav.v1.PlanningService"``, ...): from the generated descriptors, in
#: declaration order.
SERVICES: Tuple[str, ...] = tuple(s.full_name for s in _service_descriptors())

_DETAILS_KEY = "grpc-status-details-bin"

#: Call metadata as grpc takes it: ``(key, value)`` pairs, ``bytes`` values
#: for ``-bin`` keys.
Metadata = Tuple[Tuple[str, Union[str, bytes]], ...]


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
        error_info: the decoded ``google.rpc.ErrorInfo``, or None.
        reason: ``error_info.reason`` (e.g. ``"INVALID_FIELD"``, the name of
            an ``ErrorReason`` value without its prefix); "" without one.
        domain: ``error_info.domain`` (``"fwav.v1"`` from a fwav server); ""
            without one.
        metadata: ``error_info.metadata`` as a dict (e.g. ``{"features":
            "a,b"}`` for ``UNKNOWN_FEATURE``); empty without one.
    """

    def __init__(
        self,
        code: grpc.StatusCode,
        message: str,
        field_violations: Sequence[FieldViolation] = (),
        status: Optional[status_pb2.Status] = None,
        error_info: Optional[error_details_pb2.ErrorInfo] = None,
    ) -> None:
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message
        self.field_violations = list(field_violations)
        self.status = status
        self.error_info = error_info
        self.reason: str = error_info.reason if error_info is not None else ""
        self.domain: str = error_info.domain if error_info is not None else ""
        self.metadata: Dict[str, str] = dict(error_info.metadata) if error_info is not None else {}

    @property
    def error_reason(self) -> common_pb2.ErrorReason:
        """:attr:`reason` as an ``ErrorReason`` enum value; ``ERROR_REASON_UNSPECIFIED``
        when there is none, it is not of the fwav.v1 domain, or it is a
        reason this client does not know (enums are open: branch on
        :attr:`code` then)."""
        if self.domain != ERROR_DOMAIN or not self.reason:
            return common_pb2.ERROR_REASON_UNSPECIFIED
        try:
            # Value() gives the number; the stubs type the constants
            # (ERROR_REASON_...) as ErrorReason, the int subclass they stand for.
            number = common_pb2.ErrorReason.Value("ERROR_REASON_" + self.reason)
            return cast(common_pb2.ErrorReason, number)
        except ValueError:
            return common_pb2.ERROR_REASON_UNSPECIFIED

    @classmethod
    def from_status(
        cls, code: grpc.StatusCode, message: str, status: Optional[status_pb2.Status]
    ) -> "FwavRpcError":
        """Builds the error from a code, a message and a decoded
        ``google.rpc.Status`` (its BadRequest and ErrorInfo details)."""
        violations: List[FieldViolation] = []
        error_info: Optional[error_details_pb2.ErrorInfo] = None
        for any_detail in status.details if status is not None else ():
            # Unpack is False (and leaves the message empty) for another type.
            bad = error_details_pb2.BadRequest()
            info = error_details_pb2.ErrorInfo()
            if any_detail.Unpack(bad):
                violations.extend(
                    FieldViolation(v.field, v.description) for v in bad.field_violations
                )
            elif any_detail.Unpack(info):
                if error_info is None:
                    error_info = info
        return cls(code, message, violations, status, error_info)

    @classmethod
    def from_grpc(cls, err: grpc.RpcError) -> "FwavRpcError":
        """Builds the error from a grpc call error, decoding its rich status
        (``grpc-status-details-bin``: BadRequest, ErrorInfo)."""
        # grpc.RpcError itself has none of these methods; the errors grpc
        # raises (grpc.Call) have them all.
        code = err.code() if hasattr(err, "code") else grpc.StatusCode.UNKNOWN
        message = err.details() if hasattr(err, "details") else str(err)
        # types-grpcio types RpcError.trailing_metadata() as objects with
        # .key/.value; grpc returns (key, value) tuples, as it does (and the
        # stubs say) for grpc.Call.trailing_metadata().
        trailers: Optional[Metadata] = (
            err.trailing_metadata()  # type: ignore[assignment]
            if hasattr(err, "trailing_metadata")
            else None
        )
        status = None
        for key, value in trailers or ():
            if key == _DETAILS_KEY and isinstance(value, bytes):
                status = status_pb2.Status.FromString(value)
        return cls.from_status(code, message or "", status)


class IncompleteStreamError(FwavRpcError):
    """A StreamFlatness or StreamSimulation call ended (with status OK)
    without its summary, or its chunks did not follow each other (a gap in
    ``first_index``, or a summary whose ``sample_count`` differs from the
    samples received): the samples are not the whole answer. Its code is
    ``INTERNAL``."""

    def __init__(self, message: str) -> None:
        super().__init__(grpc.StatusCode.INTERNAL, message)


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
    data: Dict[str, Any]
    if isinstance(source, Mapping):
        data = dict(source)
    elif source.lstrip().startswith("{"):
        data = json.loads(source)
    else:
        with open(source, encoding="utf-8") as f:
            data = json.load(f)
    return json_format.ParseDict(data, common_pb2.Trajectory())


SampleT = TypeVar("SampleT")
SummaryT = TypeVar("SummaryT")
RequestT = TypeVar("RequestT")
ResponseT = TypeVar("ResponseT")


class SampleStream(Generic[SampleT, SummaryT], Iterator[SampleT]):
    """The samples of a server stream of chunks followed by one summary
    (``StreamFlatness``: ``FlatnessSample`` then ``FlatnessSummary``;
    ``StreamSimulation``: ``TraceSample`` then ``SimulationSummary``).

    Iterate it for the samples in time order, across chunks; once the
    iteration is over, :attr:`summary` holds the summary. :meth:`collect`
    does both. A stream that ends without a summary, or whose chunks leave a
    gap, raises :class:`IncompleteStreamError`; a failed call raises
    :class:`FwavRpcError`. Made by :meth:`FwavClient.stream_flatness` and
    :meth:`FwavClient.stream_simulation`.
    """

    def __init__(self, call: Any, rpc: str) -> None:
        self._call = call
        self._rpc = rpc
        self._gen = self._samples()
        #: The summary, once the stream is over (None before).
        self.summary: Optional[SummaryT] = None
        #: Samples received so far.
        self.sample_count = 0
        #: Chunks received so far.
        self.chunk_count = 0

    def __iter__(self) -> "SampleStream[SampleT, SummaryT]":
        return self

    def __next__(self) -> SampleT:
        return next(self._gen)

    def _samples(self) -> Iterator[SampleT]:
        try:
            for msg in self._call:
                kind = msg.WhichOneof("message")
                if self.summary is not None:
                    raise IncompleteStreamError(f"{self._rpc}: a {kind} after the summary")
                if kind == "chunk":
                    chunk = msg.chunk
                    if chunk.first_index != self.sample_count:
                        raise IncompleteStreamError(
                            f"{self._rpc}: chunk {self.chunk_count} starts at sample "
                            f"{chunk.first_index}, expected {self.sample_count}"
                        )
                    self.chunk_count += 1
                    for sample in chunk.samples:
                        self.sample_count += 1
                        yield sample
                elif kind == "summary":
                    self.summary = msg.summary
                # Anything else is a newer server's message: ignored.
        except grpc.RpcError as e:
            raise FwavRpcError.from_grpc(e) from e
        if self.summary is None:
            raise IncompleteStreamError(
                f"{self._rpc}: the stream ended after {self.sample_count} samples "
                f"in {self.chunk_count} chunks without a summary"
            )
        count = getattr(self.summary, "sample_count")
        if count != self.sample_count:
            raise IncompleteStreamError(
                f"{self._rpc}: the summary counts {count} samples, "
                f"{self.sample_count} were received"
            )

    def collect(self) -> Tuple[List[SampleT], SummaryT]:
        """Reads the rest of the stream: the samples not yet iterated and the
        summary."""
        samples = list(self)
        assert self.summary is not None  # _samples raises otherwise
        return samples, self.summary

    @property
    def wall_time_s(self) -> Optional[float]:
        """The :data:`WALL_TIME_HEADER` header or trailer in s, once the
        stream is over (None if the server or a proxy did not send it)."""
        found = None
        for getter in ("initial_metadata", "trailing_metadata"):
            fn = getattr(self._call, getter, None)
            for key, value in (fn() if fn is not None else None) or ():
                if key == WALL_TIME_HEADER:
                    found = _parse_seconds(value)
        return found

    def cancel(self) -> None:
        """Cancels the call (the remaining samples are not read)."""
        cancel = getattr(self._call, "cancel", None)
        if cancel is not None:
            cancel()


def _parse_seconds(value: Union[str, bytes]) -> Optional[float]:
    try:
        return float(value)
    except ValueError:
        return None


class ControlSession:
    """One TrackControl stream, used in lock step.

    Opened by :meth:`FwavClient.track_control`, which sends the
    ``SessionStart`` and waits for ``SessionAccepted`` (in :attr:`accepted`).
    :meth:`send_state` sends one ``VehicleState`` and returns the
    ``ActuatorCommand`` that answers it; :meth:`close` half-closes the stream
    and returns the server's ``SessionEnd``. Use it as a context manager.
    Not thread-safe: drive a session from one thread.

    Client commands: :meth:`send_action` gives each ``ClientCommand`` a
    ``command_id`` (1, 2, 3, ... unless one is given) and returns it. The
    server acknowledges each with an ``ActionResult`` in the next message it
    sends: the command answering the next state, or the ``SessionEnd``. The
    session keeps every ``ActionResult`` it receives: :meth:`action_result`
    looks one up by id, :attr:`action_results` lists them in arrival order,
    :attr:`pending_actions` the ids not acknowledged yet.
    """

    def __init__(
        self,
        stub: control_pb2_grpc.ControlServiceStub,
        start: control_pb2.SessionStart,
        timeout_s: Optional[float],
        metadata: Optional[Metadata] = None,
    ) -> None:
        # The requests to send, then None: the end of the stream.
        self._requests: "queue.Queue[Optional[control_pb2.TrackControlRequest]]" = queue.Queue()
        self._closed = False
        self._last_command_id = 0
        self._pending: Dict[int, control_pb2.ClientAction] = {}
        self._results: Dict[int, control_pb2.ActionResult] = {}
        #: Every ``ActionResult`` received, in arrival order.
        self.action_results: List[control_pb2.ActionResult] = []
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

    @property
    def supported_features(self) -> List[str]:
        """The features the server supports (``SessionAccepted.supported_features``)."""
        return list(self.accepted.supported_features)

    def _iter(self) -> Iterator[control_pb2.TrackControlRequest]:
        while True:
            item = self._requests.get()
            if item is None:
                return
            yield item

    def _next(self) -> control_pb2.TrackControlResponse:
        try:
            msg = next(self._call)
        except StopIteration:
            self._finish()
            raise FwavRpcError(
                grpc.StatusCode.INTERNAL, "stream closed without a SessionEnd"
            ) from None
        except grpc.RpcError as e:
            self._finish()
            raise FwavRpcError.from_grpc(e) from e
        self._record(msg)
        return msg

    def _record(self, msg: control_pb2.TrackControlResponse) -> None:
        kind = msg.WhichOneof("message")
        if kind == "command":
            results: Iterable[control_pb2.ActionResult] = msg.command.action_results
        elif kind == "end":
            results = msg.end.action_results
        else:
            return
        for r in results:
            self.action_results.append(r)
            self._results[r.command_id] = r
            self._pending.pop(r.command_id, None)

    def _finish(self) -> None:
        # Lets the request iterator (consumed on a grpc thread) return.
        if not self._closed:
            self._closed = True
            self._requests.put(None)

    def send_state(self, state: control_pb2.VehicleState) -> control_pb2.ActuatorCommand:
        """Sends one measured state and returns the command answering it
        (its ``action_results`` acknowledge the actions sent since the
        previous state; they are also kept, see :meth:`action_result`).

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

    def send_action(
        self,
        action: control_pb2.ClientAction,
        *,
        command_id: Optional[int] = None,
    ) -> int:
        """Sends a ``ClientCommand`` (e.g. ``CLIENT_ACTION_BEGIN_TRACKING``)
        and returns its ``command_id``: ``command_id`` if given, else the
        next of 1, 2, 3, ... Its ``ActionResult`` comes with the next
        command (or the ``SessionEnd``): see :meth:`action_result`."""
        if self._closed:
            raise RuntimeError("session is closed")
        if command_id is None:
            self._last_command_id += 1
            command_id = self._last_command_id
        elif command_id < 0 or command_id >= 1 << 64:
            raise ValueError(f"command_id {command_id} is not a uint64")
        self._pending[command_id] = action
        self._requests.put(
            control_pb2.TrackControlRequest(
                command=control_pb2.ClientCommand(action=action, command_id=command_id)
            )
        )
        return command_id

    def action_result(self, command_id: int) -> Optional[control_pb2.ActionResult]:
        """The ``ActionResult`` acknowledging ``command_id`` (the latest, if
        the id was reused), or None if it has not arrived (yet)."""
        return self._results.get(command_id)

    @property
    def pending_actions(self) -> List[int]:
        """Ids of the commands sent and not acknowledged yet, in send order."""
        return list(self._pending)

    def close(self) -> Optional[control_pb2.SessionEnd]:
        """Half-closes the stream and returns the server's ``SessionEnd``
        (None if the server ended the stream without one); its
        ``action_results`` are kept too."""
        if not self._closed:
            self._finish()
            while True:
                try:
                    msg = next(self._call)
                except StopIteration:
                    break
                except grpc.RpcError as e:
                    raise FwavRpcError.from_grpc(e) from e
                self._record(msg)
                if msg.WhichOneof("message") == "end":
                    self.end = msg.end
        return self.end

    def cancel(self) -> None:
        """Cancels the stream at once."""
        self._finish()
        self._call.cancel()

    def __enter__(self) -> "ControlSession":
        return self

    def __exit__(
        self,
        exc_type: Optional[type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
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
    ``control``, ``simulation``, ``evaluation``, ``fleet``, ``info``, ``health``) for
    anything the helpers do not cover. Every helper raises
    :class:`FwavRpcError` on a failed call.
    """

    def __init__(
        self,
        channel: grpc.Channel,
        *,
        timeout_s: Optional[float] = 60.0,
        metadata: Optional[Sequence[Tuple[str, Union[str, bytes]]]] = None,
    ) -> None:
        self.channel = channel
        self.timeout_s = timeout_s
        #: Sent with every call (None: nothing).
        self.metadata: Optional[Metadata] = tuple(metadata) if metadata else None
        self.planning = planning_pb2_grpc.PlanningServiceStub(channel)
        self.flatness = flatness_pb2_grpc.FlatnessServiceStub(channel)
        self.control = control_pb2_grpc.ControlServiceStub(channel)
        self.simulation = simulation_pb2_grpc.SimulationServiceStub(channel)
        self.evaluation = evaluation_pb2_grpc.EvaluationServiceStub(channel)
        self.fleet = fleet_pb2_grpc.FleetServiceStub(channel)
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

    def __exit__(
        self,
        exc_type: Optional[type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> None:
        self.close()

    def _unary(
        self, method: grpc.UnaryUnaryMultiCallable[RequestT, ResponseT], request: RequestT
    ) -> ResponseT:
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

    def supports(self, feature: str) -> bool:
        """Whether the server lists ``feature`` (e.g. ``"action_ack"``) in
        ``GetServerInfo.supported_features`` (asked once, then cached)."""
        return feature in self.server_info(refresh=False).supported_features

    def health(self, service: str = "") -> str:
        """grpc.health.v1 ``Check``; returns the status name (``SERVING``,
        ``NOT_SERVING``, ...). ``service`` empty: the server as a whole."""
        # types-grpcio-health-checking declares HealthStub without its methods.
        check: grpc.UnaryUnaryMultiCallable[
            health_pb2.HealthCheckRequest, health_pb2.HealthCheckResponse
        ] = self.health_stub.Check  # type: ignore[attr-defined]
        resp = self._unary(check, health_pb2.HealthCheckRequest(service=service))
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
        return response, _header_seconds(call, SOLVE_TIME_HEADER)

    @staticmethod
    def _flatness_request(
        trajectory: Union[common_pb2.Trajectory, flatness_pb2.EvaluateFlatnessRequest],
        rate_hz: Optional[float],
        vehicle: Optional[common_pb2.VehicleParameters],
        start_s: Optional[float],
        end_s: Optional[float],
    ) -> flatness_pb2.EvaluateFlatnessRequest:
        if isinstance(trajectory, flatness_pb2.EvaluateFlatnessRequest):
            if rate_hz is not None or vehicle is not None or start_s is not None or end_s is not None:
                raise TypeError("give a request or its parts, not both")
            return trajectory
        if rate_hz is None:
            raise TypeError("rate_hz is required with a trajectory")
        sampling = flatness_pb2.Sampling(rate_hz=rate_hz)
        if start_s is not None:
            sampling.start_s = start_s
        if end_s is not None:
            sampling.end_s = end_s
        request = flatness_pb2.EvaluateFlatnessRequest(trajectory=trajectory, sampling=sampling)
        if vehicle is not None:
            request.vehicle.CopyFrom(vehicle)
        return request

    def evaluate_flatness(
        self,
        trajectory: Union[common_pb2.Trajectory, flatness_pb2.EvaluateFlatnessRequest],
        rate_hz: Optional[float] = None,
        *,
        vehicle: Optional[common_pb2.VehicleParameters] = None,
        start_s: Optional[float] = None,
        end_s: Optional[float] = None,
    ) -> flatness_pb2.EvaluateFlatnessResponse:
        """``EvaluateFlatness``: samples ``trajectory`` at ``rate_hz`` (Hz)
        between ``start_s`` and ``end_s`` (s; default the whole trajectory).
        Or pass a whole ``EvaluateFlatnessRequest``. The outcome is
        ``status`` (``FLATNESS_STATUS_FEASIBLE`` or ``_INFEASIBLE``)."""
        request = self._flatness_request(trajectory, rate_hz, vehicle, start_s, end_s)
        return self._unary(self.flatness.EvaluateFlatness, request)

    def stream_flatness(
        self,
        trajectory: Union[common_pb2.Trajectory, flatness_pb2.EvaluateFlatnessRequest],
        rate_hz: Optional[float] = None,
        *,
        vehicle: Optional[common_pb2.VehicleParameters] = None,
        start_s: Optional[float] = None,
        end_s: Optional[float] = None,
        samples_per_chunk: Optional[int] = None,
    ) -> "SampleStream[flatness_pb2.FlatnessSample, flatness_pb2.FlatnessSummary]":
        """``StreamFlatness`` (for more samples than one ``EvaluateFlatness``
        answer holds): the same arguments as :meth:`evaluate_flatness`.
        Returns a :class:`SampleStream`: iterate it for the
        ``FlatnessSample`` s, then read its ``summary``
        (``FlatnessSummary``), or call ``collect()`` for both. The call's
        deadline is the client's ``timeout_s`` for the whole stream."""
        request = flatness_pb2.StreamFlatnessRequest(
            request=self._flatness_request(trajectory, rate_hz, vehicle, start_s, end_s)
        )
        if samples_per_chunk is not None:
            request.samples_per_chunk = samples_per_chunk
        call = self.flatness.StreamFlatness(request, timeout=self.timeout_s, metadata=self.metadata)
        return SampleStream(call, "StreamFlatness")

    def collect_flatness(
        self, *args: Any, **kwargs: Any
    ) -> Tuple[List[flatness_pb2.FlatnessSample], flatness_pb2.FlatnessSummary]:
        """:meth:`stream_flatness` read to its end: ``(samples, summary)``."""
        return self.stream_flatness(*args, **kwargs).collect()

    def simulate_flight(
        self, request: simulation_pb2.SimulateFlightRequest
    ) -> simulation_pb2.SimulateFlightResponse:
        """``SimulateFlight``. The outcome is ``status``
        (``SIMULATION_STATUS_COMPLETED`` or ``_DIVERGED``)."""
        return self._unary(self.simulation.SimulateFlight, request)

    def simulate_flight_with_wall_time(
        self, request: simulation_pb2.SimulateFlightRequest
    ) -> Tuple[simulation_pb2.SimulateFlightResponse, Optional[float]]:
        """:meth:`simulate_flight`, also returning the simulation's wall-clock
        time in s (the :data:`WALL_TIME_HEADER` response header; ``None`` if
        it is missing)."""
        try:
            response, call = self.simulation.SimulateFlight.with_call(
                request, timeout=self.timeout_s, metadata=self.metadata
            )
        except grpc.RpcError as e:
            raise FwavRpcError.from_grpc(e) from e
        return response, _header_seconds(call, WALL_TIME_HEADER)

    def stream_simulation(
        self,
        request: simulation_pb2.SimulateFlightRequest,
        *,
        samples_per_chunk: Optional[int] = None,
    ) -> "SampleStream[simulation_pb2.TraceSample, simulation_pb2.SimulationSummary]":
        """``StreamSimulation`` (``request.trace_rate_hz`` > 0): a
        :class:`SampleStream` of the ``TraceSample`` s, then its ``summary``
        (``SimulationSummary``); ``wall_time_s`` once it is over."""
        streamed = simulation_pb2.StreamSimulationRequest(request=request)
        if samples_per_chunk is not None:
            streamed.samples_per_chunk = samples_per_chunk
        call = self.simulation.StreamSimulation(
            streamed, timeout=self.timeout_s, metadata=self.metadata
        )
        return SampleStream(call, "StreamSimulation")

    def collect_simulation(
        self,
        request: simulation_pb2.SimulateFlightRequest,
        *,
        samples_per_chunk: Optional[int] = None,
    ) -> Tuple[List[simulation_pb2.TraceSample], simulation_pb2.SimulationSummary]:
        """:meth:`stream_simulation` read to its end: ``(trace, summary)``."""
        return self.stream_simulation(request, samples_per_chunk=samples_per_chunk).collect()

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
        required_features: Iterable[str] = (),
    ) -> ControlSession:
        """Opens a ``TrackControl`` session: sends ``start``, waits for
        ``SessionAccepted`` and returns the :class:`ControlSession`.
        ``timeout_s`` bounds the whole session (default: none).
        ``required_features`` (e.g. ``["action_ack"]``) are added to
        ``start.required_features`` (``start`` itself is not changed): a
        server that does not know one refuses the session with
        ``INVALID_ARGUMENT``, ``FwavRpcError.reason`` ``"UNKNOWN_FEATURE"``
        and the names in ``metadata["features"]``."""
        extra = [f for f in required_features if f not in start.required_features]
        if extra:
            merged = control_pb2.SessionStart()
            merged.CopyFrom(start)
            merged.required_features.extend(dict.fromkeys(extra))
            start = merged
        return ControlSession(self.control, start, timeout_s, self.metadata)


def _header_seconds(call: Any, name: str) -> Optional[float]:
    """A seconds-valued response header of a finished unary call."""
    seconds = None
    for key, value in call.initial_metadata() or ():
        if key == name:
            seconds = _parse_seconds(value)
    return seconds
