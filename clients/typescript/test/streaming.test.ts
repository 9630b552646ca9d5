// StreamFlatness and StreamSimulation through SampleStream: the samples
// across chunks equal the unary answer's, then the summary; a stream
// without a summary (or with a gap) is an IncompleteStreamError. The server
// tests need a server with the streaming RPCs (feature "streaming_answers").
import assert from "node:assert/strict";
import { Readable } from "node:stream";
import { after, before, test } from "node:test";
import * as grpc from "@grpc/grpc-js";

import { FwavClient, IncompleteStreamError, common, flatness, flatnessStream, simulation, vec3 } from "../src";
import { assertInvalidArgument, connect, hover } from "./helpers";

let client: FwavClient;
before(async () => {
  client = await connect();
});
after(() => client.close());

function hoverSimulation(traceRateHz = 50): simulation.DeepPartial<simulation.SimulateFlightRequest> {
  return {
    trajectory: hover(1),
    stabiliseDurationS: 0.5,
    holdDurationS: 0.5,
    initialPositionM: vec3(0, 0, 1),
    originPolicy: common.OriginPolicy.ORIGIN_POLICY_ABSOLUTE,
    seed: 7,
    traceRateHz,
  };
}

const bytes = (s: flatness.FlatnessSample) => Buffer.from(flatness.FlatnessSample.encode(s).finish()).toString("hex");
const traceBytes = (s: simulation.TraceSample) => Buffer.from(simulation.TraceSample.encode(s).finish()).toString("hex");

test("StreamFlatness: the samples of EvaluateFlatness, then the summary", async () => {
  const request = { trajectory: hover(2), sampling: { rateHz: 10 } };
  const unary = await client.evaluateFlatness(request);
  const stream = client.streamFlatness(request, { samplesPerChunk: 4 });
  const samples: flatness.FlatnessSample[] = [];
  for await (const s of stream) samples.push(s);
  assert.deepEqual(samples.map(bytes), unary.samples.map(bytes));
  assert.ok(stream.chunkCount >= 6, `${stream.chunkCount} chunks`); // 21 samples, at most 4 a chunk
  const summary = stream.summary!;
  assert.ok(summary);
  assert.equal(summary.sampleCount, 21);
  assert.equal(summary.status, unary.status);
  assert.equal(summary.status, flatness.FlatnessStatus.FLATNESS_STATUS_FEASIBLE);
  assert.equal(summary.reason, unary.reason);
  assert.deepEqual(summary.feasibility, unary.feasibility);
});

test("collectFlatness: samples and summary", async () => {
  const { samples, summary } = await client.collectFlatness({ trajectory: hover(1), sampling: { rateHz: 20 } });
  assert.equal(samples.length, 21);
  assert.equal(summary.sampleCount, 21);
  assert.equal(summary.status, flatness.FlatnessStatus.FLATNESS_STATUS_FEASIBLE);
});

test("StreamFlatness: zero rate is INVALID_ARGUMENT with a field violation", async () => {
  await assertInvalidArgument(client.collectFlatness({ trajectory: hover(1), sampling: { rateHz: 0 } }), "rate_hz");
});

test("StreamSimulation: the trace of SimulateFlight, then the summary and the wall time", async () => {
  const request = hoverSimulation();
  const unary = await client.simulateFlight(request);
  const stream = client.streamSimulation(request, { samplesPerChunk: 16 });
  const trace: simulation.TraceSample[] = [];
  for await (const s of stream) trace.push(s);
  assert.deepEqual(trace.map(traceBytes), unary.trace.map(traceBytes));
  assert.ok(trace.length > 16);
  assert.ok(stream.chunkCount >= Math.ceil(trace.length / 16), `${stream.chunkCount} chunks`); // at most 16 a chunk
  const summary = stream.summary!;
  assert.equal(summary.sampleCount, trace.length);
  assert.equal(summary.status, simulation.SimulationStatus.SIMULATION_STATUS_COMPLETED);
  assert.equal(summary.status, unary.status);
  assert.deepEqual(summary.report, unary.report);
  assert.equal(summary.stoppedAtS, unary.stoppedAtS);
  const wall = stream.wallTimeS;
  assert.ok(wall !== undefined && wall >= 0 && wall < 60, `wall time ${wall}`);
});

test("collectSimulation", async () => {
  const { samples, summary } = await client.collectSimulation(hoverSimulation(20));
  assert.equal(summary.status, simulation.SimulationStatus.SIMULATION_STATUS_COMPLETED, summary.reason);
  assert.ok(samples.length > 0 && summary.sampleCount === samples.length);
});

// --- client-side checks on a scripted stream ---------------------------------

function scripted(messages: flatness.StreamFlatnessResponse[]) {
  const r = Readable.from(messages, { objectMode: true }) as Readable & { cancel(): void };
  r.cancel = () => r.destroy();
  return flatnessStream(r as unknown as grpc.ClientReadableStream<flatness.StreamFlatnessResponse>);
}

function chunk(firstIndex: number, ...times: number[]): flatness.StreamFlatnessResponse {
  return {
    message: {
      $case: "chunk",
      chunk: { firstIndex, samples: times.map((timeS) => flatness.FlatnessSample.fromPartial({ timeS })) },
    },
  };
}

function summaryMsg(sampleCount: number): flatness.StreamFlatnessResponse {
  return { message: { $case: "summary", summary: flatness.FlatnessSummary.fromPartial({ sampleCount }) } };
}

test("SampleStream: samples across chunks, then the summary", async () => {
  const { samples, summary } = await scripted([chunk(0, 0, 0.1), chunk(2, 0.2), summaryMsg(3)]).collect();
  assert.deepEqual(
    samples.map((s) => s.timeS),
    [0, 0.1, 0.2],
  );
  assert.equal(summary.sampleCount, 3);
});

for (const [what, messages] of [
  ["without a summary", [chunk(0, 0, 0.1)]],
  ["starts at sample 2, expected 1", [chunk(0, 0), chunk(2, 0.2), summaryMsg(2)]],
  ["counts 5 samples, 1 were received", [chunk(0, 0), summaryMsg(5)]],
  ["a chunk after the summary", [chunk(0, 0), summaryMsg(1), chunk(1, 0.1)]],
] as const) {
  test(`SampleStream: IncompleteStreamError ${what}`, async () => {
    await assert.rejects(scripted([...messages]).collect(), (e: unknown) => {
      assert.ok(e instanceof IncompleteStreamError, String(e));
      assert.equal(e.code, grpc.status.INTERNAL);
      assert.ok(e.message.includes(what), e.message);
      return true;
    });
  });
}
