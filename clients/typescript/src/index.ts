/**
 * TypeScript client for the fwav.v1 gRPC API (Node.js, @grpc/grpc-js).
 *
 * - {@link FwavClient}: one channel with a client for every service, plus
 *   promise helpers (`serverInfo`, `supports`, `health`, `plan`,
 *   `planWithSolveTime`, `evaluateFlatness`, `simulateFlight`,
 *   `simulateFlightWithWallTime`, `evaluateTracking`, `trackControl`).
 * - {@link ControlSession}: a TrackControl stream in lock step (one state
 *   out, the command answering it back), with client command ids and their
 *   `ActionResult`s (`sendAction` returns the id, `actionResult(id)` awaits
 *   the acknowledgement).
 * - {@link SampleStream}: the samples of a StreamFlatness or
 *   StreamSimulation call as an async iterator across its chunks, then its
 *   summary (`streamFlatness`, `collectFlatness`, `streamSimulation`,
 *   `collectSimulation`).
 * - {@link FwavRpcError}: a failed call with its gRPC code, the
 *   `google.rpc.ErrorInfo` reason, domain and metadata, and the
 *   `google.rpc.BadRequest` field violations from `grpc-status-details-bin`.
 * - The generated messages, as namespaces: `common`, `planning`, `flatness`,
 *   `control`, `simulation`, `evaluation`, `fleet`, `info`, `health`.
 *
 * Units are SI and frames follow the API (inertial z up); see
 * proto/fwav/v1/common.proto.
 */

import * as grpc from "@grpc/grpc-js";

import * as common from "./gen/fwav/v1/common";
import * as control from "./gen/fwav/v1/control";
import * as evaluation from "./gen/fwav/v1/evaluation";
import * as flatness from "./gen/fwav/v1/flatness";
import * as fleet from "./gen/fwav/v1/fleet";
import * as info from "./gen/fwav/v1/info";
import * as planning from "./gen/fwav/v1/planning";
import * as simulation from "./gen/fwav/v1/simulation";
import * as health from "./gen/health/v1/health";
import { BadRequest, ErrorInfo } from "./gen/google/rpc/error_details";
import { Status } from "./gen/google/rpc/status";

export type { ErrorInfo };

export { common, control, evaluation, flatness, fleet, health, info, planning, simulation };

/**
 * The generated service definitions of fwav.v1 (ts-proto, grpc-js), in the
 * order the API declares them (planning, flatness, control, simulation,
 * evaluation, fleet, info; common has none). `ALL_RPCS` and `SERVICES` are read
 * from the `path` of their methods (`/fwav.v1.PlanningService/PlanTrajectory`).
 */
const SERVICE_DEFINITIONS = [
  planning.PlanningServiceService,
  flatness.FlatnessServiceService,
  control.ControlServiceService,
  simulation.SimulationServiceService,
  evaluation.EvaluationServiceService,
  fleet.FleetServiceService,
  info.InfoServiceService,
] as const;

type MethodRpc<M> = M extends { readonly path: `/${infer Rpc}` } ? Rpc : never;
type DefinitionRpcs<D> = D extends unknown ? MethodRpc<D[keyof D]> : never;
type RpcService<R> = R extends `${infer Service}/${string}` ? Service : never;
/** A fully qualified RPC name of the v1 API, e.g. `fwav.v1.PlanningService/PlanTrajectory`. */
type RpcName = DefinitionRpcs<(typeof SERVICE_DEFINITIONS)[number]>;
type ServiceNames<T extends readonly unknown[]> = { readonly [K in keyof T]: RpcService<DefinitionRpcs<T[K]>> };

function definitionRpcs(definition: Readonly<Record<string, { readonly path: string }>>): string[] {
  return Object.values(definition).map((m) => m.path.slice(1));
}

/**
 * Fully qualified names of every RPC of the v1 API (as in `implementedRpcs`):
 * from the generated service definitions, in declaration order (service,
 * method). The element type is the union of the names; the tuple's order and
 * length are not in the type.
 */
export const ALL_RPCS: readonly RpcName[] = SERVICE_DEFINITIONS.flatMap((d) => definitionRpcs(d) as RpcName[]);

/**
 * gRPC service names the server reports in grpc.health.v1
 * (`fwav.v1.PlanningService`, ...): from the generated service definitions,
 * in declaration order.
 */
export const SERVICES = SERVICE_DEFINITIONS.map((d) => {
  const [first] = definitionRpcs(d);
  return first!.slice(0, first!.indexOf("/"));
}) as unknown as ServiceNames<typeof SERVICE_DEFINITIONS>;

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
const ERROR_INFO_URL = "type.googleapis.com/google.rpc.ErrorInfo";

/** `google.rpc.ErrorInfo.domain` of every error a fwav server sends. */
export const ERROR_DOMAIN = "fwav.v1";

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
  /** The decoded `google.rpc.ErrorInfo`, when the server sent one. */
  readonly errorInfo: ErrorInfo | undefined;
  /**
   * `errorInfo.reason`, e.g. `"INVALID_FIELD"` (the name of an
   * `ErrorReason` value without its prefix); `""` without ErrorInfo.
   */
  readonly reason: string;
  /** `errorInfo.domain` (`"fwav.v1"` from a fwav server); `""` without ErrorInfo. */
  readonly domain: string;
  /** `errorInfo.metadata` (e.g. `features` for UNKNOWN_FEATURE); empty without ErrorInfo. */
  readonly metadata: Record<string, string>;

  constructor(
    code: grpc.status,
    details: string,
    fieldViolations: FieldViolation[] = [],
    status?: Status,
    errorInfo?: ErrorInfo,
  ) {
    super(`${grpc.status[code] ?? code}: ${details}`);
    this.name = "FwavRpcError";
    this.code = code;
    this.details = details;
    this.fieldViolations = fieldViolations;
    this.status = status;
    this.errorInfo = errorInfo;
    this.reason = errorInfo?.reason ?? "";
    this.domain = errorInfo?.domain ?? "";
    this.metadata = { ...(errorInfo?.metadata ?? {}) };
  }

  /**
   * {@link FwavRpcError.reason} as an `ErrorReason` value;
   * `ERROR_REASON_UNSPECIFIED` when there is none, the domain is not
   * fwav.v1, or the reason is one this client does not know (the enum is
   * open: branch on `code` then).
   */
  get errorReason(): common.ErrorReason {
    if (this.domain !== ERROR_DOMAIN || !this.reason) return common.ErrorReason.ERROR_REASON_UNSPECIFIED;
    const v = common.errorReasonFromJSON(`ERROR_REASON_${this.reason}`);
    return v === common.ErrorReason.UNRECOGNIZED ? common.ErrorReason.ERROR_REASON_UNSPECIFIED : v;
  }

  /** Builds the error from a code, a message and a decoded `google.rpc.Status` (its BadRequest and ErrorInfo). */
  static fromStatus(code: grpc.status, details: string, status: Status | undefined): FwavRpcError {
    const violations: FieldViolation[] = [];
    let errorInfo: ErrorInfo | undefined;
    for (const any of status?.details ?? []) {
      if (any.typeUrl === BAD_REQUEST_URL) {
        for (const v of BadRequest.decode(any.value).fieldViolations) {
          violations.push({ field: v.field, description: v.description });
        }
      } else if (any.typeUrl === ERROR_INFO_URL && errorInfo === undefined) {
        errorInfo = ErrorInfo.decode(any.value);
      }
    }
    return new FwavRpcError(code, details, violations, status, errorInfo);
  }

  /** Builds the error from a grpc-js error, decoding its rich status (BadRequest, ErrorInfo). */
  static from(err: unknown): FwavRpcError {
    if (err instanceof FwavRpcError) return err;
    const e = err as Partial<grpc.ServiceError>;
    const code = typeof e.code === "number" ? e.code : grpc.status.UNKNOWN;
    const details = e.details ?? (err instanceof Error ? err.message : String(err));
    let status: Status | undefined;
    for (const value of e.metadata?.get(DETAILS_KEY) ?? []) {
      if (typeof value !== "string") status = Status.decode(value);
    }
    return FwavRpcError.fromStatus(code, details, status);
  }
}

/**
 * A StreamFlatness or StreamSimulation call ended (with status OK) without
 * its summary, or its chunks did not follow each other (a gap in
 * `firstIndex`, or a summary whose `sampleCount` differs from the samples
 * received): the samples are not the whole answer. Its code is INTERNAL.
 */
export class IncompleteStreamError extends FwavRpcError {
  constructor(details: string) {
    super(grpc.status.INTERNAL, details);
    this.name = "IncompleteStreamError";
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

/**
 * Response header of `SimulateFlight` (a trailer of `StreamSimulation`) with
 * the simulation's wall-clock time in s.
 */
export const WALL_TIME_HEADER = "fwav-wall-time-s";

function headerSeconds(md: grpc.Metadata | undefined, name: string): number | undefined {
  const v = md?.get(name)[0];
  const x = typeof v === "string" ? Number(v) : NaN;
  return Number.isFinite(x) ? x : undefined;
}

/** One message of a chunks-then-summary stream, taken apart. */
type Chunked<Sample, Summary> =
  | { kind: "chunk"; firstIndex: number; samples: Sample[] }
  | { kind: "summary"; summary: Summary }
  | undefined;

/**
 * The samples of a server stream of chunks followed by one summary
 * (`StreamFlatness`: `FlatnessSample`s then a `FlatnessSummary`;
 * `StreamSimulation`: `TraceSample`s then a `SimulationSummary`).
 *
 * Iterate it with `for await` for the samples in time order, across chunks;
 * once the iteration is over, `summary` holds the summary (and `wallTimeS`
 * the `fwav-wall-time-s` header or trailer, when sent). `collect()` does
 * both. It is read once. A stream that ends without a summary, or whose
 * chunks leave a gap, throws {@link IncompleteStreamError}; a failed call
 * throws {@link FwavRpcError}. Leaving the loop early cancels the call.
 */
export class SampleStream<Sample, Summary extends { sampleCount: number }> implements AsyncIterable<Sample> {
  /** The summary, once the stream is over. */
  summary: Summary | undefined;
  /** Samples received so far. */
  sampleCount = 0;
  /** Chunks received so far. */
  chunkCount = 0;
  private started = false;
  private header: grpc.Metadata | undefined;
  private trailer: grpc.Metadata | undefined;

  constructor(
    private readonly call: grpc.ClientReadableStream<unknown>,
    private readonly rpc: string,
    private readonly split: (msg: unknown) => Chunked<Sample, Summary>,
  ) {
    call.on("metadata", (md: grpc.Metadata) => (this.header = md));
    call.on("status", (st: grpc.StatusObject) => (this.trailer = st.metadata));
    // Errors reach the iterator; this keeps a late one (after a cancel) from being unhandled.
    call.on("error", () => undefined);
  }

  /** The `fwav-wall-time-s` header or trailer in s, once the stream is over (undefined if missing). */
  get wallTimeS(): number | undefined {
    return headerSeconds(this.trailer, WALL_TIME_HEADER) ?? headerSeconds(this.header, WALL_TIME_HEADER);
  }

  async *[Symbol.asyncIterator](): AsyncGenerator<Sample, void, undefined> {
    if (this.started) throw new Error(`${this.rpc}: a SampleStream is read once`);
    this.started = true;
    let done = false;
    try {
      try {
        for await (const msg of this.call) {
          const part = this.split(msg);
          if (part === undefined) continue; // a newer server's message
          if (this.summary !== undefined) throw new IncompleteStreamError(`${this.rpc}: a ${part.kind} after the summary`);
          if (part.kind === "summary") {
            this.summary = part.summary;
            continue;
          }
          if (part.firstIndex !== this.sampleCount) {
            throw new IncompleteStreamError(
              `${this.rpc}: chunk ${this.chunkCount} starts at sample ${part.firstIndex}, expected ${this.sampleCount}`,
            );
          }
          this.chunkCount++;
          for (const sample of part.samples) {
            this.sampleCount++;
            yield sample;
          }
        }
      } catch (err) {
        // The call is over after its own error; not after ours (a gap).
        done = !(err instanceof IncompleteStreamError);
        if (err instanceof FwavRpcError) throw err;
        throw FwavRpcError.from(err);
      }
      done = true;
    } finally {
      if (!done) this.call.cancel();
    }
    if (this.summary === undefined) {
      throw new IncompleteStreamError(
        `${this.rpc}: the stream ended after ${this.sampleCount} samples in ${this.chunkCount} chunks without a summary`,
      );
    }
    if (this.summary.sampleCount !== this.sampleCount) {
      throw new IncompleteStreamError(
        `${this.rpc}: the summary counts ${this.summary.sampleCount} samples, ${this.sampleCount} were received`,
      );
    }
  }

  /** Reads the whole stream: the samples and the summary. */
  async collect(): Promise<{ samples: Sample[]; summary: Summary }> {
    const samples: Sample[] = [];
    for await (const s of this) samples.push(s);
    return { samples, summary: this.summary! };
  }

  /** Cancels the call (the remaining samples are not read). */
  cancel(): void {
    this.call.cancel();
  }
}

function splitFlatness(msg: unknown): Chunked<flatness.FlatnessSample, flatness.FlatnessSummary> {
  const m = (msg as flatness.StreamFlatnessResponse).message;
  if (m?.$case === "chunk") return { kind: "chunk", firstIndex: m.chunk.firstIndex, samples: m.chunk.samples };
  if (m?.$case === "summary") return { kind: "summary", summary: m.summary };
  return undefined;
}

function splitSimulation(msg: unknown): Chunked<simulation.TraceSample, simulation.SimulationSummary> {
  const m = (msg as simulation.StreamSimulationResponse).message;
  if (m?.$case === "chunk") return { kind: "chunk", firstIndex: m.chunk.firstIndex, samples: m.chunk.samples };
  if (m?.$case === "summary") return { kind: "summary", summary: m.summary };
  return undefined;
}

/** A {@link SampleStream} of StreamFlatness. */
export type FlatnessStream = SampleStream<flatness.FlatnessSample, flatness.FlatnessSummary>;
/** A {@link SampleStream} of StreamSimulation. */
export type SimulationStream = SampleStream<simulation.TraceSample, simulation.SimulationSummary>;

/**
 * Reads StreamFlatness messages (e.g. from the generated client's stream) as
 * a {@link SampleStream}.
 */
export function flatnessStream(call: grpc.ClientReadableStream<flatness.StreamFlatnessResponse>): FlatnessStream {
  return new SampleStream(call, "StreamFlatness", splitFlatness);
}

/** Reads StreamSimulation messages as a {@link SampleStream}. */
export function simulationStream(
  call: grpc.ClientReadableStream<simulation.StreamSimulationResponse>,
): SimulationStream {
  return new SampleStream(call, "StreamSimulation", splitSimulation);
}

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
  readonly fleet: fleet.FleetServiceClient;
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
    this.fleet = new fleet.FleetServiceClient(address, creds, shared);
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

  /** Whether the server lists `feature` (e.g. `"action_ack"`) in `supportedFeatures`. Asks the server once. */
  async supports(feature: string): Promise<boolean> {
    const i = this.cachedInfo ?? (await this.serverInfo());
    return i.supportedFeatures.includes(feature);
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
      call.on("metadata", (md: grpc.Metadata) => (solveTimeS = headerSeconds(md, SOLVE_TIME_HEADER)));
    });
  }

  /**
   * `EvaluateFlatness`: samples the trajectory at `sampling.rateHz`. The
   * outcome is `status` (FLATNESS_STATUS_FEASIBLE or _INFEASIBLE).
   */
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

  /**
   * `StreamFlatness` (for more samples than one EvaluateFlatness answer
   * holds): the same request as {@link FwavClient.evaluateFlatness}.
   * Returns a {@link SampleStream}: `for await` over it for the
   * `FlatnessSample`s, then read its `summary`; or `collect()`. The
   * client's `timeoutMs` is the deadline of the whole stream.
   */
  streamFlatness(
    request: flatness.DeepPartial<flatness.EvaluateFlatnessRequest>,
    options: { samplesPerChunk?: number } = {},
  ): FlatnessStream {
    const req = flatness.StreamFlatnessRequest.fromPartial({ request, samplesPerChunk: options.samplesPerChunk });
    return flatnessStream(this.flatness.streamFlatness(req, { deadline: new Date(Date.now() + this.timeoutMs) }));
  }

  /** {@link FwavClient.streamFlatness} read to its end. */
  collectFlatness(
    request: flatness.DeepPartial<flatness.EvaluateFlatnessRequest>,
    options: { samplesPerChunk?: number } = {},
  ): Promise<{ samples: flatness.FlatnessSample[]; summary: flatness.FlatnessSummary }> {
    return this.streamFlatness(request, options).collect();
  }

  /**
   * `StreamSimulation` (`traceRateHz` > 0): a {@link SampleStream} of the
   * `TraceSample`s, then its `summary`; `wallTimeS` once it is over.
   */
  streamSimulation(
    request: simulation.DeepPartial<simulation.SimulateFlightRequest>,
    options: { samplesPerChunk?: number } = {},
  ): SimulationStream {
    const req = simulation.StreamSimulationRequest.fromPartial({ request, samplesPerChunk: options.samplesPerChunk });
    return simulationStream(this.simulation.streamSimulation(req, { deadline: new Date(Date.now() + this.timeoutMs) }));
  }

  /** {@link FwavClient.streamSimulation} read to its end: the trace and the summary. */
  collectSimulation(
    request: simulation.DeepPartial<simulation.SimulateFlightRequest>,
    options: { samplesPerChunk?: number } = {},
  ): Promise<{ samples: simulation.TraceSample[]; summary: simulation.SimulationSummary }> {
    return this.streamSimulation(request, options).collect();
  }

  /**
   * `SimulateFlight`, also returning the simulation's wall-clock time in s
   * (the {@link WALL_TIME_HEADER} response header; `undefined` if missing).
   */
  simulateFlightWithWallTime(
    request: simulation.DeepPartial<simulation.SimulateFlightRequest>,
  ): Promise<{ response: simulation.SimulateFlightResponse; wallTimeS: number | undefined }> {
    return new Promise((resolve, reject) => {
      const deadline = new Date(Date.now() + this.timeoutMs);
      let wallTimeS: number | undefined;
      const method = this.simulation.simulateFlight as unknown as UnaryMethod<
        simulation.SimulateFlightRequest,
        simulation.SimulateFlightResponse
      >;
      const call = method.call(
        this.simulation,
        simulation.SimulateFlightRequest.fromPartial(request as simulation.SimulateFlightRequest),
        new grpc.Metadata(),
        { deadline },
        (err, res) => {
          if (err) reject(FwavRpcError.from(err));
          else resolve({ response: res as simulation.SimulateFlightResponse, wallTimeS });
        },
      );
      call.on("metadata", (md: grpc.Metadata) => (wallTimeS = headerSeconds(md, WALL_TIME_HEADER)));
    });
  }

  /** `SimulateFlight`. The outcome is `status` (SIMULATION_STATUS_COMPLETED or _DIVERGED). */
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
   * `requiredFeatures` (e.g. `["action_ack"]`) are added to
   * `start.requiredFeatures`: a server that does not know one refuses the
   * session with INVALID_ARGUMENT, `FwavRpcError.reason` `"UNKNOWN_FEATURE"`
   * and the names in `metadata.features`.
   */
  async trackControl(
    start: control.DeepPartial<control.SessionStart>,
    options: { timeoutMs?: number; requiredFeatures?: string[] } = {},
  ): Promise<ControlSession> {
    const callOptions: Partial<grpc.CallOptions> = {};
    if (options.timeoutMs !== undefined) callOptions.deadline = new Date(Date.now() + options.timeoutMs);
    const message = control.SessionStart.fromPartial(start as control.SessionStart);
    for (const f of options.requiredFeatures ?? []) {
      if (!message.requiredFeatures.includes(f)) message.requiredFeatures.push(f);
    }
    const stream = this.control.trackControl(callOptions);
    const session = new ControlSession(stream);
    await session.open(message);
    return session;
  }
}

/**
 * One TrackControl stream used in lock step. Opened by
 * {@link FwavClient.trackControl}; `accepted` holds the server's
 * `SessionAccepted`.
 *
 * Client commands: `sendAction` gives each `ClientCommand` a command id (1,
 * 2, 3, ... unless one is given) and returns it. The server acknowledges
 * each with an `ActionResult` in the next message it sends: the command
 * answering the next state, or the `SessionEnd`. The session keeps every
 * `ActionResult` it receives: `getActionResult(id)` looks one up,
 * `actionResult(id)` resolves when it arrives (and rejects if the session
 * ends without it), `actionResults` lists them in arrival order.
 */
export class ControlSession {
  /** The server's `SessionAccepted`. */
  accepted: control.SessionAccepted | undefined;
  /** The server's `SessionEnd`, once received. */
  end: control.SessionEnd | undefined;
  /** Every `ActionResult` received, in arrival order. */
  readonly actionResults: control.ActionResult[] = [];
  private readonly inbox: control.TrackControlResponse[] = [];
  private readonly waiters: Array<{ resolve: (m: control.TrackControlResponse | null) => void; reject: (e: Error) => void }> = [];
  private readonly results = new Map<number, control.ActionResult>();
  private readonly pending = new Map<number, control.ClientAction>();
  private readonly resultWaiters = new Map<number, Array<{ resolve: (r: control.ActionResult) => void; reject: (e: Error) => void }>>();
  private lastCommandId = 0;
  private failure: FwavRpcError | undefined;
  private finished = false;
  private halfClosed = false;

  constructor(private readonly stream: grpc.ClientDuplexStream<control.TrackControlRequest, control.TrackControlResponse>) {
    stream.on("data", (msg: control.TrackControlResponse) => {
      this.record(msg);
      const w = this.waiters.shift();
      if (w) w.resolve(msg);
      else this.inbox.push(msg);
    });
    stream.on("error", (err: unknown) => {
      this.failure = FwavRpcError.from(err);
      for (const w of this.waiters.splice(0)) w.reject(this.failure);
      this.failResultWaiters(this.failure.message);
    });
    stream.on("end", () => {
      this.finished = true;
      for (const w of this.waiters.splice(0)) w.resolve(null);
      this.failResultWaiters("the stream ended");
    });
  }

  private record(msg: control.TrackControlResponse): void {
    const m = msg.message;
    const results = m?.$case === "command" ? m.command.actionResults : m?.$case === "end" ? m.end.actionResults : [];
    for (const r of results) {
      this.actionResults.push(r);
      this.results.set(r.commandId, r);
      this.pending.delete(r.commandId);
      for (const w of this.resultWaiters.get(r.commandId)?.splice(0) ?? []) w.resolve(r);
      this.resultWaiters.delete(r.commandId);
    }
    if (m?.$case === "end") this.failResultWaiters("the session ended");
  }

  private failResultWaiters(why: string): void {
    for (const [id, ws] of this.resultWaiters) {
      for (const w of ws) w.reject(new Error(`command ${id}: no ActionResult: ${why}`));
    }
    this.resultWaiters.clear();
  }

  /** The next server message; null when the stream ended cleanly. */
  next(): Promise<control.TrackControlResponse | null> {
    const m = this.inbox.shift();
    if (m) return Promise.resolve(m);
    if (this.failure) return Promise.reject(this.failure);
    if (this.finished) return Promise.resolve(null);
    return new Promise((resolve, reject) => this.waiters.push({ resolve, reject }));
  }

  /** The features the server supports (`SessionAccepted.supportedFeatures`). */
  get supportedFeatures(): string[] {
    return this.accepted?.supportedFeatures ?? [];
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

  /**
   * Sends one measured state and resolves to the command answering it (its
   * `actionResults` acknowledge the actions sent since the previous state;
   * they are also kept).
   */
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

  /**
   * Sends a `ClientCommand` (e.g. CLIENT_ACTION_BEGIN_TRACKING) and returns
   * its command id: `commandId` if given, else the next of 1, 2, 3, ...
   * Its `ActionResult` comes with the next command or the `SessionEnd`.
   */
  sendAction(action: control.ClientAction, commandId?: number): number {
    if (this.halfClosed) throw new Error("session is closed");
    let id: number;
    if (commandId === undefined) {
      id = ++this.lastCommandId;
    } else {
      if (!Number.isSafeInteger(commandId) || commandId < 0) throw new RangeError(`command id ${commandId} is not a uint64`);
      id = commandId;
    }
    this.pending.set(id, action);
    this.stream.write({ message: { $case: "command", command: { action, commandId: id } } });
    return id;
  }

  /** The `ActionResult` acknowledging `commandId` (the latest, if reused), if it has arrived. */
  getActionResult(commandId: number): control.ActionResult | undefined {
    return this.results.get(commandId);
  }

  /**
   * Resolves to the `ActionResult` acknowledging `commandId` once it arrives
   * (at once if it has); rejects if the session or stream ends without it.
   * The acknowledgement comes with the next server message, so send the
   * next state (or close) for it to arrive.
   */
  actionResult(commandId: number): Promise<control.ActionResult> {
    const r = this.results.get(commandId);
    if (r) return Promise.resolve(r);
    const p: Promise<control.ActionResult> =
      this.end || this.finished || this.failure
        ? Promise.reject(new Error(`command ${commandId}: no ActionResult: the session is over`))
        : new Promise((resolve, reject) => {
            const ws = this.resultWaiters.get(commandId) ?? [];
            ws.push({ resolve, reject });
            this.resultWaiters.set(commandId, ws);
          });
    // A rejection nobody awaits (the session ended first) is not an unhandled
    // rejection; awaiting `p` still throws it.
    p.catch(() => undefined);
    return p;
  }

  /** Ids of the commands sent and not acknowledged yet, in send order. */
  get pendingActions(): number[] {
    return [...this.pending.keys()];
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
