// ALL_RPCS and SERVICES come from the generated service definitions: they
// name every method `path` of the generated fwav.v1 modules, once each,
// grouped by service in declaration order, and each service's grpc-js
// client has that service name. No server is needed.
import assert from "node:assert/strict";
import { test } from "node:test";

import { ALL_RPCS, SERVICES, common, control, evaluation, flatness, fleet, info, planning, simulation } from "../src";

/** Every generated service definition in the fwav.v1 modules: an object whose values are methods with a `path`. */
function definitions(): Record<string, { path: string }>[] {
  const modules: Record<string, unknown>[] = [common, planning, flatness, control, simulation, evaluation, fleet, info];
  const found: Record<string, { path: string }>[] = [];
  for (const m of modules) {
    for (const value of Object.values(m)) {
      if (typeof value !== "object" || value === null) continue;
      const methods = Object.values(value as Record<string, unknown>);
      if (methods.length > 0 && methods.every((x) => typeof x === "object" && x !== null && "path" in x)) {
        found.push(value as Record<string, { path: string }>);
      }
    }
  }
  return found;
}

test("ALL_RPCS and SERVICES cover every generated service once", () => {
  const paths = definitions().flatMap((d) => Object.values(d).map((m) => m.path.slice(1)));
  assert.deepEqual([...ALL_RPCS].sort(), [...new Set(paths)].sort());
  assert.equal(new Set(ALL_RPCS).size, ALL_RPCS.length);
  const services = [...new Set(paths.map((p) => p.slice(0, p.indexOf("/"))))];
  assert.deepEqual([...SERVICES].sort(), services.sort());
  assert.equal(new Set(SERVICES).size, SERVICES.length);
});

test("ALL_RPCS is grouped by service, in SERVICES order", () => {
  const services = ALL_RPCS.map((r) => r.slice(0, r.indexOf("/")));
  assert.deepEqual([...new Set(services)], [...SERVICES]);
  const order = SERVICES as readonly string[];
  assert.deepEqual(services, [...services].sort((a, b) => order.indexOf(a) - order.indexOf(b)));
  assert.equal(ALL_RPCS[0], "fwav.v1.PlanningService/PlanTrajectory");
  assert.equal(ALL_RPCS[ALL_RPCS.length - 1], "fwav.v1.InfoService/GetServerInfo");
});

test("the grpc-js clients are constructed for the listed service names", () => {
  const clients = [
    planning.PlanningServiceClient,
    flatness.FlatnessServiceClient,
    control.ControlServiceClient,
    simulation.SimulationServiceClient,
    evaluation.EvaluationServiceClient,
    fleet.FleetServiceClient,
    info.InfoServiceClient,
  ];
  assert.deepEqual(
    clients.map((c) => c.serviceName),
    [...SERVICES],
  );
});
