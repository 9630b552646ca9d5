// The TrackControl bidirectional stream, keyed on implemented_rpcs: a
// SessionStart and a few states; when implemented, SessionAccepted, one
// ActuatorCommand per state echoing its sequence number, and a SessionEnd
// after the client closes; otherwise UNIMPLEMENTED with a reason.
import assert from "node:assert/strict";
import { after, before, test } from "node:test";

import { FwavClient, FwavRpcError, control, vec3 } from "../src";
import { assertInvalidArgument, assertUnimplemented, connect, hover, near } from "./helpers";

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
    originPolicy: control.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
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
  const implemented = await client.implements("TrackControl");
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
  if (!implemented) return assertUnimplemented(done, "TrackControl");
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
  const implemented = await client.implements("TrackControl");
  const opening = client.trackControl(sessionStart(), { timeoutMs: 30_000 });
  if (!implemented) return assertUnimplemented(opening, "TrackControl");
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
  const implemented = await client.implements("TrackControl");
  const opening = client.trackControl({ ...sessionStart(), trajectory: hover(-1) }, { timeoutMs: 30_000 });
  if (!implemented) return assertUnimplemented(opening, "TrackControl");
  await assertInvalidArgument(opening, "duration_s");
});

test("WAIT_FOR_BEGIN stabilises until BEGIN_TRACKING", async () => {
  const implemented = await client.implements("TrackControl");
  const opening = client.trackControl(
    { ...sessionStart(), startMode: control.StartMode.START_MODE_WAIT_FOR_BEGIN },
    { timeoutMs: 30_000 },
  );
  if (!implemented) return assertUnimplemented(opening, "TrackControl");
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
