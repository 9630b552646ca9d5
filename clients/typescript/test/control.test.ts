// The TrackControl bidirectional stream: a SessionStart and a few states;
// SessionAccepted, one ActuatorCommand per state echoing its sequence
// number, and a SessionEnd after the client closes.
import assert from "node:assert/strict";
import { after, before, test } from "node:test";
import * as grpc from "@grpc/grpc-js";

import { FwavClient, FwavRpcError, common, control, vec3 } from "../src";
import { assertInvalidArgument, connect, hover, near } from "./helpers";

let client: FwavClient;
before(async () => {
  client = await connect();
});
after(() => client.close());

const VALIDITY_S = 0.2;
const SEQUENCES: Array<[number, number]> = [
  [10, 0],
  [11, 0.02],
  [12, 0.04],
];

function sessionStart(durationS = 2): control.DeepPartial<control.SessionStart> {
  return {
    trajectory: hover(durationS),
    startMode: control.StartMode.START_MODE_TRACK_IMMEDIATELY,
    originPolicy: common.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
    commandValidityS: VALIDITY_S,
    watchdogTimeoutS: 5,
    sessionLabel: "typescript-client-test",
  };
}

function hoverState(sequence: number, sampleTimeS: number): control.VehicleState {
  return control.VehicleState.fromPartial({
    sequence,
    sampleTimeS,
    positionM: vec3(0, 0, 1),
    velocityMPerS: vec3(0, 0, 0),
    attitude: { w: 1, x: 0, y: 0, z: 0 },
    angularVelocityRadPerS: vec3(0, 0, 0),
  });
}

test("raw generated stream: start and states written up front", async () => {
  const stream = client.control.trackControl();
  const replies: control.TrackControlResponse[] = [];
  const done = new Promise<void>((resolve, reject) => {
    stream.on("data", (m: control.TrackControlResponse) => replies.push(m));
    stream.on("error", (e) => reject(FwavRpcError.from(e)));
    stream.on("end", () => resolve());
  });
  stream.write({ message: { $case: "start", start: control.SessionStart.fromPartial(sessionStart()) } });
  for (const [seq, t] of SEQUENCES) stream.write({ message: { $case: "state", state: hoverState(seq, t) } });
  stream.end();
  await done;
  assert.deepEqual(
    replies.map((r) => r.message?.$case),
    ["accepted", "command", "command", "command", "end"],
  );
  SEQUENCES.forEach(([seq, t], i) => {
    const m = replies[i + 1]!.message;
    assert.ok(m?.$case === "command");
    assert.equal(m.command.sequence, seq);
    near(m.command.sampleTimeS, t, 1e-12, "sample time");
  });
  const end = replies[4]!.message;
  assert.ok(end?.$case === "end");
  assert.equal(end.end.reason, control.SessionEndReason.SESSION_END_REASON_CLIENT_CLOSED);
  assert.equal(end.end.statesReceived, 3);
  assert.equal(end.end.commandsSent, 3);
});

test("ControlSession: lock step", async () => {
  const opening = client.trackControl(sessionStart(), { timeoutMs: 30_000 });
  const session = await opening;
  const v = (await client.serverInfo()).defaultVehicle!;
  assert.ok(session.accepted?.sessionId);
  near(session.accepted.trajectoryDurationS, 2, 1e-9, "trajectory duration");
  for (const [seq, t] of SEQUENCES) {
    const cmd = await session.sendState(hoverState(seq, t));
    assert.equal(cmd.sequence, seq);
    near(cmd.validUntilS, t + VALIDITY_S, 1e-9, "valid until");
    assert.equal(cmd.mode, control.ControlMode.CONTROL_MODE_TRACKING, cmd.failsafeReason);
    assert.ok(cmd.flapFrequencyHz >= v.flapFrequencyMinHz! && cmd.flapFrequencyHz <= v.flapFrequencyMaxHz!);
    assert.ok(Math.abs(cmd.rudderRad) <= v.rudderMaxRad! && Math.abs(cmd.elevatorRad) <= v.elevatorMaxRad!);
  }
  const end = await session.close();
  assert.ok(end);
  assert.equal(end.reason, control.SessionEndReason.SESSION_END_REASON_CLIENT_CLOSED);
  assert.equal(end.statesReceived, 3);
  assert.equal(end.commandsSent, 3);
});

test("a bad SessionStart is INVALID_ARGUMENT with a field violation", async () => {
  const opening = client.trackControl({ ...sessionStart(), trajectory: hover(-1) }, { timeoutMs: 30_000 });
  await assertInvalidArgument(opening, "duration_s");
});

test("WAIT_FOR_BEGIN stabilises until BEGIN_TRACKING", async () => {
  const opening = client.trackControl(
    { ...sessionStart(), startMode: control.StartMode.START_MODE_WAIT_FOR_BEGIN },
    { timeoutMs: 30_000 },
  );
  const session = await opening;
  for (const [i, [seq, t]] of SEQUENCES.entries()) {
    if (i === 2) session.sendAction(control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
    const cmd = await session.sendState(hoverState(seq, t));
    assert.equal(cmd.sequence, seq);
    const want = i === 2 ? control.ControlMode.CONTROL_MODE_TRACKING : control.ControlMode.CONTROL_MODE_STABILISING;
    assert.equal(cmd.mode, want, cmd.failsafeReason);
  }
  const end = await session.close();
  assert.equal(end?.reason, control.SessionEndReason.SESSION_END_REASON_CLIENT_CLOSED);
  assert.equal(end?.statesReceived, 3);
});

// --- command ids and their ActionResults; required features ------------------
// The acknowledgement and feature-refusal tests need a server with the
// "action_ack" feature and SessionStart.requiredFeatures checking.

function waitForBegin(): control.DeepPartial<control.SessionStart> {
  return { ...sessionStart(), startMode: control.StartMode.START_MODE_WAIT_FOR_BEGIN };
}

test("command ids count up from 1", async () => {
  const session = await client.trackControl(waitForBegin(), { timeoutMs: 30_000 });
  const hold = control.ClientAction.CLIENT_ACTION_HOLD;
  assert.equal(session.sendAction(hold), 1);
  assert.equal(session.sendAction(hold), 2);
  assert.equal(session.sendAction(hold, 77), 77);
  assert.equal(session.sendAction(hold), 3);
  assert.throws(() => session.sendAction(hold, -1), RangeError);
  assert.deepEqual(session.pendingActions, [1, 2, 77, 3]);
  await session.close();
});

test("BEGIN_TRACKING is acknowledged in the next command", async () => {
  const session = await client.trackControl(waitForBegin(), { timeoutMs: 30_000 });
  const [seq0, t0] = SEQUENCES[0]!;
  const first = await session.sendState(hoverState(seq0, t0));
  assert.equal(first.mode, control.ControlMode.CONTROL_MODE_STABILISING);
  assert.equal(first.actionResults.length, 0);
  const id = session.sendAction(control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
  assert.equal(session.getActionResult(id), undefined);
  const acknowledged = session.actionResult(id);
  const [seq1, t1] = SEQUENCES[1]!;
  const cmd = await session.sendState(hoverState(seq1, t1));
  const closing = session.close();
  try {
    const result = await acknowledged;
    assert.deepEqual(
      cmd.actionResults.map((r) => r.commandId),
      [id],
    );
    assert.equal(result.action, control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
    assert.equal(result.result, control.ActionResultCode.ACTION_RESULT_CODE_ACCEPTED, result.message);
    assert.equal(session.getActionResult(id), result);
    assert.deepEqual(session.pendingActions, []);
    assert.equal(cmd.mode, control.ControlMode.CONTROL_MODE_TRACKING, cmd.failsafeReason);
    assert.equal(cmd.trigger, control.CommandTrigger.COMMAND_TRIGGER_STATE);
  } finally {
    await closing;
  }
});

test("an action before close is acknowledged in the SessionEnd", async () => {
  const session = await client.trackControl(sessionStart(), { timeoutMs: 30_000 });
  const [seq, t] = SEQUENCES[0]!;
  await session.sendState(hoverState(seq, t));
  // Already tracking: BEGIN_TRACKING restarts tracking (ACCEPTED, with a message).
  const id = session.sendAction(control.ClientAction.CLIENT_ACTION_BEGIN_TRACKING);
  const acknowledged = session.actionResult(id); // awaited after the close
  const end = await session.close();
  assert.ok(end);
  const result = await acknowledged;
  assert.deepEqual(
    end.actionResults.map((r) => r.commandId),
    [id],
  );
  assert.equal(result.result, control.ActionResultCode.ACTION_RESULT_CODE_ACCEPTED);
  assert.ok(result.message);
  assert.deepEqual(session.actionResults, end.actionResults);
});

test("actionResult rejects once the session is over without the acknowledgement", async () => {
  const session = await client.trackControl(waitForBegin(), { timeoutMs: 30_000 });
  const end = await session.close();
  assert.ok(end);
  await assert.rejects(session.actionResult(99), /command 99: no ActionResult/);
});

test("required features the server supports are accepted", async () => {
  const info = await client.serverInfo();
  assert.ok(info.supportedFeatures.includes("action_ack"), String(info.supportedFeatures));
  const session = await client.trackControl(sessionStart(), {
    timeoutMs: 30_000,
    requiredFeatures: info.supportedFeatures,
  });
  for (const f of info.supportedFeatures) assert.ok(session.supportedFeatures.includes(f), f);
  await session.close();
});

test("an unknown required feature is refused with UNKNOWN_FEATURE", async () => {
  const start = sessionStart();
  const opening = client.trackControl(start, {
    timeoutMs: 30_000,
    requiredFeatures: ["action_ack", "no_such_feature_for_tests"],
  });
  const err = await opening.then(
    async (session) => {
      await session.close();
      return assert.fail("a SessionStart requiring an unknown feature was accepted");
    },
    (e: unknown) => e,
  );
  assert.equal(start.requiredFeatures, undefined, "the caller's SessionStart was changed");
  assert.ok(err instanceof FwavRpcError, String(err));
  assert.equal(err.code, grpc.status.INVALID_ARGUMENT, err.message);
  assert.equal(err.domain, "fwav.v1", err.message);
  assert.equal(err.reason, "UNKNOWN_FEATURE");
  assert.deepEqual(err.metadata.features?.split(","), ["no_such_feature_for_tests"]);
});
