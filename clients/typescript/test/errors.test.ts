// FwavRpcError decodes google.rpc.ErrorInfo (reason, domain, metadata) and
// BadRequest from grpc-status-details-bin. The server tests need a server
// that attaches ErrorInfo to every error (domain "fwav.v1").
import assert from "node:assert/strict";
import { after, before, test } from "node:test";
import * as grpc from "@grpc/grpc-js";

import { ERROR_DOMAIN, FwavClient, FwavRpcError, common, vec3 } from "../src";
import { BadRequest, ErrorInfo } from "../src/gen/google/rpc/error_details";
import { Status } from "../src/gen/google/rpc/status";
import { assertInvalidArgument, connect, hover } from "./helpers";

let client: FwavClient;
before(async () => {
  client = await connect();
});
after(() => client.close());

function serviceError(code: grpc.status, details: string, status: Status): grpc.ServiceError {
  const metadata = new grpc.Metadata();
  metadata.set("grpc-status-details-bin", Buffer.from(Status.encode(status).finish()));
  return Object.assign(new Error(details), { code, details, metadata });
}

test("ErrorInfo and field violations are decoded", () => {
  const status: Status = {
    code: grpc.status.INVALID_ARGUMENT,
    message: "limits.max_acceleration_m_per_s2: must be > 0",
    details: [
      {
        typeUrl: "type.googleapis.com/google.rpc.BadRequest",
        value: Buffer.from(BadRequest.encode({
          fieldViolations: [{ field: "limits.max_acceleration_m_per_s2", description: "must be > 0", reason: "", localizedMessage: undefined }],
        }).finish()),
      },
      {
        typeUrl: "type.googleapis.com/google.rpc.ErrorInfo",
        value: Buffer.from(ErrorInfo.encode({ reason: "INVALID_FIELD", domain: "fwav.v1", metadata: { field: "limits" } }).finish()),
      },
    ],
  };
  const err = FwavRpcError.from(serviceError(grpc.status.INVALID_ARGUMENT, status.message, status));
  assert.equal(err.code, grpc.status.INVALID_ARGUMENT);
  assert.equal(err.reason, "INVALID_FIELD");
  assert.equal(err.domain, ERROR_DOMAIN);
  assert.deepEqual(err.metadata, { field: "limits" });
  assert.equal(err.errorReason, common.ErrorReason.ERROR_REASON_INVALID_FIELD);
  assert.deepEqual(err.fieldViolations, [{ field: "limits.max_acceleration_m_per_s2", description: "must be > 0" }]);
});

test("an unknown reason maps to UNSPECIFIED; no details, no ErrorInfo", () => {
  const status: Status = {
    code: grpc.status.UNAVAILABLE,
    message: "x",
    details: [
      {
        typeUrl: "type.googleapis.com/google.rpc.ErrorInfo",
        value: Buffer.from(ErrorInfo.encode({ reason: "SOMETHING_NEW", domain: "fwav.v1", metadata: {} }).finish()),
      },
    ],
  };
  const err = FwavRpcError.from(serviceError(grpc.status.UNAVAILABLE, "x", status));
  assert.equal(err.reason, "SOMETHING_NEW");
  assert.equal(err.errorReason, common.ErrorReason.ERROR_REASON_UNSPECIFIED);
  const bare = new FwavRpcError(grpc.status.INTERNAL, "no details");
  assert.equal(bare.reason, "");
  assert.equal(bare.domain, "");
  assert.deepEqual(bare.metadata, {});
  assert.equal(bare.errorInfo, undefined);
});

function assertErrorInfo(err: FwavRpcError, reason: string): void {
  assert.equal(err.domain, ERROR_DOMAIN, `no fwav.v1 ErrorInfo on ${err.message}`);
  assert.equal(err.reason, reason);
  assert.equal(err.errorReason, common.errorReasonFromJSON(`ERROR_REASON_${reason}`));
}

test("an invalid field carries ErrorInfo INVALID_FIELD", async () => {
  const err = await assertInvalidArgument(
    client.plan({ start: { positionM: vec3(0, 0, 1) }, goal: { positionM: vec3(2, 0, 1) }, segmentDurationsS: [-1] }),
    "segment_durations_s",
  );
  assertErrorInfo(err, "INVALID_FIELD");
  const flat = await assertInvalidArgument(client.evaluateFlatness({ trajectory: hover(2), sampling: { rateHz: 0 } }), "rate_hz");
  assertErrorInfo(flat, "INVALID_FIELD");
});
