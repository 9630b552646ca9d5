package fwavclient_test

// The wrapper over real gRPC against a small in-process scripted server that
// answers as the contract says (StreamFlatness chunks then a summary with
// the fwav-wall-time-s trailer, ActionResults in the next message, ErrorInfo
// on errors). It checks the client's side of the wire; the real server's
// behaviour is checked by the other tests.

import (
	"context"
	"errors"
	"io"
	"net"
	"slices"
	"strings"
	"testing"
	"time"

	"google.golang.org/genproto/googleapis/rpc/errdetails"
	"google.golang.org/grpc"
	"google.golang.org/grpc/codes"
	"google.golang.org/grpc/metadata"
	"google.golang.org/grpc/status"

	"github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

type scriptedFlatness struct {
	fwavv1.UnimplementedFlatnessServiceServer
}

func richError(code codes.Code, msg, reason, field string, md map[string]string) error {
	st, err := status.New(code, msg).WithDetails(
		&errdetails.BadRequest{FieldViolations: []*errdetails.BadRequest_FieldViolation{{Field: field, Description: msg}}},
		&errdetails.ErrorInfo{Reason: reason, Domain: "fwav.v1", Metadata: md},
	)
	if err != nil {
		panic(err)
	}
	return st.Err()
}

func (scriptedFlatness) StreamFlatness(req *fwavv1.StreamFlatnessRequest, stream grpc.ServerStreamingServer[fwavv1.StreamFlatnessResponse]) error {
	rate := req.GetRequest().GetSampling().GetRateHz()
	if rate <= 0 {
		return richError(codes.InvalidArgument, "must be > 0", "INVALID_FIELD", "request.sampling.rate_hz", nil)
	}
	n := int(2*rate + 0.5)
	per := int(req.GetSamplesPerChunk())
	if per == 0 {
		per = n + 1
	}
	var samples []*fwavv1.FlatnessSample
	for k := 0; k <= n; k++ {
		samples = append(samples, &fwavv1.FlatnessSample{TimeS: float64(k) / rate})
	}
	for first := 0; first < len(samples); first += per {
		chunk := &fwavv1.FlatnessChunk{FirstIndex: uint64(first), Samples: samples[first:min(first+per, len(samples))]}
		if err := stream.Send(&fwavv1.StreamFlatnessResponse{Message: &fwavv1.StreamFlatnessResponse_Chunk{Chunk: chunk}}); err != nil {
			return err
		}
	}
	if per == 7 { // scripted fault: no summary
		return nil
	}
	stream.SetTrailer(metadata.Pairs(fwavclient.WallTimeHeader, "0.125"))
	return stream.Send(&fwavv1.StreamFlatnessResponse{Message: &fwavv1.StreamFlatnessResponse_Summary{
		Summary: &fwavv1.FlatnessSummary{Status: fwavv1.FlatnessStatus_FLATNESS_STATUS_FEASIBLE, SampleCount: uint64(len(samples))},
	}})
}

type scriptedControl struct {
	fwavv1.UnimplementedControlServiceServer
}

func (scriptedControl) TrackControl(stream grpc.BidiStreamingServer[fwavv1.TrackControlRequest, fwavv1.TrackControlResponse]) error {
	var acks []*fwavv1.ActionResult
	states := uint64(0)
	for {
		req, err := stream.Recv()
		if errors.Is(err, io.EOF) {
			break
		}
		if err != nil {
			return err
		}
		switch m := req.GetMessage().(type) {
		case *fwavv1.TrackControlRequest_Start:
			var unknown []string
			for _, f := range m.Start.GetRequiredFeatures() {
				if f != "action_ack" {
					unknown = append(unknown, f)
				}
			}
			if len(unknown) > 0 {
				return richError(codes.InvalidArgument, "unknown features", "UNKNOWN_FEATURE", "start.required_features",
					map[string]string{"features": strings.Join(unknown, ",")})
			}
			if err := stream.Send(&fwavv1.TrackControlResponse{Message: &fwavv1.TrackControlResponse_Accepted{
				Accepted: &fwavv1.SessionAccepted{SessionId: "scripted", SupportedFeatures: []string{"action_ack"}},
			}}); err != nil {
				return err
			}
		case *fwavv1.TrackControlRequest_Command:
			acks = append(acks, &fwavv1.ActionResult{CommandId: m.Command.GetCommandId(), Action: m.Command.GetAction(),
				Result: fwavv1.ActionResultCode_ACTION_RESULT_CODE_ACCEPTED})
		case *fwavv1.TrackControlRequest_State:
			states++
			if err := stream.Send(&fwavv1.TrackControlResponse{Message: &fwavv1.TrackControlResponse_Command{
				Command: &fwavv1.ActuatorCommand{Sequence: m.State.GetSequence(), Trigger: fwavv1.CommandTrigger_COMMAND_TRIGGER_STATE, ActionResults: acks},
			}}); err != nil {
				return err
			}
			acks = nil
		}
	}
	return stream.Send(&fwavv1.TrackControlResponse{Message: &fwavv1.TrackControlResponse_End{
		End: &fwavv1.SessionEnd{Reason: fwavv1.SessionEndReason_SESSION_END_REASON_CLIENT_CLOSED, StatesReceived: states, ActionResults: acks},
	}})
}

func scriptedServer(t *testing.T) (*fwavclient.Client, context.Context) {
	t.Helper()
	lis, err := net.Listen("tcp", "127.0.0.1:0")
	if err != nil {
		t.Fatal(err)
	}
	srv := grpc.NewServer()
	fwavv1.RegisterFlatnessServiceServer(srv, scriptedFlatness{})
	fwavv1.RegisterControlServiceServer(srv, scriptedControl{})
	go func() { _ = srv.Serve(lis) }()
	t.Cleanup(srv.Stop)
	c, err := fwavclient.Dial(lis.Addr().String())
	if err != nil {
		t.Fatal(err)
	}
	t.Cleanup(func() { _ = c.Close() })
	ctx, cancel := context.WithTimeout(context.Background(), 20*time.Second)
	t.Cleanup(cancel)
	return c, ctx
}

func scriptedFlatnessRequest(rate float64, per uint32) *fwavv1.StreamFlatnessRequest {
	r := &fwavv1.StreamFlatnessRequest{Request: &fwavv1.EvaluateFlatnessRequest{Trajectory: hover(2), Sampling: &fwavv1.Sampling{RateHz: rate}}}
	if per > 0 {
		r.SamplesPerChunk = &per
	}
	return r
}

func TestScriptedStream(t *testing.T) {
	c, ctx := scriptedServer(t)
	var trailer metadata.MD
	samples, summary, err := c.CollectFlatness(ctx, scriptedFlatnessRequest(10, 4), grpc.Trailer(&trailer))
	if err != nil {
		t.Fatal(err)
	}
	if len(samples) != 21 || summary.GetSampleCount() != 21 || samples[20].GetTimeS() != 2 {
		t.Errorf("%d samples, summary %v", len(samples), summary)
	}
	if s, err := fwavclient.HeaderSeconds(trailer, fwavclient.WallTimeHeader); err != nil || s != 0.125 {
		t.Errorf("wall time %v, %v", s, err)
	}
	_, _, err = c.CollectFlatness(ctx, scriptedFlatnessRequest(10, 7))
	if !errors.Is(err, fwavclient.ErrIncompleteStream) || !strings.Contains(err.Error(), "after 21 samples in 3 chunks without a summary") {
		t.Errorf("no summary: %v", err)
	}
	_, _, err = c.CollectFlatness(ctx, scriptedFlatnessRequest(0, 0))
	e := fwavclient.ParseError(err)
	if e == nil || e.Code != codes.InvalidArgument || e.Reason != "INVALID_FIELD" || e.Domain != "fwav.v1" ||
		len(e.FieldViolations) != 1 || e.FieldViolations[0].GetField() != "request.sampling.rate_hz" {
		t.Errorf("error %+v", e)
	}
}

func TestScriptedAcks(t *testing.T) {
	c, ctx := scriptedServer(t)
	s, err := c.TrackControl(ctx, &fwavv1.SessionStart{}, fwavclient.RequireFeatures("action_ack"))
	if err != nil {
		t.Fatal(err)
	}
	if !slices.Equal(s.SupportedFeatures(), []string{"action_ack"}) {
		t.Errorf("features %v", s.SupportedFeatures())
	}
	a, _ := s.SendAction(fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING)
	b, _ := s.SendAction(fwavv1.ClientAction_CLIENT_ACTION_HOLD)
	cmd, err := s.SendState(&fwavv1.VehicleState{Sequence: 1})
	if err != nil {
		t.Fatal(err)
	}
	ra, okA := s.ActionResult(a)
	_, okB := s.ActionResult(b)
	if a != 1 || b != 2 || len(cmd.GetActionResults()) != 2 || !okA || !okB ||
		ra.GetAction() != fwavv1.ClientAction_CLIENT_ACTION_BEGIN_TRACKING || len(s.PendingActions()) != 0 {
		t.Errorf("ids %d %d, results %v, pending %v", a, b, cmd.GetActionResults(), s.PendingActions())
	}
	if err := s.SendActionWithID(fwavv1.ClientAction_CLIENT_ACTION_ABORT, 40); err != nil {
		t.Fatal(err)
	}
	end, err := s.Close()
	if err != nil {
		t.Fatal(err)
	}
	if _, ok := s.ActionResult(40); !ok || len(end.GetActionResults()) != 1 || len(s.ActionResults) != 3 {
		t.Errorf("end %v, all %v", end, s.ActionResults)
	}
	_, err = c.TrackControl(ctx, &fwavv1.SessionStart{}, fwavclient.RequireFeatures("warp_drive"))
	if e := fwavclient.ParseError(err); e == nil || e.Code != codes.InvalidArgument || e.Reason != "UNKNOWN_FEATURE" || e.Metadata["features"] != "warp_drive" {
		t.Errorf("unknown feature: %+v", e)
	}
}
