// Shared test helpers: the server address (FWAV_ADDR, set by clients/test.sh),
// the INVALID_ARGUMENT check and trajectory arithmetic.
import assert from "node:assert/strict";
import * as grpc from "@grpc/grpc-js";

import { FwavClient, FwavRpcError, common } from "../src";

export function address(): string {
  const addr = process.env.FWAV_ADDR;
  if (!addr) {
    throw new Error("FWAV_ADDR is not set: run clients/test.sh, or start `fwav serve` and export FWAV_ADDR=127.0.0.1:PORT");
  }
  return addr;
}

export function connect(): Promise<FwavClient> {
  return FwavClient.connect(address(), { timeoutMs: 120_000 });
}

/** `promise` must reject with INVALID_ARGUMENT carrying a BadRequest field violation naming `fieldPart`. */
export async function assertInvalidArgument(promise: Promise<unknown>, fieldPart: string): Promise<FwavRpcError> {
  const err = await promise.then(
    () => assert.fail("a bad request was accepted"),
    (e: unknown) => e,
  );
  assert.ok(err instanceof FwavRpcError, String(err));
  assert.equal(err.code, grpc.status.INVALID_ARGUMENT, err.message);
  assert.ok(err.status, "no grpc-status-details-bin trailer");
  assert.equal(err.status.code, grpc.status.INVALID_ARGUMENT);
  assert.ok(
    err.fieldViolations.some((v) => v.field.includes(fieldPart)),
    `no violation naming ${fieldPart}: ${JSON.stringify(err.fieldViolations)}`,
  );
  for (const v of err.fieldViolations) assert.ok(v.description, `violation of ${v.field} has no description`);
  return err;
}

export function near(actual: number, expected: number, tol: number, what = "value"): void {
  assert.ok(Math.abs(actual - expected) <= tol, `${what}: ${actual}, want ${expected} +- ${tol}`);
}

export function hover(durationS = 2, z = 1): common.Trajectory {
  return { segments: [{ durationS, x: [0], y: [0], z: [z] }] };
}

export function polyEval(c: number[], t: number): number {
  return c.reduceRight((acc, ck) => acc * t + ck, 0);
}

export function deriv(c: number[]): number[] {
  return c.slice(1).map((ck, k) => (k + 1) * ck);
}
