/**
 * TypeScript client for the fwav.v1 gRPC API (Node.js, @grpc/grpc-js).
 *
 * - {@link FwavClient}: one channel with a client for every service, plus
 *   promise helpers (`serverInfo`, `health`, `plan`, `evaluateFlatness`,
 *   `simulateFlight`, `evaluateTracking`, `trackControl`).
 * - {@link ControlSession}: a TrackControl stream in lock step (one state
 *   out, the command answering it back).
 * - {@link FwavRpcError}: a failed call with its gRPC code and the
 *   `google.rpc.BadRequest` field violations from `grpc-status-details-bin`.
 * - The generated messages, as namespaces: `common`, `planning`, `flatness`,
 *   `control`, `simulation`, `evaluation`, `info`, `health`.
 *
 * Units are SI and frames follow the API (inertial z up); see
 * proto/fwav/v1/common.proto.
 */

import * as grpc from "@grpc/grpc-js";

import * as common from "./gen/fwav/v1/common";
import * as control from "./gen/fwav/v1/control";
import * as evaluation from "./gen/fwav/v1/evaluation";
import * as flatness from "./gen/fwav/v1/flatness";
import * as info from "./gen/fwav/v1/info";
import * as planning from "./gen/fwav/v1/planning";
import * as simulation from "./gen/fwav/v1/simulation";
import * as health from "./gen/health/v1/health";
import { BadRequest } from "./gen/google/rpc/error_details";
import { Status } from "./gen/google/rpc/status";

export { common, control, evaluation, flatness, health, info, planning, simulation };

/** Fully qualified names of every RPC of the v1 API (as in `implementedRpcs`). */
export const ALL_RPCS = [
  "fwav.v1.PlanningService/PlanTrajectory",
  "fwav.v1.FlatnessService/EvaluateFlatness",
  "fwav.v1.ControlService/TrackControl",
  "fwav.v1.SimulationService/SimulateFlight",
  "fwav.v1.EvaluationService/EvaluateTracking",
  "fwav.v1.InfoService/GetServerInfo",
] as const;

/** gRPC service names the server reports in grpc.health.v1. */
export const SERVICES = [
  "fwav.v1.PlanningService",
  "fwav.v1.FlatnessService",
  "fwav.v1.ControlService",
  "fwav.v1.SimulationService",
  "fwav.v1.EvaluationService",
  "fwav.v1.InfoService",
] as const;

/** Default message size limit both ways (the server's default max_message_bytes). */
export const MAX_MESSAGE_BYTES = 64 * 1024 * 1024;

/** One `google.rpc.BadRequest.FieldViolation`. */
export interface FieldViolation {
  /** Request field path, e.g. `segment_durations_s[0]`. */
  field: string;
  /** What is wrong with it. */
  description: string;
}

const DETAILS_KEY = "grpc-status-details-bin";
const BAD_REQUEST_URL = "type.googleapis.com/google.rpc.BadRequest";

/** A failed fwav call. */
export class FwavRpcError extends Error {
  /** The gRPC status code. */
  readonly code: grpc.status;
  /** The status message. */
  readonly details: string;
  /** BadRequest field violations (empty when there are none). */
  readonly fieldViolations: FieldViolation[];
  /** The decoded `google.rpc.Status`, when the server sent details. */
  readonly status: Status | undefined;

  constructor(code: grpc.status, details: string, fieldViolations: FieldViolation[] = [], status?: Status) {
    super(`${grpc.status[code] ?? code}: ${details}`);
    this.name = "FwavRpcError";
    this.code = code;
    this.details = details;
    this.fieldViolations = fieldViolations;
    this.status = status;
  }

  /** Builds the error from a grpc-js error, decoding its rich status. */
  static from(err: unknown): FwavRpcError {
    if (err instanceof FwavRpcError) return err;
    const e = err as Partial<grpc.ServiceError>;
    const code = typeof e.code === "number" ? e.code : grpc.status.UNKNOWN;
    const details = e.details ?? (err instanceof Error ? err.message : String(err));
    let status: Status | undefined;
    const violations: FieldViolation[] = [];
    for (const value of e.metadata?.get(DETAILS_KEY) ?? []) {
      if (typeof value === "string") continue;
      status = Status.decode(value);
      for (const any of status.details) {
        if (any.typeUrl === BAD_REQUEST_URL) {
          for (const v of BadRequest.decode(any.value).fieldViolations) {
            violations.push({ field: v.field, description: v.description });
          }
        }
      }
    }
    return new FwavRpcError(code, details, violations, status);
  }
}

/** The server ended a TrackControl session where a command was expected. */
export class SessionEndedError extends Error {
  /** The server's `SessionEnd`. */
  readonly end: control.SessionEnd;
  constructor(end: control.SessionEnd) {
    super(`session ended: ${control.sessionEndReasonToJSON(end.reason)}: ${end.message}`);
    this.name = "SessionEndedError";
    this.end = end;
  }
}

/** A `Vector3` (unit and frame are those of the field it goes into). */
export function vec3(x: number, y: number, z: number): common.Vector3 {
  return { x, y, z };
}

type Callback<Res> = (err: grpc.ServiceError | null, res?: Res) => void;
/**
 * Response header of `PlanTrajectory` with the server's solve time in s (the
 * answer itself is byte-identical for the same request, so the time travels
 * beside it).
 */
export const SOLVE_TIME_HEADER = "fwav-solve-time-s";

type UnaryMethod<Req, Res> = (
  req: Req,
  md: grpc.Metadata,
  opts: Partial<grpc.CallOptions>,
  cb: Callback<Res>,
) => grpc.ClientUnaryCall;

/** Options of {@link FwavClient}. */
export interface FwavClientOptions {
  /** Channel credentials; default plaintext. */
  credentials?: grpc.ChannelCredentials;
  /** Per-call deadline, ms; default 60000. */
  timeoutMs?: number;
  /** Extra grpc-js channel options. */
  channelOptions?: Partial<grpc.ClientOptions>;
}

/**
 * A client for every fwav.v1 service over one channel. The generated
 * clients are public (`planning`, `flatness`, `control`, `simulation`,
 * `evaluation`, `info`, `healthClient`) for anything the helpers skip.
 */
export class FwavClient {
  readonly planning: planning.PlanningServiceClient;
  readonly flatness: flatness.FlatnessServiceClient;
  readonly control: control.ControlServiceClient;
  readonly simulation: simulation.SimulationServiceClient;
  readonly evaluation: evaluation.EvaluationServiceClient;
  readonly info: info.InfoServiceClient;
  readonly healthClient: health.HealthClient;
  readonly timeoutMs: number;
  private cachedInfo: info.GetServerInfoResponse | undefined;

  /** A client for `address` (`host:port`). Connects lazily. */
  constructor(address: string, options: FwavClientOptions = {}) {
    const creds = options.credentials ?? grpc.credentials.createInsecure();
    const channelOptions: Partial<grpc.ClientOptions> = {
      "grpc.max_receive_message_length": MAX_MESSAGE_BYTES,
      "grpc.max_send_message_length": MAX_MESSAGE_BYTES,
      ...options.channelOptions,
    };
    this.timeoutMs = options.timeoutMs ?? 60_000;
    this.info = new info.InfoServiceClient(address, creds, channelOptions);
    // Every service client shares the info client's channel.
    const shared = { ...channelOptions, channelOverride: this.info.getChannel() };
    this.planning = new planning.PlanningServiceClient(address, creds, shared);
    this.flatness = new flatness.FlatnessServiceClient(address, creds, shared);
    this.control = new control.ControlServiceClient(address, creds, shared);
    this.simulation = new simulation.SimulationServiceClient(address, creds, shared);
    this.evaluation = new evaluation.EvaluationServiceClient(address, creds, shared);
    this.healthClient = new health.HealthClient(address, creds, shared);
  }

  /** A client for `address`, once its channel is ready (or rejects after `readyTimeoutMs`). */
  static async connect(address: string, options: FwavClientOptions & { readyTimeoutMs?: number } = {}) {
    const client = new FwavClient(address, options);
    const deadline = Date.now() + (options.readyTimeoutMs ?? 10_000);
    try {
      await new Promise<void>((resolve, reject) =>
        client.info.waitForReady(deadline, (err) => (err ? reject(err) : resolve())),
      );
    } catch (err) {
      client.close();
      throw new FwavRpcError(grpc.status.UNAVAILABLE, `no fwav server reachable at ${address}: ${String(err)}`);
    }
    return client;
  }

  /** Closes the channel. */
  close(): void {
    this.info.close();
  }

  private call<Req, Res>(client: grpc.Client, method: UnaryMethod<Req, Res>, req: Req): Promise<Res> {
    return new Promise((resolve, reject) => {
      const deadline = new Date(Date.now() + this.timeoutMs);
      method.call(client, req, new grpc.Metadata(), { deadline }, (err, res) => {
        if (err) reject(FwavRpcError.from(err));
        else resolve(res as Res);
      });
    });
  }

  /** `GetServerInfo`: versions, defaults, limits, implemented RPCs. */
  async serverInfo(): Promise<info.GetServerInfoResponse> {
    const res = await this.call(
      this.info,
      this.info.getServerInfo as unknown as UnaryMethod<info.GetServerInfoRequest, info.GetServerInfoResponse>,
      info.GetServerInfoRequest.fromPartial({}),
    );
    this.cachedInfo = res;
    return res;
  }

  /**
   * Whether the server lists `rpc` (fully qualified, e.g.
   * `fwav.v1.ControlService/TrackControl`, or just `TrackControl`) in
   * `implementedRpcs`. Asks the server once.
   */
  async implements(rpc: string): Promise<boolean> {
    const i = this.cachedInfo ?? (await this.serverInfo());
    return i.implementedRpcs.some((n) => n === rpc || n.endsWith(`/${rpc}`));
  }

  /** grpc.health.v1 `Check`: the status name (`SERVING`, ...); `service` empty: the whole server. */
  async health(service = ""): Promise<string> {
    const res = await this.call(
      this.healthClient,
      this.healthClient.check as unknown as UnaryMethod<health.HealthCheckRequest, health.HealthCheckResponse>,
      health.HealthCheckRequest.fromPartial({ service }),
    );
    return health.healthCheckResponse_ServingStatusToJSON(res.status);
  }

  /** `PlanTrajectory`. An infeasible problem is an answer (`status`), not an error. */
  plan(request: planning.DeepPartial<planning.PlanTrajectoryRequest>): Promise<planning.PlanTrajectoryResponse> {
    return this.call(
      this.planning,
      this.planning.planTrajectory as unknown as UnaryMethod<
        planning.PlanTrajectoryRequest,
        planning.PlanTrajectoryResponse
      >,
      planning.PlanTrajectoryRequest.fromPartial(request as planning.PlanTrajectoryRequest),
    );
  }

  /**
   * `PlanTrajectory`, also returning the server's solve time in s (the
   * {@link SOLVE_TIME_HEADER} response header; `undefined` if the server or a
   * proxy did not send it). The answer is the same as {@link FwavClient.plan}'s.
   */
  planWithSolveTime(
    request: planning.DeepPartial<planning.PlanTrajectoryRequest>,
  ): Promise<{ response: planning.PlanTrajectoryResponse; solveTimeS: number | undefined }> {
    return new Promise((resolve, reject) => {
      const deadline = new Date(Date.now() + this.timeoutMs);
      let solveTimeS: number | undefined;
      const method = this.planning.planTrajectory as unknown as UnaryMethod<
        planning.PlanTrajectoryRequest,
        planning.PlanTrajectoryResponse
      >;
      const call = method.call(
        this.planning,
        planning.PlanTrajectoryRequest.fromPartial(request as planning.PlanTrajectoryRequest),
        new grpc.Metadata(),
        { deadline },
        (err, res) => {
          if (err) reject(FwavRpcError.from(err));
          else resolve({ response: res as planning.PlanTrajectoryResponse, solveTimeS });
        },
      );
      call.on("metadata", (md: grpc.Metadata) => {
        const v = md.get(SOLVE_TIME_HEADER)[0];
        const x = typeof v === "string" ? Number(v) : NaN;
        solveTimeS = Number.isFinite(x) ? x : undefined;
      });
    });
  }

  /** `EvaluateFlatness`: samples `trajectory` at `rateHz` (Hz). */
  evaluateFlatness(
    request: flatness.DeepPartial<flatness.EvaluateFlatnessRequest>,
  ): Promise<flatness.EvaluateFlatnessResponse> {
    return this.call(
      this.flatness,
      this.flatness.evaluateFlatness as unknown as UnaryMethod<
        flatness.EvaluateFlatnessRequest,
        flatness.EvaluateFlatnessResponse
      >,
      flatness.EvaluateFlatnessRequest.fromPartial(request as flatness.EvaluateFlatnessRequest),
    );
  }

  /** `SimulateFlight`. */
  simulateFlight(
    request: simulation.DeepPartial<simulation.SimulateFlightRequest>,
  ): Promise<simulation.SimulateFlightResponse> {
    return this.call(
      this.simulation,
      this.simulation.simulateFlight as unknown as UnaryMethod<
        simulation.SimulateFlightRequest,
        simulation.SimulateFlightResponse
      >,
      simulation.SimulateFlightRequest.fromPartial(request as simulation.SimulateFlightRequest),
    );
  }

  /** `EvaluateTracking`. */
  evaluateTracking(
    request: evaluation.DeepPartial<evaluation.EvaluateTrackingRequest>,
  ): Promise<evaluation.EvaluateTrackingResponse> {
    return this.call(
      this.evaluation,
      this.evaluation.evaluateTracking as unknown as UnaryMethod<
        evaluation.EvaluateTrackingRequest,
        evaluation.EvaluateTrackingResponse
      >,
      evaluation.EvaluateTrackingRequest.fromPartial(request as evaluation.EvaluateTrackingRequest),
    );
  }

  /**
   * Opens a `TrackControl` session: sends `start`, waits for
   * `SessionAccepted` and resolves to the {@link ControlSession}.
   * `timeoutMs` bounds the whole session (default: none).
   */
  async trackControl(
    start: control.DeepPartial<control.SessionStart>,
    options: { timeoutMs?: number } = {},
  ): Promise<ControlSession> {
    const callOptions: Partial<grpc.CallOptions> = {};
    if (options.timeoutMs !== undefined) callOptions.deadline = new Date(Date.now() + options.timeoutMs);
    const stream = this.control.trackControl(callOptions);
    const session = new ControlSession(stream);
    await session.open(control.SessionStart.fromPartial(start as control.SessionStart));
    return session;
  }
}

/**
 * One TrackControl stream used in lock step. Opened by
 * {@link FwavClient.trackControl}; `accepted` holds the server's
 * `SessionAccepted`.
 */
export class ControlSession {
  /** The server's `SessionAccepted`. */
  accepted: control.SessionAccepted | undefined;
  /** The server's `SessionEnd`, once received. */
  end: control.SessionEnd | undefined;
  private readonly inbox: control.TrackControlResponse[] = [];
  private readonly waiters: Array<{ resolve: (m: control.TrackControlResponse | null) => void; reject: (e: Error) => void }> = [];
  private failure: FwavRpcError | undefined;
  private finished = false;
  private halfClosed = false;

  constructor(private readonly stream: grpc.ClientDuplexStream<control.TrackControlRequest, control.TrackControlResponse>) {
    stream.on("data", (msg: control.TrackControlResponse) => {
      const w = this.waiters.shift();
      if (w) w.resolve(msg);
      else this.inbox.push(msg);
    });
    stream.on("error", (err: unknown) => {
      this.failure = FwavRpcError.from(err);
      for (const w of this.waiters.splice(0)) w.reject(this.failure);
    });
    stream.on("end", () => {
      this.finished = true;
      for (const w of this.waiters.splice(0)) w.resolve(null);
    });
  }

  /** The next server message; null when the stream ended cleanly. */
  next(): Promise<control.TrackControlResponse | null> {
    const m = this.inbox.shift();
    if (m) return Promise.resolve(m);
    if (this.failure) return Promise.reject(this.failure);
    if (this.finished) return Promise.resolve(null);
    return new Promise((resolve, reject) => this.waiters.push({ resolve, reject }));
  }

  /** @internal Sends the SessionStart and waits for SessionAccepted. */
  async open(start: control.SessionStart): Promise<void> {
    this.stream.write({ message: { $case: "start", start } });
    const first = await this.next();
    if (first?.message?.$case !== "accepted") {
      this.cancel();
      throw new FwavRpcError(grpc.status.INTERNAL, `expected SessionAccepted, got ${first?.message?.$case ?? "end of stream"}`);
    }
    this.accepted = first.message.accepted;
  }

  /** Sends one measured state and resolves to the command answering it. */
  async sendState(state: control.DeepPartial<control.VehicleState>): Promise<control.ActuatorCommand> {
    if (this.halfClosed) throw new Error("session is closed");
    this.stream.write({ message: { $case: "state", state: control.VehicleState.fromPartial(state as control.VehicleState) } });
    const msg = await this.next();
    if (msg?.message?.$case === "command") return msg.message.command;
    if (msg?.message?.$case === "end") {
      this.end = msg.message.end;
      this.halfClose();
      throw new SessionEndedError(msg.message.end);
    }
    throw new FwavRpcError(grpc.status.INTERNAL, `expected a command, got ${msg?.message?.$case ?? "end of stream"}`);
  }

  /** Sends a `ClientCommand` (e.g. CLIENT_ACTION_BEGIN_TRACKING); it has no direct answer. */
  sendAction(action: control.ClientAction): void {
    if (this.halfClosed) throw new Error("session is closed");
    this.stream.write({ message: { $case: "command", command: { action } } });
  }

  private halfClose(): void {
    if (!this.halfClosed) {
      this.halfClosed = true;
      this.stream.end();
    }
  }

  /** Half-closes the stream and resolves to the server's `SessionEnd` (undefined without one). */
  async close(): Promise<control.SessionEnd | undefined> {
    this.halfClose();
    for (;;) {
      const msg = await this.next();
      if (msg === null) return this.end;
      if (msg.message?.$case === "end") this.end = msg.message.end;
    }
  }

  /** Cancels the stream at once. */
  cancel(): void {
    this.halfClosed = true;
    this.stream.cancel();
  }
}
