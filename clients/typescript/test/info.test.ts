// GetServerInfo and grpc.health.v1.
import assert from "node:assert/strict";
import { after, before, test } from "node:test";
import * as grpc from "@grpc/grpc-js";

import { ALL_RPCS, FwavClient, FwavRpcError, SERVICES, common } from "../src";
import { connect } from "./helpers";

let client: FwavClient;
before(async () => {
  client = await connect();
});
after(() => client.close());

test("server info identifies the API and build", async () => {
  const info = await client.serverInfo();
  assert.equal(info.apiVersion, "fwav.v1");
  assert.match(info.serverVersion, /^\d+\.\d+\.\d+$/);
  assert.match(info.build, /(debug|release)$/);
  // Every RPC of the descriptors, in declaration order, as ALL_RPCS lists them.
  assert.deepEqual(info.implementedRpcs, [...ALL_RPCS]);
});

test("default vehicle has every field set", async () => {
  const v = (await client.serverInfo()).defaultVehicle;
  assert.ok(v);
  // createBase lists every field of the message (absent ones undefined).
  const fields = Object.keys(common.VehicleParameters.fromPartial({}));
  assert.equal(fields.length, 17);
  for (const k of fields) assert.notEqual((v as unknown as Record<string, unknown>)[k], undefined, `defaultVehicle.${k}`);
  assert.equal(v.massKg, 0.029);
  assert.equal(v.gravityMPerS2, 9.8);
  assert.ok(v.flapFrequencyMinHz! >= 0 && v.flapFrequencyMinHz! < v.flapFrequencyMaxHz!);
});

test("limits are positive and follow the server flags", async () => {
  const info = await client.serverInfo();
  const limits = info.limits;
  assert.ok(limits);
  for (const [k, value] of Object.entries(limits)) assert.ok((value as number) > 0, `limits.${k}`);
  const expected = process.env.FWAV_EXPECT_MAX_CONTROL_SESSIONS;
  if (expected !== undefined) assert.equal(limits.maxControlSessions, Number(expected));
  assert.ok(info.defaultGains, "defaultGains");
});

test("health of the server and of each service", async () => {
  assert.equal(await client.health(), "SERVING");
  for (const s of SERVICES) assert.equal(await client.health(s), "SERVING", s);
});

test("health of an unknown service is NOT_FOUND", async () => {
  await assert.rejects(client.health("fwav.v1.NoSuchService"), (e: unknown) => {
    assert.ok(e instanceof FwavRpcError);
    assert.equal(e.code, grpc.status.NOT_FOUND);
    return true;
  });
});
