package fwavclient_test

// Tests of the revised v1 contract: the boundary oneofs and best_attempt,
// the streaming helpers, command ids with their ActionResults, required
// features and ErrorInfo. Those against the server that need streaming,
// action acknowledgements, feature refusal or ErrorInfo are not keyed on
// supported_features: the helpers must work.

import (
	"errors"
	"io"
	"slices"
	"strings"
	"testing"

	"google.golang.org/genproto/googleapis/rpc/errdetails"
	"google.golang.org/grpc"
	"google.golang.org/grpc/codes"
	"google.golang.org/grpc/metadata"
	"google.golang.org/grpc/status"
	"google.golang.org/protobuf/proto"

	"github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

// --- PlanTrajectory shapes ----------------------------------------------------

func TestPlanFreeGoalVelocity(t *testing.T) {
	c, ctx := setup(t)
	req := planRequest(4)
	req.Goal.Velocity = &fwavv1.BoundaryState_FreeVelocity{FreeVelocity: &fwavv1.Free{}}
	resp, err := c.Planning.PlanTrajectory(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.PlanStatus_PLAN_STATUS_OK || resp.GetTrajectory() == nil || resp.GetBestAttempt() != nil {
		t.Fatalf("status %v (%s), trajectory %v, best attempt %v", resp.GetStatus(), resp.GetReason(), resp.GetTrajectory() != nil, resp.GetBestAttempt() != nil)
	}
	fixed, err := c.Planning.PlanTrajectory(ctx, planRequest(4))
	if err != nil {
		t.Fatal(err)
	}
	if proto.Equal(resp.GetTrajectory(), fixed.GetTrajectory()) {
		t.Error("a free goal velocity gave the rest-to-rest trajectory")
	}
}

var excessMember = map[fwavv1.ConstraintKind]string{
	fwavv1.ConstraintKind_CONSTRAINT_KIND_HORIZONTAL_SPEED: "excess_m_per_s",
	fwavv1.ConstraintKind_CONSTRAINT_KIND_VERTICAL_SPEED:   "excess_m_per_s",
	fwavv1.ConstraintKind_CONSTRAINT_KIND_HEADING_RATE:     "excess_rad_per_s",
	fwavv1.ConstraintKind_CONSTRAINT_KIND_ACCELERATION:     "excess_m_per_s2",
	fwavv1.ConstraintKind_CONSTRAINT_KIND_OBSTACLE:         "excess_m",
	fwavv1.ConstraintKind_CONSTRAINT_KIND_EQUALITY:         "excess_relative",
}

func TestInfeasiblePlanHasBestAttempt(t *testing.T) {
	c, ctx := setup(t)
	req := planRequest(4)
	limit := 0.1 // 2 m in 4 s cannot stay under 0.1 m/s
	req.Limits = &fwavv1.PlanLimits{MaxHorizontalSpeedMPerS: &limit}
	resp, err := c.Planning.PlanTrajectory(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.PlanStatus_PLAN_STATUS_INFEASIBLE || resp.GetReason() == "" {
		t.Fatalf("status %v (%s)", resp.GetStatus(), resp.GetReason())
	}
	if resp.GetTrajectory() != nil {
		t.Error("a non-OK answer carries a trajectory")
	}
	if len(resp.GetBestAttempt().GetSegments()) == 0 || len(resp.GetViolations()) == 0 {
		t.Fatalf("best attempt %v, violations %v", resp.GetBestAttempt(), resp.GetViolations())
	}
	found := false
	for _, v := range resp.GetViolations() {
		m := v.ProtoReflect()
		if f := m.WhichOneof(m.Descriptor().Oneofs().ByName("excess_amount")); f != nil && string(f.Name()) != excessMember[v.GetKind()] {
			t.Errorf("violation %v: excess in %s", v.GetKind(), f.Name())
		}
		if v.GetKind() == fwavv1.ConstraintKind_CONSTRAINT_KIND_HORIZONTAL_SPEED && v.GetExcessMPerS() > 0 {
			found = true
		}
	}
	if !found {
		t.Errorf("no horizontal speed violation with excess_m_per_s: %v", resp.GetViolations())
	}
}

func TestServerInfoDefaultsAndFeatures(t *testing.T) {
	c, ctx := setup(t)
	info, err := c.ServerInfo(ctx)
	if err != nil {
		t.Fatal(err)
	}
	if info.GetDefaultSessionStart() == nil || info.GetDefaultPlanOptions() == nil {
		t.Errorf("default_session_start %v, default_plan_options %v", info.GetDefaultSessionStart(), info.GetDefaultPlanOptions())
	}
	ok, err := c.Supports(ctx, "action_ack")
	if err != nil || !ok {
		t.Errorf("Supports(action_ack) = %v, %v; supported_features %v", ok, err, info.GetSupportedFeatures())
	}
	if ok, _ := c.Supports(ctx, "no_such_feature"); ok {
		t.Error("Supports(no_such_feature)")
	}
}

func TestSimulateWithWallTime(t *testing.T) {
	c, ctx := setup(t)
	resp, seconds, err := c.SimulateWithWallTime(ctx, hoverSimulation(0))
	if err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.SimulationStatus_SIMULATION_STATUS_COMPLETED || !(seconds >= 0 && seconds < 60) {
		t.Errorf("status %v, wall time %v s", resp.GetStatus(), seconds)
	}
}

// --- streaming -------------------------------------------------------------

func hoverSimulation(traceRateHz float64) *fwavv1.SimulateFlightRequest {
	stab, hold := 0.5, 0.5
	return &fwavv1.SimulateFlightRequest{
		Trajectory: hover(1), StabiliseDurationS: &stab, HoldDurationS: &hold,
		InitialPositionM: v3(0, 0, 1), OriginPolicy: fwavv1.OriginPolicy_ORIGIN_POLICY_ABSOLUTE, Seed: 7,
		TraceRateHz: traceRateHz,
	}
}

func TestStreamFlatnessEqualsEvaluateFlatness(t *testing.T) {
	c, ctx := setup(t)
	eval := &fwavv1.EvaluateFlatnessRequest{Trajectory: hover(2), Sampling: &fwavv1.Sampling{RateHz: 10}}
	unary, err := c.Flatness.EvaluateFlatness(ctx, eval)
	if err != nil {
		t.Fatal(err)
	}
	per := uint32(4)
	var samples []*fwavv1.FlatnessSample
	summary, err := c.StreamFlatness(ctx, &fwavv1.StreamFlatnessRequest{Request: eval, SamplesPerChunk: &per}, func(s *fwavv1.FlatnessSample) error {
		samples = append(samples, s)
		return nil
	})
	if err != nil {
		t.Fatal(err)
	}
	if len(samples) != len(unary.GetSamples()) || summary.GetSampleCount() != 21 {
		t.Fatalf("%d samples (summary %d), unary %d", len(samples), summary.GetSampleCount(), len(unary.GetSamples()))
	}
	for i := range samples {
		if !proto.Equal(samples[i], unary.GetSamples()[i]) {
			t.Fatalf("sample %d differs: %v vs %v", i, samples[i], unary.GetSamples()[i])
		}
	}
	if summary.GetStatus() != unary.GetStatus() || summary.GetReason() != unary.GetReason() || !proto.Equal(summary.GetFeasibility(), unary.GetFeasibility()) {
		t.Errorf("summary %v, unary status %v", summary, unary.GetStatus())
	}
}

func TestCollectFlatnessAndStop(t *testing.T) {
	c, ctx := setup(t)
	req := &fwavv1.StreamFlatnessRequest{Request: &fwavv1.EvaluateFlatnessRequest{Trajectory: hover(1), Sampling: &fwavv1.Sampling{RateHz: 20}}}
	samples, summary, err := c.CollectFlatness(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	if len(samples) != 21 || summary.GetStatus() != fwavv1.FlatnessStatus_FLATNESS_STATUS_FEASIBLE {
		t.Errorf("%d samples, summary %v", len(samples), summary)
	}
	stop := errors.New("enough")
	n := 0
	_, err = c.StreamFlatness(ctx, req, func(*fwavv1.FlatnessSample) error {
		n++
		if n == 3 {
			return stop
		}
		return nil
	})
	if !errors.Is(err, stop) || n != 3 {
		t.Errorf("stopping after 3 samples: %d, %v", n, err)
	}
}

func TestStreamFlatnessBadRate(t *testing.T) {
	c, ctx := setup(t)
	_, _, err := c.CollectFlatness(ctx, &fwavv1.StreamFlatnessRequest{Request: &fwavv1.EvaluateFlatnessRequest{Trajectory: hover(1), Sampling: &fwavv1.Sampling{RateHz: 0}}})
	requireInvalidArgument(t, err, "rate_hz")
}

func TestStreamSimulationEqualsSimulateFlight(t *testing.T) {
	c, ctx := setup(t)
	req := hoverSimulation(50)
	unary, err := c.Simulation.SimulateFlight(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	per := uint32(16)
	var trailer metadata.MD
	trace, summary, err := c.CollectSimulation(ctx, &fwavv1.StreamSimulationRequest{Request: req, SamplesPerChunk: &per}, grpc.Trailer(&trailer))
	if err != nil {
		t.Fatal(err)
	}
	if len(trace) != len(unary.GetTrace()) || len(trace) <= 16 || summary.GetSampleCount() != uint64(len(trace)) {
		t.Fatalf("%d trace samples (summary %d), unary %d", len(trace), summary.GetSampleCount(), len(unary.GetTrace()))
	}
	for i := range trace {
		if !proto.Equal(trace[i], unary.GetTrace()[i]) {
			t.Fatalf("trace sample %d differs", i)
		}
	}
	if summary.GetStatus() != unary.GetStatus() || summary.GetStatus() != fwavv1.SimulationStatus_SIMULATION_STATUS_COMPLETED ||
		!proto.Equal(summary.GetReport(), unary.GetReport()) || summary.GetStoppedAtS() != unary.GetStoppedAtS() {
		t.Errorf("summary %v vs unary status %v, stopped at %v", summary, unary.GetStatus(), unary.GetStoppedAtS())
	}
	if s, err := fwavclient.HeaderSeconds(trailer, fwavclient.WallTimeHeader); err != nil || s < 0 || s > 60 {
		t.Errorf("wall time trailer %v s, %v (trailer %v)", s, err, trailer)
	}
}

// scripted stands in for a StreamFlatness client stream.
type scripted struct {
	grpc.ClientStream
	msgs []*fwavv1.StreamFlatnessResponse
}

func (s *scripted) Recv() (*fwavv1.StreamFlatnessResponse, error) {
	if len(s.msgs) == 0 {
		return nil, io.EOF
	}
	m := s.msgs[0]
	s.msgs = s.msgs[1:]
	return m, nil
}

func chunk(first uint64, times ...float64) *fwavv1.StreamFlatnessResponse {
	c := &fwavv1.FlatnessChunk{FirstIndex: first}
	for _, t := range times {
		c.Samples = append(c.Samples, &fwavv1.FlatnessSample{TimeS: t})
	}
	return &fwavv1.StreamFlatnessResponse{Message: &fwavv1.StreamFlatnessResponse_Chunk{Chunk: c}}
}

func summaryMsg(n uint64) *fwavv1.StreamFlatnessResponse {
	return &fwavv1.StreamFlatnessResponse{Message: &fwavv1.StreamFlatnessResponse_Summary{Summary: &fwavv1.FlatnessSummary{SampleCount: n}}}
}

func TestReadStreamScripted(t *testing.T) {
	var times []float64
	summary, err := fwavclient.ReadFlatnessStream(&scripted{msgs: []*fwavv1.StreamFlatnessResponse{chunk(0, 0, 0.1), chunk(2, 0.2), summaryMsg(3)}}, func(s *fwavv1.FlatnessSample) error {
		times = append(times, s.GetTimeS())
		return nil
	})
	if err != nil || summary.GetSampleCount() != 3 || !slices.Equal(times, []float64{0, 0.1, 0.2}) {
		t.Errorf("summary %v, times %v, err %v", summary, times, err)
	}
	for name, msgs := range map[string][]*fwavv1.StreamFlatnessResponse{
		"without a summary":              {chunk(0, 0, 0.1)},
		"starts at sample 2, expected 1": {chunk(0, 0), chunk(2, 0.2), summaryMsg(2)},
		"counts 5 samples, 1 were":       {chunk(0, 0), summaryMsg(5)},
		"after the summary":              {chunk(0, 0), summaryMsg(1), chunk(1, 0.1)},
	} {
		_, err := fwavclient.ReadFlatnessStream(&scripted{msgs: msgs}, nil)
		if !errors.Is(err, fwavclient.ErrIncompleteStream) || !strings.Contains(err.Error(), name) {
			t.Errorf("%s: got %v", name, err)
		}
	}
}

// --- errors ------------------------------------------------------------------

func TestParseErrorDecodesErrorInfo(t *testing.T) {
	st, err := status.New(codes.InvalidArgument, "features: unknown").WithDetails(
		&errdetails.BadRequest{FieldViolations: []*errdetails.BadRequest_FieldViolation{{Field: "start.required_features[0]", Description: "unknown"}}},
		&errdetails.ErrorInfo{Reason: "UNKNOWN_FEATURE", Domain: "fwav.v1", Metadata: map[string]string{"features": "x,y"}},
	)
	if err != nil {
		t.Fatal(err)
	}
	e := fwavclient.ParseError(st.Err())
	if e == nil || e.Code != codes.InvalidArgument || e.Reason != "UNKNOWN_FEATURE" || e.Domain != fwavclient.ErrorDomain ||
		e.Metadata["features"] != "x,y" || len(e.FieldViolations) != 1 || e.ErrorReason() != fwavv1.ErrorReason_ERROR_REASON_UNKNOWN_FEATURE {
		t.Fatalf("parsed %+v", e)
	}
	if status.Code(e) != codes.InvalidArgument || fwavclient.ErrorInfo(st.Err()).GetReason() != "UNKNOWN_FEATURE" {
		t.Errorf("status.Code(*Error) = %v", status.Code(e))
	}
	if fwavclient.ParseError(nil) != nil || fwavclient.ParseError(errors.New("plain")) != nil {
		t.Error("ParseError of a nil or plain error")
	}
	bare := fwavclient.ParseError(status.Error(codes.Internal, "x"))
	if bare.Reason != "" || bare.Info != nil || bare.ErrorReason() != fwavv1.ErrorReason_ERROR_REASON_UNSPECIFIED {
		t.Errorf("bare %+v", bare)
	}
}

func requireErrorInfo(t *testing.T, err error, reason string) *fwavclient.Error {
	t.Helper()
	e := fwavclient.ParseError(err)
	if e == nil {
		t.Fatalf("no status in %v", err)
	}
	if e.Domain != fwavclient.ErrorDomain || e.Reason != reason {
		t.Fatalf("ErrorInfo domain %q reason %q, want fwav.v1 %s (%v)", e.Domain, e.Reason, reason, err)
	}
	return e
}

func TestInvalidFieldCarriesErrorInfo(t *testing.T) {
	c, ctx := setup(t)
	_, err := c.Planning.PlanTrajectory(ctx, planRequest(-1))
	requireInvalidArgument(t, err, "segment_durations_s")
	requireErrorInfo(t, err, "INVALID_FIELD")
	_, err = c.Flatness.EvaluateFlatness(ctx, &fwavv1.EvaluateFlatnessRequest{Trajectory: hover(2), Sampling: &fwavv1.Sampling{RateHz: 0}})
	requireErrorInfo(t, err, "INVALID_FIELD")
}

// --- control: command ids, ActionResults, required features -------------------

func waitForBegin() *fwavv1.SessionStart {
	s := sessionStart(2)
	s.StartMode = fwavv1.StartMode_START_MODE_WAIT_FOR_BEGIN
	return s
}

func TestCommandIDsCountUpFromOne(t *testing.T) {
	c, ctx := setup(t)
	session, err := c.TrackControl(ctx, waitForBegin())
	if err != nil {
		t.Fatal(err)
	}
	defer session.Close()
	var ids []uint64
	for i := 0; i < 2; i++ {
		id, err := session.SendAction(fwavv1.ClientAction_CLIENT_ACTION_HOLD)
		if err != nil {
			t.Fatal(err)
		}
		ids = append(ids, id)
	}
	if err := session.SendActionWithID(fwavv1.ClientAction_CLIENT_ACTION_HOLD, 77); err != nil {
		t.Fatal(err)
	}
	id, err := session.SendAction(fwavv1.ClientAction_CLIENT_ACTION_HOLD)
	if err != nil {
		t.Fatal(err)
	}
	ids = append(ids, id)
	if !slices.Equal(ids, []uint64{1, 2, 3}) || !slices.Equal(session.PendingActions(), []uint64{1, 2, 77, 3}) {
		t.Errorf("ids %v, pending %v", ids, session.PendingActions())
	}
}

func TestBeginTrackingAcknowledged(t *testing.T) {
	c, ctx := setup(t)
	session, err := c.TrackControl(ctx, waitForBegin())
	if err != nil {
		t.Fatal(err)
	}
	cmd, err := session.SendState(hoverState(10, 0))
	if err != nil {
		t.Fatal(err)
	}
	if cmd.GetMode() != fwavv1.ControlMode_CONTROL_MODE_STABILISING || len(cmd.GetActionResults()) != 0 {
		t.Errorf("first command %v", cmd)
	}
	id, err := session.SendAction(fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING)
	if err != nil {
		t.Fatal(err)
	}
	if _, ok := session.ActionResult(id); ok {
		t.Error("a result before the next message")
	}
	cmd, err = session.SendState(hoverState(11, 0.02))
	if err != nil {
		t.Fatal(err)
	}
	if cmd.GetMode() != fwavv1.ControlMode_CONTROL_MODE_TRACKING || cmd.GetTrigger() != fwavv1.CommandTrigger_COMMAND_TRIGGER_STATE {
		t.Errorf("command after BEGIN_TRACKING: mode %v, trigger %v", cmd.GetMode(), cmd.GetTrigger())
	}
	r, ok := session.ActionResult(id)
	if !ok || len(cmd.GetActionResults()) != 1 || r.GetAction() != fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING ||
		r.GetResult() != fwavv1.ActionResultCode_ACTION_RESULT_CODE_ACCEPTED {
		t.Fatalf("result of command %d: %v (%v); in the command: %v", id, r, ok, cmd.GetActionResults())
	}
	if len(session.PendingActions()) != 0 {
		t.Errorf("pending %v", session.PendingActions())
	}
	if _, err := session.Close(); err != nil {
		t.Fatal(err)
	}
}

func TestActionAcknowledgedInSessionEnd(t *testing.T) {
	c, ctx := setup(t)
	session, err := c.TrackControl(ctx, sessionStart(2))
	if err != nil {
		t.Fatal(err)
	}
	if _, err := session.SendState(hoverState(10, 0)); err != nil {
		t.Fatal(err)
	}
	// Already tracking: BEGIN_TRACKING restarts tracking (ACCEPTED, with a message).
	id, err := session.SendAction(fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING)
	if err != nil {
		t.Fatal(err)
	}
	end, err := session.Close()
	if err != nil {
		t.Fatal(err)
	}
	r, ok := session.ActionResult(id)
	if len(end.GetActionResults()) != 1 || !ok || r.GetResult() != fwavv1.ActionResultCode_ACTION_RESULT_CODE_ACCEPTED || r.GetMessage() == "" {
		t.Errorf("end %v; result %v (%v)", end, r, ok)
	}
}

func TestRequiredFeaturesSupportedAreAccepted(t *testing.T) {
	c, ctx := setup(t)
	info, err := c.ServerInfo(ctx)
	if err != nil {
		t.Fatal(err)
	}
	features := info.GetSupportedFeatures()
	session, err := c.TrackControl(ctx, sessionStart(2), fwavclient.RequireFeatures(features...))
	if err != nil {
		t.Fatal(err)
	}
	defer session.Close()
	for _, f := range features {
		if !slices.Contains(session.SupportedFeatures(), f) {
			t.Errorf("SessionAccepted.supported_features %v lacks %q", session.SupportedFeatures(), f)
		}
	}
}

func TestUnknownRequiredFeatureRefused(t *testing.T) {
	c, ctx := setup(t)
	start := sessionStart(2)
	session, err := c.TrackControl(ctx, start, fwavclient.RequireFeatures("action_ack", "no_such_feature_for_tests"))
	if len(start.GetRequiredFeatures()) != 0 {
		t.Errorf("the caller's SessionStart was changed: %v", start.GetRequiredFeatures())
	}
	if err == nil {
		_, _ = session.Close()
		t.Fatal("a SessionStart requiring an unknown feature was accepted")
	}
	if status.Code(err) != codes.InvalidArgument {
		t.Fatalf("want INVALID_ARGUMENT, got %v", err)
	}
	e := requireErrorInfo(t, err, "UNKNOWN_FEATURE")
	if e.Metadata["features"] != "no_such_feature_for_tests" {
		t.Errorf("metadata %v", e.Metadata)
	}
}
