"""The keying pattern: an RPC the server lists in
GetServerInfo.implemented_rpcs must keep its contract; one it does not list
must answer UNIMPLEMENTED with a reason."""

import grpc
import pytest

from fwav_client import FwavRpcError


def assert_unimplemented(short_name, call):
    """`call()` must fail with UNIMPLEMENTED naming `short_name` and a reason."""
    with pytest.raises(FwavRpcError) as e:
        call()
    err = e.value
    assert err.code == grpc.StatusCode.UNIMPLEMENTED, err
    assert short_name in err.message, err.message
    assert "not implemented" in err.message, err.message
    reason = err.message.split(":", 1)
    assert len(reason) == 2 and reason[1].strip(), f"no reason given: {err.message!r}"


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
