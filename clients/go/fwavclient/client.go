// Package fwavclient is a thin convenience layer over the generated fwav.v1
// gRPC stubs (package fwavv1): one connection with every service client,
// grpc.health.v1, the decoded status of a failed call (ParseError: the
// google.rpc.ErrorInfo reason, domain and metadata and the BadRequest field
// violations), the StreamFlatness and StreamSimulation samples across their
// chunks with the summary (StreamFlatness, CollectFlatness,
// StreamSimulation, CollectSimulation), and a lock-step helper for the
// TrackControl stream with client command ids and their ActionResults.
//
// Units are SI and frames follow the API (inertial z up); see
// proto/fwav/v1/common.proto.
//
//	c, err := fwavclient.Dial("127.0.0.1:50051")
//	if err != nil { ... }
//	defer c.Close()
//	info, err := c.Info.GetServerInfo(ctx, &fwavv1.GetServerInfoRequest{})
package fwavclient

import (
	"context"
	"errors"
	"fmt"
	"io"
	"slices"
	"strconv"
	"strings"
	"sync"

	"google.golang.org/grpc"
	"google.golang.org/grpc/credentials/insecure"
	healthpb "google.golang.org/grpc/health/grpc_health_v1"
	"google.golang.org/grpc/metadata"
	"google.golang.org/protobuf/proto"
	"google.golang.org/protobuf/reflect/protoreflect"

	fwavv1 "github.com/fwav/fwav/clients/go/fwav/v1"
)

// protoFiles are the fwav.v1 files of the generated code, in the order the
// API declares them (common, planning, flatness, control, simulation,
// evaluation, fleet, info). AllRPCs and Services are read from their descriptors.
var protoFiles = []protoreflect.FileDescriptor{
	fwavv1.File_fwav_v1_common_proto,
	fwavv1.File_fwav_v1_planning_proto,
	fwavv1.File_fwav_v1_flatness_proto,
	fwavv1.File_fwav_v1_control_proto,
	fwavv1.File_fwav_v1_simulation_proto,
	fwavv1.File_fwav_v1_evaluation_proto,
	fwavv1.File_fwav_v1_fleet_proto,
	fwavv1.File_fwav_v1_info_proto,
}

// AllRPCs are the fully qualified names of every RPC of the v1 API
// ("fwav.v1.PlanningService/PlanTrajectory", ...), as listed in
// GetServerInfoResponse.ImplementedRpcs: from the descriptors of protoFiles,
// in declaration order (file, service, method).
var AllRPCs = rpcNames(protoFiles)

// Services are the gRPC service names the server reports in grpc.health.v1
// ("fwav.v1.PlanningService", ...): from the descriptors of protoFiles, in
// declaration order.
var Services = serviceNames(protoFiles)

func serviceNames(files []protoreflect.FileDescriptor) []string {
	var names []string
	for _, f := range files {
		for i := 0; i < f.Services().Len(); i++ {
			names = append(names, string(f.Services().Get(i).FullName()))
		}
	}
	return names
}

func rpcNames(files []protoreflect.FileDescriptor) []string {
	var names []string
	for _, f := range files {
		for i := 0; i < f.Services().Len(); i++ {
			s := f.Services().Get(i)
			for j := 0; j < s.Methods().Len(); j++ {
				names = append(names, string(s.FullName())+"/"+string(s.Methods().Get(j).Name()))
			}
		}
	}
	return names
}

// Client holds one connection and a client for every service on it.
type Client struct {
	Conn       *grpc.ClientConn
	Planning   fwavv1.PlanningServiceClient
	Flatness   fwavv1.FlatnessServiceClient
	Control    fwavv1.ControlServiceClient
	Simulation fwavv1.SimulationServiceClient
	Evaluation fwavv1.EvaluationServiceClient
	Fleet      fwavv1.FleetServiceClient
	Info       fwavv1.InfoServiceClient
	Health     healthpb.HealthClient

	mu   sync.Mutex
	info *fwavv1.GetServerInfoResponse
}

// MaxMessageBytes is the default message size limit both ways (the server's
// default ServerLimits.max_message_bytes).
const MaxMessageBytes = 64 << 20

// Dial creates a client for target ("host:port"). Without options it uses
// plaintext and MaxMessageBytes; options given replace those defaults. The
// connection is made lazily, on the first call.
func Dial(target string, opts ...grpc.DialOption) (*Client, error) {
	if len(opts) == 0 {
		opts = []grpc.DialOption{
			grpc.WithTransportCredentials(insecure.NewCredentials()),
			grpc.WithDefaultCallOptions(
				grpc.MaxCallRecvMsgSize(MaxMessageBytes),
				grpc.MaxCallSendMsgSize(MaxMessageBytes),
			),
		}
	}
	conn, err := grpc.NewClient(target, opts...)
	if err != nil {
		return nil, fmt.Errorf("fwavclient: %s: %w", target, err)
	}
	return New(conn), nil
}

// New wraps an existing connection.
func New(conn *grpc.ClientConn) *Client {
	return &Client{
		Conn:       conn,
		Planning:   fwavv1.NewPlanningServiceClient(conn),
		Flatness:   fwavv1.NewFlatnessServiceClient(conn),
		Control:    fwavv1.NewControlServiceClient(conn),
		Simulation: fwavv1.NewSimulationServiceClient(conn),
		Evaluation: fwavv1.NewEvaluationServiceClient(conn),
		Fleet:      fwavv1.NewFleetServiceClient(conn),
		Info:       fwavv1.NewInfoServiceClient(conn),
		Health:     healthpb.NewHealthClient(conn),
	}
}

// Close closes the connection.
func (c *Client) Close() error { return c.Conn.Close() }

// SolveTimeHeader is the PlanTrajectory response header with the server's
// solve time in seconds (the answer itself is byte-identical for the same
// request, so the time travels beside it).
const SolveTimeHeader = "fwav-solve-time-s"

// ErrNoSolveTime is returned (wrapped, with the response) by
// PlanWithSolveTime when the answer carries no valid SolveTimeHeader.
var ErrNoSolveTime = errors.New("fwavclient: no " + SolveTimeHeader + " header in the answer")

// PlanWithSolveTime calls PlanTrajectory and also returns the server's solve
// time in seconds, from the SolveTimeHeader response header. An infeasible
// problem is an answer (its Status), not an error.
func (c *Client) PlanWithSolveTime(ctx context.Context, req *fwavv1.PlanTrajectoryRequest, opts ...grpc.CallOption) (*fwavv1.PlanTrajectoryResponse, float64, error) {
	var header metadata.MD
	resp, err := c.Planning.PlanTrajectory(ctx, req, append(opts, grpc.Header(&header))...)
	if err != nil {
		return nil, 0, err
	}
	seconds, err := HeaderSeconds(header, SolveTimeHeader)
	if err != nil {
		return resp, 0, fmt.Errorf("%w: %v", ErrNoSolveTime, err)
	}
	return resp, seconds, nil
}

// WallTimeHeader is the SimulateFlight response header (a trailer of
// StreamSimulation) with the simulation's wall-clock time in seconds.
const WallTimeHeader = "fwav-wall-time-s"

// ErrNoWallTime is returned (wrapped, with the response) by
// SimulateWithWallTime when the answer carries no valid WallTimeHeader.
var ErrNoWallTime = errors.New("fwavclient: no " + WallTimeHeader + " header in the answer")

// HeaderSeconds reads a seconds-valued header such as SolveTimeHeader or
// WallTimeHeader from md (e.g. caught with grpc.Header or grpc.Trailer).
func HeaderSeconds(md metadata.MD, name string) (float64, error) {
	values := md.Get(name)
	if len(values) != 1 {
		return 0, fmt.Errorf("fwavclient: %d values of %s", len(values), name)
	}
	seconds, err := strconv.ParseFloat(values[0], 64)
	if err != nil {
		return 0, fmt.Errorf("fwavclient: %s: %q: %v", name, values[0], err)
	}
	return seconds, nil
}

// SimulateWithWallTime calls SimulateFlight and also returns the
// simulation's wall-clock time in seconds, from the WallTimeHeader response
// header. A diverged flight is an answer (its Status), not an error.
func (c *Client) SimulateWithWallTime(ctx context.Context, req *fwavv1.SimulateFlightRequest, opts ...grpc.CallOption) (*fwavv1.SimulateFlightResponse, float64, error) {
	var header metadata.MD
	resp, err := c.Simulation.SimulateFlight(ctx, req, append(opts, grpc.Header(&header))...)
	if err != nil {
		return nil, 0, err
	}
	seconds, err := HeaderSeconds(header, WallTimeHeader)
	if err != nil {
		return resp, 0, fmt.Errorf("%w: %v", ErrNoWallTime, err)
	}
	return resp, seconds, nil
}

// ServerInfo calls GetServerInfo and caches the answer for Implements.
func (c *Client) ServerInfo(ctx context.Context) (*fwavv1.GetServerInfoResponse, error) {
	info, err := c.Info.GetServerInfo(ctx, &fwavv1.GetServerInfoRequest{})
	if err != nil {
		return nil, err
	}
	c.mu.Lock()
	c.info = info
	c.mu.Unlock()
	return info, nil
}

// Implements reports whether the server lists rpc (a fully qualified name
// such as "fwav.v1.ControlService/TrackControl", or just "TrackControl") in
// GetServerInfo.implemented_rpcs. It asks the server once.
func (c *Client) Implements(ctx context.Context, rpc string) (bool, error) {
	c.mu.Lock()
	info := c.info
	c.mu.Unlock()
	if info == nil {
		var err error
		if info, err = c.ServerInfo(ctx); err != nil {
			return false, err
		}
	}
	for _, n := range info.GetImplementedRpcs() {
		if n == rpc || strings.HasSuffix(n, "/"+rpc) {
			return true, nil
		}
	}
	return false, nil
}

// Supports reports whether the server lists feature (e.g. "action_ack") in
// GetServerInfo.supported_features. It asks the server once.
func (c *Client) Supports(ctx context.Context, feature string) (bool, error) {
	c.mu.Lock()
	info := c.info
	c.mu.Unlock()
	if info == nil {
		var err error
		if info, err = c.ServerInfo(ctx); err != nil {
			return false, err
		}
	}
	for _, f := range info.GetSupportedFeatures() {
		if f == feature {
			return true, nil
		}
	}
	return false, nil
}

// HealthCheck calls grpc.health.v1 Check for service ("" for the server as
// a whole) and returns its status.
func (c *Client) HealthCheck(ctx context.Context, service string) (healthpb.HealthCheckResponse_ServingStatus, error) {
	resp, err := c.Health.Check(ctx, &healthpb.HealthCheckRequest{Service: service})
	if err != nil {
		return healthpb.HealthCheckResponse_UNKNOWN, err
	}
	return resp.GetStatus(), nil
}

// SessionEndedError is returned by ControlSession.SendState when the server
// ends the session instead of answering the state.
type SessionEndedError struct {
	End *fwavv1.SessionEnd
}

func (e *SessionEndedError) Error() string {
	return fmt.Sprintf("session ended: %s: %s", e.End.GetReason(), e.End.GetMessage())
}

// ControlSession is a TrackControl stream used in lock step: one state out,
// the command answering it back. Not safe for concurrent use.
//
// Client commands: SendAction gives each ClientCommand a command id (1, 2,
// 3, ...; SendActionWithID takes one) and returns it. The server
// acknowledges each with an ActionResult in the next message it sends: the
// command answering the next state, or the SessionEnd. The session keeps
// every ActionResult it receives: ActionResult looks one up by id,
// ActionResults lists them in arrival order, PendingActions the ids not yet
// acknowledged.
type ControlSession struct {
	stream   grpc.BidiStreamingClient[fwavv1.TrackControlRequest, fwavv1.TrackControlResponse]
	Accepted *fwavv1.SessionAccepted
	End      *fwavv1.SessionEnd
	// ActionResults are the ActionResults received, in arrival order.
	ActionResults []*fwavv1.ActionResult
	closed        bool
	lastID        uint64
	pending       []uint64
	results       map[uint64]*fwavv1.ActionResult
}

// SessionOption changes the SessionStart that TrackControl sends.
type SessionOption func(*fwavv1.SessionStart)

// RequireFeatures adds features (e.g. "action_ack") to
// SessionStart.required_features: a server that does not know one refuses
// the session with INVALID_ARGUMENT, ErrorInfo reason "UNKNOWN_FEATURE" and
// the names in metadata "features".
func RequireFeatures(features ...string) SessionOption {
	return func(start *fwavv1.SessionStart) {
		for _, f := range features {
			if !slices.Contains(start.RequiredFeatures, f) {
				start.RequiredFeatures = append(start.RequiredFeatures, f)
			}
		}
	}
}

// TrackControl opens a session: it sends start (changed by opts on a copy;
// start itself is not modified) and waits for the server's SessionAccepted.
// Cancel ctx to abandon the session.
func (c *Client) TrackControl(ctx context.Context, start *fwavv1.SessionStart, opts ...SessionOption) (*ControlSession, error) {
	if len(opts) > 0 {
		start = proto.Clone(start).(*fwavv1.SessionStart)
		for _, o := range opts {
			o(start)
		}
	}
	stream, err := c.Control.TrackControl(ctx)
	if err != nil {
		return nil, err
	}
	err = stream.Send(&fwavv1.TrackControlRequest{Message: &fwavv1.TrackControlRequest_Start{Start: start}})
	if err != nil && !errors.Is(err, io.EOF) {
		return nil, err
	}
	// On io.EOF from Send the real status comes from Recv.
	first, err := stream.Recv()
	if err != nil {
		return nil, err
	}
	accepted := first.GetAccepted()
	if accepted == nil {
		return nil, fmt.Errorf("fwavclient: expected SessionAccepted, got %T", first.GetMessage())
	}
	return &ControlSession{stream: stream, Accepted: accepted, results: map[uint64]*fwavv1.ActionResult{}}, nil
}

func (s *ControlSession) record(msg *fwavv1.TrackControlResponse) {
	var results []*fwavv1.ActionResult
	if cmd := msg.GetCommand(); cmd != nil {
		results = cmd.GetActionResults()
	} else if end := msg.GetEnd(); end != nil {
		results = end.GetActionResults()
	}
	for _, r := range results {
		s.ActionResults = append(s.ActionResults, r)
		s.results[r.GetCommandId()] = r
		if i := slices.Index(s.pending, r.GetCommandId()); i >= 0 {
			s.pending = slices.Delete(s.pending, i, i+1)
		}
	}
}

// SendState sends one measured state and returns the command answering it
// (its ActionResults acknowledge the actions sent since the previous state;
// they are also kept, see ActionResult). If the server ends the session
// instead, the error is a *SessionEndedError.
func (s *ControlSession) SendState(state *fwavv1.VehicleState) (*fwavv1.ActuatorCommand, error) {
	if s.closed {
		return nil, errors.New("fwavclient: session is closed")
	}
	err := s.stream.Send(&fwavv1.TrackControlRequest{Message: &fwavv1.TrackControlRequest_State{State: state}})
	if err != nil && !errors.Is(err, io.EOF) {
		return nil, err
	}
	msg, err := s.stream.Recv()
	if err != nil {
		return nil, err
	}
	s.record(msg)
	if end := msg.GetEnd(); end != nil {
		s.End, s.closed = end, true
		return nil, &SessionEndedError{End: end}
	}
	cmd := msg.GetCommand()
	if cmd == nil {
		return nil, fmt.Errorf("fwavclient: expected ActuatorCommand, got %T", msg.GetMessage())
	}
	return cmd, nil
}

// SendAction sends a ClientCommand (e.g. CLIENT_ACTION_BEGIN_TRACKING) with
// the next command id (1, 2, 3, ...) and returns that id. Its ActionResult
// comes with the next command or the SessionEnd (see ActionResult).
func (s *ControlSession) SendAction(action fwavv1.ClientAction) (uint64, error) {
	id := s.lastID + 1
	if err := s.SendActionWithID(action, id); err != nil {
		return 0, err
	}
	s.lastID = id
	return id, nil
}

// SendActionWithID sends a ClientCommand with the given command id (not
// taken from the automatic sequence).
func (s *ControlSession) SendActionWithID(action fwavv1.ClientAction, id uint64) error {
	if s.closed {
		return errors.New("fwavclient: session is closed")
	}
	err := s.stream.Send(&fwavv1.TrackControlRequest{Message: &fwavv1.TrackControlRequest_Command{
		Command: &fwavv1.ClientCommand{Action: action, CommandId: id},
	}})
	if err != nil {
		return err
	}
	s.pending = append(s.pending, id)
	return nil
}

// ActionResult returns the ActionResult acknowledging command id (the
// latest, if the id was reused) and whether it has arrived.
func (s *ControlSession) ActionResult(id uint64) (*fwavv1.ActionResult, bool) {
	r, ok := s.results[id]
	return r, ok
}

// PendingActions returns the ids of the commands sent and not acknowledged
// yet, in send order.
func (s *ControlSession) PendingActions() []uint64 { return slices.Clone(s.pending) }

// SupportedFeatures returns SessionAccepted.supported_features.
func (s *ControlSession) SupportedFeatures() []string { return s.Accepted.GetSupportedFeatures() }

// Close half-closes the stream and returns the server's SessionEnd (nil if
// the stream ended without one); its ActionResults are kept too.
func (s *ControlSession) Close() (*fwavv1.SessionEnd, error) {
	if s.closed {
		return s.End, nil
	}
	s.closed = true
	if err := s.stream.CloseSend(); err != nil {
		return nil, err
	}
	for {
		msg, err := s.stream.Recv()
		if errors.Is(err, io.EOF) {
			return s.End, nil
		}
		if err != nil {
			return s.End, err
		}
		s.record(msg)
		if end := msg.GetEnd(); end != nil {
			s.End = end
		}
	}
}
