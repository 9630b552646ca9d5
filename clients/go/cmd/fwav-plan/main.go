// Command fwav-plan sends one PlanTrajectory request to a fwav server and
// prints the answer as proto3 JSON.
//
//	go run ./cmd/fwav-plan -addr 127.0.0.1:50051                 # built-in rest-to-rest example
//	go run ./cmd/fwav-plan -addr 127.0.0.1:50051 -request req.json
//	go run ./cmd/fwav-plan -addr 127.0.0.1:50051 -info           # GetServerInfo only
//
// Exit status: 0 on an answer (whatever its plan status), 1 on a failed
// call (the gRPC code, message, ErrorInfo reason and any field violations go
// to stderr),
// 2 on bad usage.
package main

import (
	"context"
	"flag"
	"fmt"
	"io"
	"os"
	"time"

	"google.golang.org/grpc/status"
	"google.golang.org/protobuf/encoding/protojson"
	"google.golang.org/protobuf/proto"

	fwavv1 "github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

func main() { os.Exit(run(os.Args[1:], os.Stdout, os.Stderr)) }

func run(args []string, stdout, stderr io.Writer) int {
	flags := flag.NewFlagSet("fwav-plan", flag.ContinueOnError)
	flags.SetOutput(stderr)
	addr := flags.String("addr", "127.0.0.1:50051", "server address host:port")
	requestPath := flags.String("request", "", "PlanTrajectoryRequest in proto3 JSON (default: a 2 m rest-to-rest move in 4 s)")
	infoOnly := flags.Bool("info", false, "print GetServerInfo and exit")
	timeout := flags.Duration("timeout", 60*time.Second, "call deadline")
	if err := flags.Parse(args); err != nil {
		return 2
	}

	req := &fwavv1.PlanTrajectoryRequest{
		Start:             &fwavv1.BoundaryState{PositionM: &fwavv1.Vector3{X: 0, Y: 0, Z: 1}},
		Goal:              &fwavv1.BoundaryState{PositionM: &fwavv1.Vector3{X: 2, Y: 0, Z: 1}},
		SegmentDurationsS: []float64{4},
	}
	if *requestPath != "" {
		data, err := os.ReadFile(*requestPath)
		if err != nil {
			fmt.Fprintln(stderr, err)
			return 2
		}
		req = &fwavv1.PlanTrajectoryRequest{}
		if err := protojson.Unmarshal(data, req); err != nil {
			fmt.Fprintf(stderr, "%s: not a PlanTrajectoryRequest: %v\n", *requestPath, err)
			return 2
		}
	}

	c, err := fwavclient.Dial(*addr)
	if err != nil {
		fmt.Fprintln(stderr, err)
		return 1
	}
	defer c.Close()
	ctx, cancel := context.WithTimeout(context.Background(), *timeout)
	defer cancel()

	var answer proto.Message
	if *infoOnly {
		answer, err = c.ServerInfo(ctx)
	} else {
		answer, err = c.Planning.PlanTrajectory(ctx, req)
	}
	if err != nil {
		e := fwavclient.FromStatus(status.Convert(err))
		fmt.Fprintf(stderr, "error: %s: %s\n", e.Code, e.Message)
		if e.Reason != "" {
			fmt.Fprintf(stderr, "  reason %s (%s)\n", e.Reason, e.Domain)
		}
		for _, v := range e.FieldViolations {
			fmt.Fprintf(stderr, "  field %s: %s\n", v.GetField(), v.GetDescription())
		}
		return 1
	}
	out, err := protojson.MarshalOptions{Multiline: true, UseProtoNames: true}.Marshal(answer)
	if err != nil {
		fmt.Fprintln(stderr, err)
		return 1
	}
	fmt.Fprintln(stdout, string(out))
	return 0
}
