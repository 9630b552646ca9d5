"""Assertions shared by the tests against the server."""

import grpc
import pytest

from fwav_client import FwavRpcError


def assert_invalid_argument(call, field_part):
    """`call()` must fail with INVALID_ARGUMENT carrying a google.rpc.BadRequest
    field violation whose field path contains `field_part`."""
    with pytest.raises(FwavRpcError) as e:
        call()
    err = e.value
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT, err
    assert err.status is not None, "no grpc-status-details-bin trailer"
    assert err.status.code == grpc.StatusCode.INVALID_ARGUMENT.value[0]
    fields = [v.field for v in err.field_violations]
    assert any(field_part in f for f in fields), (fields, err.message)
    assert all(v.description for v in err.field_violations)
    return err
