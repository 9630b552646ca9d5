package fwavclient_test

// Tests against a real `fwav serve` named by FWAV_ADDR (clients/test.sh
// starts one). The server implements every RPC of fwav.v1
// (implemented_rpcs equals fwavclient.AllRPCs, from the descriptors), and
// each RPC must keep its contract.

import (
	"context"
	"fmt"
	"io"
	"math"
	"os"
	"slices"
	"strconv"
	"strings"
	"testing"
	"time"

	"google.golang.org/grpc/codes"
	healthpb "google.golang.org/grpc/health/grpc_health_v1"
	"google.golang.org/grpc/status"
	"google.golang.org/protobuf/proto"
	"google.golang.org/protobuf/reflect/protoreflect"

	"github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

var addr string

func TestMain(m *testing.M) {
	addr = os.Getenv("FWAV_ADDR")
	if addr == "" {
		fmt.Fprintln(os.Stderr, "FWAV_ADDR is not set: run clients/test.sh, or start `fwav serve` and export FWAV_ADDR=127.0.0.1:PORT")
		os.Exit(1)
	}
	os.Exit(m.Run())
}

func setup(t *testing.T) (*fwavclient.Client, context.Context) {
	t.Helper()
	c, err := fwavclient.Dial(addr)
	if err != nil {
		t.Fatal(err)
	}
	t.Cleanup(func() { _ = c.Close() })
	ctx, cancel := context.WithTimeout(context.Background(), 60*time.Second)
	t.Cleanup(cancel)
	return c, ctx
}

func requireInvalidArgument(t *testing.T, err error, fieldPart string) {
	t.Helper()
	if status.Code(err) != codes.InvalidArgument {
		t.Fatalf("want INVALID_ARGUMENT, got %v", err)
	}
	vs := fwavclient.FieldViolations(err)
	if len(vs) == 0 {
		t.Fatalf("no google.rpc.BadRequest field violation in %v", err)
	}
	for _, v := range vs {
		if v.GetDescription() == "" {
			t.Errorf("violation of %q has no description", v.GetField())
		}
		if strings.Contains(v.GetField(), fieldPart) {
			return
		}
	}
	t.Fatalf("no violation naming %q: %v", fieldPart, vs)
}

func near(a, b, tol float64) bool { return math.Abs(a-b) <= tol }

func v3(x, y, z float64) *fwavv1.Vector3 { return &fwavv1.Vector3{X: x, Y: y, Z: z} }

func hover(duration float64) *fwavv1.Trajectory {
	return &fwavv1.Trajectory{Segments: []*fwavv1.PolynomialSegment{
		{DurationS: duration, X: []float64{0}, Y: []float64{0}, Z: []float64{1}},
	}}
}

func polyEval(c []float64, t float64) float64 {
	v := 0.0
	for k := len(c) - 1; k >= 0; k-- {
		v = v*t + c[k]
	}
	return v
}

func deriv(c []float64) []float64 {
	if len(c) < 2 {
		return nil
	}
	out := make([]float64, len(c)-1)
	for k := 1; k < len(c); k++ {
		out[k-1] = float64(k) * c[k]
	}
	return out
}

// --- GetServerInfo and health ----------------------------------------------

func TestServerInfo(t *testing.T) {
	c, ctx := setup(t)
	info, err := c.ServerInfo(ctx)
	if err != nil {
		t.Fatal(err)
	}
	if info.GetApiVersion() != "fwav.v1" {
		t.Errorf("api_version = %q", info.GetApiVersion())
	}
	parts := strings.Split(info.GetServerVersion(), ".")
	if len(parts) != 3 {
		t.Errorf("server_version = %q, want MAJOR.MINOR.PATCH", info.GetServerVersion())
	}
	for _, p := range parts {
		if _, err := strconv.Atoi(p); err != nil {
			t.Errorf("server_version = %q", info.GetServerVersion())
		}
	}
	if !strings.HasSuffix(info.GetBuild(), "debug") && !strings.HasSuffix(info.GetBuild(), "release") {
		t.Errorf("build = %q", info.GetBuild())
	}
	// The server implements every RPC of the descriptors, in their order.
	if rpcs := info.GetImplementedRpcs(); !slices.Equal(rpcs, fwavclient.AllRPCs) {
		t.Errorf("implemented_rpcs = %v, want every RPC of fwav.v1 in declaration order %v", rpcs, fwavclient.AllRPCs)
	}
	// Every field of the default vehicle is set.
	v := info.GetDefaultVehicle().ProtoReflect()
	fields := v.Descriptor().Fields()
	for i := 0; i < fields.Len(); i++ {
		if !v.Has(fields.Get(i)) {
			t.Errorf("default_vehicle.%s not set", fields.Get(i).Name())
		}
	}
	dv := info.GetDefaultVehicle()
	if !near(dv.GetMassKg(), 0.029, 1e-12) || !near(dv.GetGravityMPerS2(), 9.8, 1e-12) {
		t.Errorf("mass %v kg, gravity %v m/s^2; the paper gives 0.029 and 9.8", dv.GetMassKg(), dv.GetGravityMPerS2())
	}
	// Every limit is positive; max_control_sessions follows the server flag.
	l := info.GetLimits().ProtoReflect()
	lf := l.Descriptor().Fields()
	for i := 0; i < lf.Len(); i++ {
		f := lf.Get(i)
		var positive bool
		switch f.Kind() {
		case protoreflect.DoubleKind:
			positive = l.Get(f).Float() > 0
		default:
			positive = l.Get(f).Uint() > 0
		}
		if !positive {
			t.Errorf("limits.%s is not positive", f.Name())
		}
	}
	if want := os.Getenv("FWAV_EXPECT_MAX_CONTROL_SESSIONS"); want != "" {
		if got := strconv.FormatUint(uint64(info.GetLimits().GetMaxControlSessions()), 10); got != want {
			t.Errorf("max_control_sessions = %s, server started with %s", got, want)
		}
	}
	if info.GetDefaultGains() == nil {
		t.Error("default_gains absent")
	}
}

func TestHealth(t *testing.T) {
	c, ctx := setup(t)
	for _, s := range append([]string{""}, fwavclient.Services...) {
		st, err := c.HealthCheck(ctx, s)
		if err != nil {
			t.Fatalf("health %q: %v", s, err)
		}
		if st != healthpb.HealthCheckResponse_SERVING {
			t.Errorf("health %q = %v", s, st)
		}
	}
	_, err := c.HealthCheck(ctx, "fwav.v1.NoSuchService")
	if status.Code(err) != codes.NotFound {
		t.Errorf("unknown service: want NOT_FOUND, got %v", err)
	}
}

// --- PlanTrajectory ----------------------------------------------------------

func planRequest(duration float64) *fwavv1.PlanTrajectoryRequest {
	return &fwavv1.PlanTrajectoryRequest{
		Start:             &fwavv1.BoundaryState{PositionM: v3(0, 0, 1)},
		Goal:              &fwavv1.BoundaryState{PositionM: v3(2, 0, 1)},
		SegmentDurationsS: []float64{duration},
	}
}

func TestPlanRestToRest(t *testing.T) {
	c, ctx := setup(t)
	resp, err := c.Planning.PlanTrajectory(ctx, planRequest(4))
	if err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.PlanStatus_PLAN_STATUS_OK {
		t.Fatalf("status %v: %s", resp.GetStatus(), resp.GetReason())
	}
	segs := resp.GetTrajectory().GetSegments()
	total := 0.0
	for _, s := range segs {
		total += s.GetDurationS()
	}
	if !near(total, 4, 1e-9) {
		t.Errorf("total duration %v s, want 4", total)
	}
	first, last := segs[0], segs[len(segs)-1]
	T := last.GetDurationS()
	for i, want := range [][3]float64{{0, 0, 1}, {2, 0, 1}} {
		s, tt := first, 0.0
		if i == 1 {
			s, tt = last, T
		}
		got := [3]float64{polyEval(s.GetX(), tt), polyEval(s.GetY(), tt), polyEval(s.GetZ(), tt)}
		for k := range got {
			if !near(got[k], want[k], 1e-6) {
				t.Errorf("endpoint %d = %v, want %v", i, got, want)
			}
		}
		vel := [3]float64{polyEval(deriv(s.GetX()), tt), polyEval(deriv(s.GetY()), tt), polyEval(deriv(s.GetZ()), tt)}
		for k := range vel {
			if !near(vel[k], 0, 1e-6) {
				t.Errorf("endpoint %d velocity = %v, want rest", i, vel)
			}
		}
	}
	sampled := 0.0
	for _, s := range segs {
		dx, dy := deriv(s.GetX()), deriv(s.GetY())
		for k := 0; k <= 400; k++ {
			tt := s.GetDurationS() * float64(k) / 400
			sampled = math.Max(sampled, math.Hypot(polyEval(dx, tt), polyEval(dy, tt)))
		}
	}
	certified := resp.GetReport().GetMaxHorizontalSpeedMPerS()
	if sampled > certified+1e-6 || sampled < 0.99*certified || certified <= 0.5 {
		t.Errorf("certified max horizontal speed %v, sampled %v", certified, sampled)
	}
}

func TestPlanWithSolveTime(t *testing.T) {
	c, ctx := setup(t)
	resp, seconds, err := c.PlanWithSolveTime(ctx, planRequest(4))
	if err != nil {
		t.Fatal(err)
	}
	if !(seconds > 0 && seconds < 60) {
		t.Errorf("solve time %v s", seconds)
	}
	// The same answer, byte for byte, as the plain call.
	plain, err := c.Planning.PlanTrajectory(ctx, planRequest(4))
	if err != nil {
		t.Fatal(err)
	}
	if !proto.Equal(resp, plain) {
		t.Errorf("answers differ")
	}
}

func TestPlanBadDuration(t *testing.T) {
	c, ctx := setup(t)
	_, err := c.Planning.PlanTrajectory(ctx, planRequest(-1))
	requireInvalidArgument(t, err, "segment_durations_s")
}

// --- EvaluateFlatness --------------------------------------------------------

func TestFlatnessOfHover(t *testing.T) {
	c, ctx := setup(t)
	resp, err := c.Flatness.EvaluateFlatness(ctx, &fwavv1.EvaluateFlatnessRequest{
		Trajectory: hover(2), Sampling: &fwavv1.Sampling{RateHz: 10},
	})
	if err != nil {
		t.Fatal(err)
	}
	info, err := c.ServerInfo(ctx)
	if err != nil {
		t.Fatal(err)
	}
	v := info.GetDefaultVehicle()
	weight := v.GetMassKg() * v.GetGravityMPerS2()
	if resp.GetStatus() != fwavv1.FlatnessStatus_FLATNESS_STATUS_FEASIBLE || resp.GetReason() != "" || len(resp.GetFeasibility().GetIntervals()) != 0 {
		t.Errorf("hover: status %v (%s), intervals %v", resp.GetStatus(), resp.GetReason(), resp.GetFeasibility().GetIntervals())
	}
	samples := resp.GetSamples()
	if len(samples) != 21 {
		t.Fatalf("%d samples, want 21 (0..2 s at 10 Hz)", len(samples))
	}
	for k, s := range samples {
		if !near(s.GetTimeS(), float64(k)/10, 1e-9) {
			t.Errorf("sample %d at %v s", k, s.GetTimeS())
		}
		if !near(s.GetThrustN(), weight, 1e-9*weight) {
			t.Errorf("thrust %v N, want the weight %v N", s.GetThrustN(), weight)
		}
		f := math.Sqrt(weight / v.GetThrustCoefficientNPerHz2())
		if !near(s.GetFlapFrequencyHz(), f, 1e-9*f) {
			t.Errorf("flap frequency %v Hz, want %v", s.GetFlapFrequencyHz(), f)
		}
		g := s.GetReducedAttitude()
		if !near(g.GetX(), 0, 1e-9) || !near(g.GetY(), 0, 1e-9) || !near(g.GetZ(), 1, 1e-9) {
			t.Errorf("reduced attitude %v, want (0,0,1)", g)
		}
	}
}

func TestFlatnessZeroRate(t *testing.T) {
	c, ctx := setup(t)
	_, err := c.Flatness.EvaluateFlatness(ctx, &fwavv1.EvaluateFlatnessRequest{
		Trajectory: hover(2), Sampling: &fwavv1.Sampling{RateHz: 0},
	})
	requireInvalidArgument(t, err, "rate_hz")
}

// --- EvaluateTracking and SimulateFlight -------------------------------------

func TestTrackingKnownOffset(t *testing.T) {
	c, ctx := setup(t)
	req := &fwavv1.EvaluateTrackingRequest{
		Trajectory: &fwavv1.Trajectory{Segments: []*fwavv1.PolynomialSegment{
			{DurationS: 2, X: []float64{0, 0.5}, Y: []float64{0}, Z: []float64{1}},
		}},
		OriginPolicy: fwavv1.OriginPolicy_ORIGIN_POLICY_ABSOLUTE,
	}
	for k := 0; k <= 20; k++ {
		req.Samples = append(req.Samples, &fwavv1.RecordedSample{TimeS: float64(k) / 10, PositionM: v3(0.05*float64(k), 0, 1.1)})
	}
	resp, err := c.Evaluation.EvaluateTracking(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	r := resp.GetReport()
	if r.GetSampleCount() != 21 || !near(r.GetAltitude().GetMaxM(), 0.1, 1e-9) || !near(r.GetAltitude().GetRmsM(), 0.1, 1e-9) ||
		!near(r.GetAlongTrack().GetMaxM(), 0, 1e-9) || !near(r.GetCrossTrack().GetMaxM(), 0, 1e-9) {
		t.Errorf("report for a constant 0.1 m altitude offset: %v", r)
	}
	req.Trajectory.Segments[0].DurationS = -1
	_, err = c.Evaluation.EvaluateTracking(ctx, req)
	requireInvalidArgument(t, err, "duration_s")
}

func TestSimulatedHover(t *testing.T) {
	c, ctx := setup(t)
	stab, hold := 0.5, 0.5
	req := &fwavv1.SimulateFlightRequest{
		Trajectory: hover(1), StabiliseDurationS: &stab, HoldDurationS: &hold,
		InitialPositionM: v3(0, 0, 1), OriginPolicy: fwavv1.OriginPolicy_ORIGIN_POLICY_ABSOLUTE, Seed: 7,
	}
	resp, err := c.Simulation.SimulateFlight(ctx, req)
	if err != nil {
		t.Fatal(err)
	}
	if resp.GetStatus() != fwavv1.SimulationStatus_SIMULATION_STATUS_COMPLETED || resp.GetReason() != "" ||
		!near(resp.GetStoppedAtS(), 2, 1e-6) || resp.GetReport().GetSampleCount() == 0 || !(resp.GetReport().GetPosition().GetMaxM() < 0.5) {
		t.Errorf("hover simulation: %v", resp)
	}
	req.Trajectory.Segments[0].DurationS = -1
	_, err = c.Simulation.SimulateFlight(ctx, req)
	requireInvalidArgument(t, err, "duration_s")
}

// --- TrackControl ------------------------------------------------------------

const validity = 0.2

func sessionStart(duration float64) *fwavv1.SessionStart {
	validityS, watchdog := validity, 5.0
	return &fwavv1.SessionStart{
		Trajectory:       hover(duration),
		StartMode:        fwavv1.StartMode_START_MODE_TRACK_IMMEDIATELY,
		OriginPolicy:     fwavv1.OriginPolicy_ORIGIN_POLICY_ABSOLUTE,
		CommandValidityS: &validityS,
		WatchdogTimeoutS: &watchdog,
		SessionLabel:     "go-client-test",
	}
}

func hoverState(seq uint64, t float64) *fwavv1.VehicleState {
	return &fwavv1.VehicleState{
		Sequence: seq, SampleTimeS: t,
		PositionM: v3(0, 0, 1), VelocityMPerS: v3(0, 0, 0),
		Attitude:               &fwavv1.Quaternion{W: 1},
		AngularVelocityRadPerS: v3(0, 0, 0),
	}
}

var sequences = []struct {
	seq uint64
	t   float64
}{{10, 0}, {11, 0.02}, {12, 0.04}}

// The raw generated stream: start and every state are sent before reading.
func TestTrackControlRawStream(t *testing.T) {
	c, ctx := setup(t)
	stream, err := c.Control.TrackControl(ctx)
	if err != nil {
		t.Fatal(err)
	}
	send := func(r *fwavv1.TrackControlRequest) {
		if err := stream.Send(r); err != nil && err != io.EOF {
			t.Fatal(err)
		}
	}
	send(&fwavv1.TrackControlRequest{Message: &fwavv1.TrackControlRequest_Start{Start: sessionStart(2)}})
	for _, s := range sequences {
		send(&fwavv1.TrackControlRequest{Message: &fwavv1.TrackControlRequest_State{State: hoverState(s.seq, s.t)}})
	}
	if err := stream.CloseSend(); err != nil {
		t.Fatal(err)
	}
	var replies []*fwavv1.TrackControlResponse
	for {
		r, err := stream.Recv()
		if err == io.EOF {
			break
		}
		if err != nil {
			t.Fatal(err)
		}
		replies = append(replies, r)
	}
	if len(replies) != 5 || replies[0].GetAccepted() == nil || replies[4].GetEnd() == nil {
		t.Fatalf("want accepted, 3 commands, end; got %v", replies)
	}
	for i, s := range sequences {
		cmd := replies[i+1].GetCommand()
		if cmd.GetSequence() != s.seq || !near(cmd.GetSampleTimeS(), s.t, 1e-12) {
			t.Errorf("command %d = %v, want sequence %d", i, cmd, s.seq)
		}
	}
	end := replies[4].GetEnd()
	if end.GetReason() != fwavv1.SessionEndReason_SESSION_END_REASON_CLIENT_CLOSED || end.GetStatesReceived() != 3 || end.GetCommandsSent() != 3 {
		t.Errorf("end = %v", end)
	}
}

func TestTrackControlSession(t *testing.T) {
	c, ctx := setup(t)
	session, err := c.TrackControl(ctx, sessionStart(2))
	if err != nil {
		t.Fatal(err)
	}
	info, err := c.ServerInfo(ctx)
	if err != nil {
		t.Fatal(err)
	}
	v := info.GetDefaultVehicle()
	if session.Accepted.GetSessionId() == "" || !near(session.Accepted.GetTrajectoryDurationS(), 2, 1e-9) {
		t.Errorf("accepted = %v", session.Accepted)
	}
	for _, s := range sequences {
		cmd, err := session.SendState(hoverState(s.seq, s.t))
		if err != nil {
			t.Fatal(err)
		}
		if cmd.GetSequence() != s.seq || !near(cmd.GetValidUntilS(), s.t+validity, 1e-9) {
			t.Errorf("command %v for state %d at %v s", cmd, s.seq, s.t)
		}
		if cmd.GetMode() != fwavv1.ControlMode_CONTROL_MODE_TRACKING {
			t.Errorf("mode %v (%s)", cmd.GetMode(), cmd.GetFailsafeReason())
		}
		if f := cmd.GetFlapFrequencyHz(); f < v.GetFlapFrequencyMinHz() || f > v.GetFlapFrequencyMaxHz() ||
			math.Abs(cmd.GetRudderRad()) > v.GetRudderMaxRad() || math.Abs(cmd.GetElevatorRad()) > v.GetElevatorMaxRad() {
			t.Errorf("command outside the actuator ranges: %v", cmd)
		}
	}
	end, err := session.Close()
	if err != nil {
		t.Fatal(err)
	}
	if end.GetReason() != fwavv1.SessionEndReason_SESSION_END_REASON_CLIENT_CLOSED || end.GetStatesReceived() != 3 || end.GetCommandsSent() != 3 {
		t.Errorf("end = %v", end)
	}
}

func TestTrackControlBadStart(t *testing.T) {
	c, ctx := setup(t)
	start := sessionStart(2)
	start.Trajectory.Segments[0].DurationS = -1
	_, err := c.TrackControl(ctx, start)
	requireInvalidArgument(t, err, "duration_s")
}

func TestTrackControlWaitForBegin(t *testing.T) {
	c, ctx := setup(t)
	start := sessionStart(2)
	start.StartMode = fwavv1.StartMode_START_MODE_WAIT_FOR_BEGIN
	session, err := c.TrackControl(ctx, start)
	if err != nil {
		t.Fatal(err)
	}
	for i, s := range sequences {
		if i == 2 {
			if _, err := session.SendAction(fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING); err != nil {
				t.Fatal(err)
			}
		}
		cmd, err := session.SendState(hoverState(s.seq, s.t))
		if err != nil {
			t.Fatal(err)
		}
		want := fwavv1.ControlMode_CONTROL_MODE_STABILISING
		if i == 2 {
			want = fwavv1.ControlMode_CONTROL_MODE_TRACKING
		}
		if cmd.GetSequence() != s.seq || cmd.GetMode() != want {
			t.Errorf("state %d: command %v, want mode %v", s.seq, cmd, want)
		}
	}
	end, err := session.Close()
	if err != nil {
		t.Fatal(err)
	}
	if end.GetReason() != fwavv1.SessionEndReason_SESSION_END_REASON_CLIENT_CLOSED || end.GetStatesReceived() != 3 {
		t.Errorf("end = %v", end)
	}
}
