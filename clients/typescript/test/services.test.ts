// PlanTrajectory, EvaluateFlatness, EvaluateTracking and SimulateFlight:
// known answers, and INVALID_ARGUMENT with a field violation for a bad
// request. The server implements every RPC (info.test.ts checks that
// implementedRpcs equals ALL_RPCS), so none is skipped.
import assert from "node:assert/strict";
import { after, before, test } from "node:test";

import { FwavClient, common, flatness, planning, simulation, vec3 } from "../src";
import { assertInvalidArgument, connect, deriv, hover, near, polyEval } from "./helpers";

let client: FwavClient;
before(async () => {
  client = await connect();
});
after(() => client.close());

function restToRest(durationS: number) {
  return {
    start: { positionM: vec3(0, 0, 1) },
    goal: { positionM: vec3(2, 0, 1) },
    segmentDurationsS: [durationS],
  };
}

test("PlanTrajectory: rest to rest", async () => {
  const answer = client.plan(restToRest(4));
  const res = await answer;
  assert.equal(res.status, planning.PlanStatus.PLAN_STATUS_OK, res.reason);
  const segs = res.trajectory!.segments;
  near(segs.reduce((a, s) => a + s.durationS, 0), 4, 1e-9, "total duration");
  const first = segs[0]!;
  const last = segs[segs.length - 1]!;
  const T = last.durationS;
  for (const [s, t, want] of [
    [first, 0, [0, 0, 1]],
    [last, T, [2, 0, 1]],
  ] as const) {
    near(polyEval(s.x, t), want[0], 1e-6, "x");
    near(polyEval(s.y, t), want[1], 1e-6, "y");
    near(polyEval(s.z, t), want[2], 1e-6, "z");
    for (const axis of [s.x, s.y, s.z]) near(polyEval(deriv(axis), t), 0, 1e-6, "boundary velocity");
  }
  let sampled = 0;
  for (const s of segs) {
    for (let k = 0; k <= 400; k++) {
      const t = (s.durationS * k) / 400;
      sampled = Math.max(sampled, Math.hypot(polyEval(deriv(s.x), t), polyEval(deriv(s.y), t)));
    }
  }
  const certified = res.report!.maxHorizontalSpeedMPerS;
  assert.ok(sampled <= certified + 1e-6 && sampled >= 0.99 * certified && certified > 0.5, `${sampled} vs ${certified}`);
});

test("PlanTrajectory with the solve time from the response header", async () => {
  const answer = client.planWithSolveTime(restToRest(4));
  const { response, solveTimeS } = await answer;
  assert.ok(solveTimeS !== undefined && solveTimeS > 0 && solveTimeS < 60, `solve time ${solveTimeS}`);
  // The same answer, byte for byte, as plan().
  const plain = await client.plan(restToRest(4));
  assert.deepEqual(
    Buffer.from(planning.PlanTrajectoryResponse.encode(response).finish()),
    Buffer.from(planning.PlanTrajectoryResponse.encode(plain).finish()),
  );
});

test("PlanTrajectory: negative duration is INVALID_ARGUMENT with a field violation", async () => {
  const answer = client.plan(restToRest(-1));
  await assertInvalidArgument(answer, "segment_durations_s");
});

test("EvaluateFlatness: hovering needs the weight as thrust", async () => {
  const answer = client.evaluateFlatness({ trajectory: hover(2), sampling: { rateHz: 10 } });
  const res = await answer;
  const v = (await client.serverInfo()).defaultVehicle!;
  const weight = v.massKg! * v.gravityMPerS2!;
  assert.equal(res.status, flatness.FlatnessStatus.FLATNESS_STATUS_FEASIBLE, res.reason);
  assert.equal(res.feasibility!.intervals.length, 0);
  assert.equal(res.samples.length, 21);
  res.samples.forEach((s, k) => {
    near(s.timeS, k / 10, 1e-9, "time");
    near(s.thrustN, weight, 1e-9 * weight, "thrust");
    near(s.flapFrequencyHz, Math.sqrt(weight / v.thrustCoefficientNPerHz2!), 1e-6, "flap frequency");
    near(s.reducedAttitude!.z, 1, 1e-9, "Gamma_z");
  });
});

test("EvaluateFlatness: zero rate is INVALID_ARGUMENT with a field violation", async () => {
  const answer = client.evaluateFlatness({ trajectory: hover(2), sampling: { rateHz: 0 } });
  await assertInvalidArgument(answer, "rate_hz");
});

function trackingRequest(dz: number, durationS = 2) {
  return {
    trajectory: { segments: [{ durationS, x: [0, 0.5], y: [0], z: [1] }] },
    samples: Array.from({ length: 21 }, (_, k) => ({ timeS: k / 10, positionM: vec3(0.05 * k, 0, 1 + dz) })),
    originPolicy: common.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
  };
}

test("EvaluateTracking: a constant altitude offset", async () => {
  const answer = client.evaluateTracking(trackingRequest(0.1));
  const r = (await answer).report!;
  assert.equal(r.sampleCount, 21);
  near(r.altitude!.maxM, 0.1, 1e-9, "altitude max");
  near(r.altitude!.rmsM, 0.1, 1e-9, "altitude rms");
  near(r.alongTrack!.maxM, 0, 1e-9, "along-track max");
  near(r.crossTrack!.maxM, 0, 1e-9, "cross-track max");
  await assertInvalidArgument(client.evaluateTracking(trackingRequest(0, -1)), "duration_s");
});

test("SimulateFlight: hover stays put", async () => {
  const request = {
    trajectory: hover(1),
    stabiliseDurationS: 0.5,
    holdDurationS: 0.5,
    initialPositionM: vec3(0, 0, 1),
    originPolicy: common.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
    seed: 7,
  };
  const answer = client.simulateFlight(request);
  const res = await answer;
  assert.equal(res.status, simulation.SimulationStatus.SIMULATION_STATUS_COMPLETED, res.reason);
  assert.equal(res.reason, "");
  near(res.stoppedAtS, 2, 1e-6, "stopped at (0.5 + 1 + 0.5 s)");
  assert.ok(res.report!.sampleCount > 0);
  assert.ok(res.report!.position!.maxM < 0.5);
  await assertInvalidArgument(client.simulateFlight({ ...request, trajectory: hover(-1) }), "duration_s");
});

// --- The revised shapes: boundary oneofs, best_attempt, unit-named excess -----

const EXCESS_MEMBER: Record<number, string> = {
  [planning.ConstraintKind.CONSTRAINT_KIND_HORIZONTAL_SPEED]: "excessMPerS",
  [planning.ConstraintKind.CONSTRAINT_KIND_VERTICAL_SPEED]: "excessMPerS",
  [planning.ConstraintKind.CONSTRAINT_KIND_HEADING_RATE]: "excessRadPerS",
  [planning.ConstraintKind.CONSTRAINT_KIND_ACCELERATION]: "excessMPerS2",
  [planning.ConstraintKind.CONSTRAINT_KIND_OBSTACLE]: "excessM",
  [planning.ConstraintKind.CONSTRAINT_KIND_EQUALITY]: "excessRelative",
};

test("PlanTrajectory: a free goal velocity is a oneof member", async () => {
  const request = restToRest(4);
  const res = await client.plan({
    ...request,
    goal: { ...request.goal, velocity: { $case: "freeVelocity", freeVelocity: {} } },
  });
  assert.equal(res.status, planning.PlanStatus.PLAN_STATUS_OK, res.reason);
  assert.ok(res.trajectory && res.bestAttempt === undefined);
  const fixed = await client.plan(request);
  assert.notDeepEqual(res.trajectory.segments[0]!.x, fixed.trajectory!.segments[0]!.x);
});

test("PlanTrajectory: infeasible answers carry best_attempt, not trajectory", async () => {
  // 2 m in 4 s cannot stay under 0.1 m/s.
  const res = await client.plan({ ...restToRest(4), limits: { maxHorizontalSpeedMPerS: 0.1 } });
  assert.equal(res.status, planning.PlanStatus.PLAN_STATUS_INFEASIBLE);
  assert.ok(res.reason);
  assert.equal(res.trajectory, undefined, "a non-OK answer must not carry a trajectory");
  assert.ok(res.bestAttempt && res.bestAttempt.segments.length > 0);
  assert.ok(res.violations.length > 0);
  for (const v of res.violations) {
    if (v.excessAmount) assert.equal(v.excessAmount.$case, EXCESS_MEMBER[v.kind], `kind ${v.kind}`);
  }
  const speed = res.violations.find((v) => v.kind === planning.ConstraintKind.CONSTRAINT_KIND_HORIZONTAL_SPEED);
  assert.ok(speed?.excessAmount?.$case === "excessMPerS" && speed.excessAmount.excessMPerS > 0);
});

test("GetServerInfo: defaults and supported features", async () => {
  const info = await client.serverInfo();
  assert.ok(info.defaultSessionStart, "defaultSessionStart");
  assert.ok(info.defaultPlanOptions, "defaultPlanOptions");
  assert.ok(await client.supports("action_ack"), `supportedFeatures ${info.supportedFeatures}`);
  assert.equal(await client.supports("no_such_feature"), false);
});

test("SimulateFlight with the wall time from the response header", async () => {
  const { response, wallTimeS } = await client.simulateFlightWithWallTime({
    trajectory: hover(1),
    stabiliseDurationS: 0.5,
    holdDurationS: 0.5,
    initialPositionM: vec3(0, 0, 1),
    originPolicy: common.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
  });
  assert.equal(response.status, simulation.SimulationStatus.SIMULATION_STATUS_COMPLETED, response.reason);
  assert.ok(wallTimeS !== undefined && wallTimeS >= 0 && wallTimeS < 60, `wall time ${wallTimeS}`);
});
