// Asks a fwav server for its info and health, then for a 2 m rest-to-rest
// plan, and streams a flatness evaluation of it. Run after `npm run build:dev`:
//   node build/examples/plan.js 127.0.0.1:50051
import { FwavClient, FwavRpcError, flatness, planning, vec3 } from "../src";

async function main(address: string): Promise<number> {
  const client = await FwavClient.connect(address);
  try {
    const info = await client.serverInfo();
    console.log(`fwav ${info.serverVersion} (${info.build}), health ${await client.health()}`);
    console.log(`implemented: ${info.implementedRpcs.join(", ")}`);
    const answer = await client.plan({
      start: { positionM: vec3(0, 0, 1) },
      goal: { positionM: vec3(2, 0, 1) },
      segmentDurationsS: [4],
    });
    console.log(JSON.stringify(planning.PlanTrajectoryResponse.toJSON(answer), null, 2));
    // Only an OK answer has a trajectory (others have an uncertified bestAttempt).
    if (answer.trajectory) {
      const stream = client.streamFlatness({ trajectory: answer.trajectory, sampling: { rateHz: 100 } });
      let peak = 0;
      for await (const s of stream) peak = Math.max(peak, s.flapFrequencyHz);
      const status = flatness.flatnessStatusToJSON(stream.summary!.status);
      console.log(`flatness: ${stream.sampleCount} samples, ${status}, peak flap frequency ${peak.toFixed(2)} Hz`);
    }
    return 0;
  } catch (err) {
    if (!(err instanceof FwavRpcError)) throw err;
    console.error(`error: ${err.message}${err.reason ? ` [${err.reason}]` : ""}`);
    for (const v of err.fieldViolations) console.error(`  field ${v.field}: ${v.description}`);
    return 1;
  } finally {
    client.close();
  }
}

main(process.argv[2] ?? "127.0.0.1:50051").then((code) => process.exit(code));
