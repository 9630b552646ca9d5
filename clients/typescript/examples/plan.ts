// Asks a fwav server for its info and health, then for a 2 m rest-to-rest
// plan. Run after `npm run build`:
//   node dist/examples/plan.js 127.0.0.1:50051
import { FwavClient, FwavRpcError, planning, vec3 } from "../src";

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
    return 0;
  } catch (err) {
    if (!(err instanceof FwavRpcError)) throw err;
    console.error(`error: ${err.message}`);
    for (const v of err.fieldViolations) console.error(`  field ${v.field}: ${v.description}`);
    return 1;
  } finally {
    client.close();
  }
}

main(process.argv[2] ?? "127.0.0.1:50051").then((code) => process.exit(code));
