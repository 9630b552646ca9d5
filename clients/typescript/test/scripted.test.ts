// The wrapper over real gRPC against a small in-process scripted server that
// answers as the contract says (StreamFlatness chunks then a summary with the
// fwav-wall-time-s trailer, ActionResults in the next message, ErrorInfo on
// errors). It checks the client's side of the wire; the real server's
// behaviour is checked by the other tests.
import assert from "node:assert/strict";
import { after, before, test } from "node:test";
import * as grpc from "@grpc/grpc-js";

import { FwavClient, FwavRpcError, IncompleteStreamError, control, flatness } from "../src";
import { BadRequest, ErrorInfo } from "../src/gen/google/rpc/error_details";
import { Status } from "../src/gen/google/rpc/status";
import { hover } from "./helpers";

function richError(code: grpc.status, details: string, reason: string, field: string, metadata: Record<string, string> = {}) {
  const md = new grpc.Metadata();
  const status: Status = {
    code,
    message: details,
    details: [
      {
        typeUrl: "type.googleapis.com/google.rpc.BadRequest",
        value: Buffer.from(
          BadRequest.encode({ fieldViolations: [{ field, description: details, reason: "", localizedMessage: undefined }] }).finish(),
        ),
      },
      {
        typeUrl: "type.googleapis.com/google.rpc.ErrorInfo",
        value: Buffer.from(ErrorInfo.encode({ reason, domain: "fwav.v1", metadata }).finish()),
      },
    ],
  };
  md.set("grpc-status-details-bin", Buffer.from(Status.encode(status).finish()));
  return { code, details, metadata: md };
}

const flatnessImpl: flatness.FlatnessServiceServer = {
  evaluateFlatness: (_call, cb) => cb({ code: grpc.status.UNIMPLEMENTED, details: "scripted" }),
  streamFlatness: (call) => {
    const rate = call.request.request?.sampling?.rateHz ?? 0;
    if (rate <= 0) {
      call.emit("error", richError(grpc.status.INVALID_ARGUMENT, "must be > 0", "INVALID_FIELD", "request.sampling.rate_hz"));
      return;
    }
    const n = Math.round(2 * rate) + 1;
    const per = call.request.samplesPerChunk ?? n;
    const samples = Array.from({ length: n }, (_, k) => flatness.FlatnessSample.fromPartial({ timeS: k / rate }));
    for (let first = 0; first < n; first += per) {
      call.write({ message: { $case: "chunk", chunk: { firstIndex: first, samples: samples.slice(first, first + per) } } });
    }
    const trailer = new grpc.Metadata();
    if (per !== 7) {
      // 7 a chunk: scripted fault, no summary.
      trailer.set("fwav-wall-time-s", "0.125");
      call.write({
        message: {
          $case: "summary",
          summary: flatness.FlatnessSummary.fromPartial({ status: flatness.FlatnessStatus.FLATNESS_STATUS_FEASIBLE, sampleCount: n }),
        },
      });
    }
    call.end(trailer);
  },
};

const controlImpl: control.ControlServiceServer = {
  trackControl: (call) => {
    let acks: control.ActionResult[] = [];
    let states = 0;
    let refused = false;
    call.on("data", (req: control.TrackControlRequest) => {
      const m = req.message;
      if (m?.$case === "start") {
        const unknown = m.start.requiredFeatures.filter((f) => f !== "action_ack");
        if (unknown.length > 0) {
          refused = true;
          call.emit(
            "error",
            richError(grpc.status.INVALID_ARGUMENT, "unknown features", "UNKNOWN_FEATURE", "start.required_features", {
              features: unknown.join(","),
            }),
          );
          return;
        }
        call.write({ message: { $case: "accepted", accepted: control.SessionAccepted.fromPartial({ sessionId: "scripted", supportedFeatures: ["action_ack"] }) } });
      } else if (m?.$case === "command") {
        acks.push({ commandId: m.command.commandId, action: m.command.action, result: control.ActionResultCode.ACTION_RESULT_CODE_ACCEPTED, message: "" });
      } else if (m?.$case === "state") {
        states++;
        const command = control.ActuatorCommand.fromPartial({
          sequence: m.state.sequence,
          trigger: control.CommandTrigger.COMMAND_TRIGGER_STATE,
          actionResults: acks,
        });
        acks = [];
        call.write({ message: { $case: "command", command } });
      }
    });
    call.on("end", () => {
      if (refused) return;
      call.write({
        message: {
          $case: "end",
          end: control.SessionEnd.fromPartial({
            reason: control.SessionEndReason.SESSION_END_REASON_CLIENT_CLOSED,
            statesReceived: states,
            actionResults: acks,
          }),
        },
      });
      call.end();
    });
  },
};

let server: grpc.Server;
let client: FwavClient;
before(async () => {
  server = new grpc.Server();
  server.addService(flatness.FlatnessServiceService, flatnessImpl);
  server.addService(control.ControlServiceService, controlImpl);
  const port = await new Promise<number>((resolve, reject) =>
    server.bindAsync("127.0.0.1:0", grpc.ServerCredentials.createInsecure(), (err, p) => (err ? reject(err) : resolve(p))),
  );
  client = await FwavClient.connect(`127.0.0.1:${port}`, { timeoutMs: 20_000 });
});
after(() => {
  client.close();
  server.forceShutdown();
});

test("scripted: samples across chunks, the summary and the wall-time trailer over the wire", async () => {
  const stream = client.streamFlatness({ trajectory: hover(2), sampling: { rateHz: 10 } }, { samplesPerChunk: 4 });
  const times: number[] = [];
  for await (const s of stream) times.push(s.timeS);
  assert.equal(times.length, 21);
  assert.equal(stream.chunkCount, 6);
  assert.equal(stream.summary?.sampleCount, 21);
  assert.equal(stream.wallTimeS, 0.125);
});

test("scripted: a stream without a summary over the wire", async () => {
  await assert.rejects(
    client.collectFlatness({ trajectory: hover(2), sampling: { rateHz: 10 } }, { samplesPerChunk: 7 }),
    (e: unknown) => e instanceof IncompleteStreamError && /after 21 samples in 3 chunks without a summary/.test(e.message),
  );
});

test("scripted: leaving the loop early cancels the call", async () => {
  const stream = client.streamFlatness({ trajectory: hover(2), sampling: { rateHz: 10 } }, { samplesPerChunk: 2 });
  let n = 0;
  for await (const _ of stream) {
    if (++n === 3) break;
  }
  assert.equal(n, 3);
  assert.equal(stream.summary, undefined);
});

test("scripted: a stream's error carries ErrorInfo", async () => {
  await assert.rejects(client.collectFlatness({ trajectory: hover(2), sampling: { rateHz: 0 } }), (e: unknown) => {
    assert.ok(e instanceof FwavRpcError, String(e));
    assert.equal(e.code, grpc.status.INVALID_ARGUMENT);
    assert.equal(e.reason, "INVALID_FIELD");
    assert.equal(e.domain, "fwav.v1");
    assert.deepEqual(
      e.fieldViolations.map((v) => v.field),
      ["request.sampling.rate_hz"],
    );
    return true;
  });
});

test("scripted: command ids and their ActionResults over the wire", async () => {
  const s = await client.trackControl({}, { timeoutMs: 10_000, requiredFeatures: ["action_ack"] });
  assert.deepEqual(s.supportedFeatures, ["action_ack"]);
  const a = s.sendAction(control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
  const b = s.sendAction(control.ClientAction.CLIENT_ACTION_HOLD);
  assert.deepEqual([a, b], [1, 2]);
  const ackA = s.actionResult(a);
  const cmd = await s.sendState({ sequence: 1, sampleTimeS: 0.01 });
  assert.deepEqual(
    cmd.actionResults.map((r) => r.commandId),
    [1, 2],
  );
  assert.equal((await ackA).action, control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
  assert.equal(s.getActionResult(b)?.result, control.ActionResultCode.ACTION_RESULT_CODE_ACCEPTED);
  assert.deepEqual(s.pendingActions, []);
  const c = s.sendAction(control.ClientAction.CLIENT_ACTION_ABORT, 40);
  const ackC = s.actionResult(c);
  const never = s.actionResult(41);
  const end = await s.close();
  assert.equal((await ackC).commandId, 40);
  await assert.rejects(never, /command 41: no ActionResult/);
  assert.deepEqual(
    end?.actionResults.map((r) => r.commandId),
    [40],
  );
  assert.deepEqual(
    s.actionResults.map((r) => r.commandId),
    [1, 2, 40],
  );
});

test("scripted: an unknown required feature over the wire", async () => {
  await assert.rejects(client.trackControl({}, { timeoutMs: 10_000, requiredFeatures: ["warp_drive"] }), (e: unknown) => {
    assert.ok(e instanceof FwavRpcError, String(e));
    assert.equal(e.code, grpc.status.INVALID_ARGUMENT);
    assert.equal(e.reason, "UNKNOWN_FEATURE");
    assert.deepEqual(e.metadata, { features: "warp_drive" });
    return true;
  });
});
