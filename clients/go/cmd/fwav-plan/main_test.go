package main

import (
	"bytes"
	"os"
	"path/filepath"
	"slices"
	"strings"
	"testing"

	"google.golang.org/protobuf/encoding/protojson"

	fwavv1 "github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

func addr(t *testing.T) string {
	a := os.Getenv("FWAV_ADDR")
	if a == "" {
		t.Fatal("FWAV_ADDR is not set: run clients/test.sh")
	}
	return a
}

func TestInfo(t *testing.T) {
	var out, errOut bytes.Buffer
	if code := run([]string{"-addr", addr(t), "-info"}, &out, &errOut); code != 0 {
		t.Fatalf("exit %d: %s", code, errOut.String())
	}
	var info fwavv1.GetServerInfoResponse
	if err := protojson.Unmarshal(out.Bytes(), &info); err != nil {
		t.Fatalf("output is not GetServerInfoResponse JSON: %v\n%s", err, out.String())
	}
	if info.GetApiVersion() != "fwav.v1" {
		t.Errorf("api_version %q", info.GetApiVersion())
	}
	if !slices.Equal(info.GetImplementedRpcs(), fwavclient.AllRPCs) {
		t.Errorf("implemented_rpcs %v, want %v", info.GetImplementedRpcs(), fwavclient.AllRPCs)
	}
}

func TestDefaultPlan(t *testing.T) {
	var out, errOut bytes.Buffer
	if code := run([]string{"-addr", addr(t)}, &out, &errOut); code != 0 {
		t.Fatalf("exit %d: %s", code, errOut.String())
	}
	var resp fwavv1.PlanTrajectoryResponse
	if err := protojson.Unmarshal(out.Bytes(), &resp); err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.PlanStatus_PLAN_STATUS_OK {
		t.Errorf("status %v: %s", resp.GetStatus(), resp.GetReason())
	}
}

func TestBadRequestFileIsUsageError(t *testing.T) {
	path := filepath.Join(t.TempDir(), "req.json")
	if err := os.WriteFile(path, []byte(`{"no_such_field": 1}`), 0o600); err != nil {
		t.Fatal(err)
	}
	var out, errOut bytes.Buffer
	if code := run([]string{"-addr", addr(t), "-request", path}, &out, &errOut); code != 2 {
		t.Fatalf("want exit 2, got %d: %s", code, errOut.String())
	}
}

func TestInvalidRequestShowsFieldViolation(t *testing.T) {
	path := filepath.Join(t.TempDir(), "req.json")
	body := `{"start": {"position_m": {"z": 1}}, "goal": {"position_m": {"x": 2, "z": 1}}, "segment_durations_s": [-1]}`
	if err := os.WriteFile(path, []byte(body), 0o600); err != nil {
		t.Fatal(err)
	}
	var out, errOut bytes.Buffer
	code := run([]string{"-addr", addr(t), "-request", path}, &out, &errOut)
	if code != 1 {
		t.Fatalf("want exit 1, got %d: %s", code, errOut.String())
	}
	if !strings.Contains(errOut.String(), "InvalidArgument") || !strings.Contains(errOut.String(), "field segment_durations_s") {
		t.Errorf("stderr lacks the field violation: %s", errOut.String())
	}
}
