package fwavclient

import (
	"context"
	"errors"
	"fmt"
	"io"

	"google.golang.org/grpc"

	fwavv1 "github.com/fwav/fwav/clients/go/fwav/v1"
)

// ErrIncompleteStream is returned (wrapped, with what was read) when a
// StreamFlatness or StreamSimulation call ends with status OK but without
// its summary, or when its chunks do not follow each other (a gap in
// first_index, or a summary whose sample_count differs from the samples
// received): the samples are not the whole answer.
var ErrIncompleteStream = errors.New("fwavclient: incomplete stream")

// chunked is one message of a chunks-then-summary stream, taken apart.
type chunked[S any, Sum any] struct {
	isChunk bool
	first   uint64
	samples []S
	summary Sum
}

type counted interface {
	comparable
	GetSampleCount() uint64
}

// readChunks reads a chunks-then-summary stream: each sample in order to
// each (if not nil), then the summary.
func readChunks[S any, Sum counted](rpc string, recv func() (chunked[S, Sum], bool, error), each func(S) error) (Sum, error) {
	var zero, summary Sum
	var count, chunks uint64
	for {
		msg, known, err := recv()
		if errors.Is(err, io.EOF) {
			break
		}
		if err != nil {
			return zero, err
		}
		if !known {
			continue // a newer server's message
		}
		if summary != zero {
			return zero, fmt.Errorf("%w: %s: a message after the summary", ErrIncompleteStream, rpc)
		}
		if !msg.isChunk {
			summary = msg.summary
			continue
		}
		if msg.first != count {
			return zero, fmt.Errorf("%w: %s: chunk %d starts at sample %d, expected %d", ErrIncompleteStream, rpc, chunks, msg.first, count)
		}
		chunks++
		for _, s := range msg.samples {
			count++
			if each != nil {
				if err := each(s); err != nil {
					return zero, err
				}
			}
		}
	}
	if summary == zero {
		return zero, fmt.Errorf("%w: %s: the stream ended after %d samples in %d chunks without a summary", ErrIncompleteStream, rpc, count, chunks)
	}
	if n := summary.GetSampleCount(); n != count {
		return zero, fmt.Errorf("%w: %s: the summary counts %d samples, %d were received", ErrIncompleteStream, rpc, n, count)
	}
	return summary, nil
}

// ReadFlatnessStream reads an open StreamFlatness stream to its end: each
// sample, in order across the chunks, goes to each (nil: none), and the
// summary is returned. An error from each stops the reading and is
// returned (cancel the call's context then). Use it with the generated
// client's stream; StreamFlatness wraps both.
func ReadFlatnessStream(stream grpc.ServerStreamingClient[fwavv1.StreamFlatnessResponse], each func(*fwavv1.FlatnessSample) error) (*fwavv1.FlatnessSummary, error) {
	return readChunks("StreamFlatness", func() (chunked[*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary], bool, error) {
		m, err := stream.Recv()
		if err != nil {
			return chunked[*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary]{}, false, err
		}
		switch v := m.GetMessage().(type) {
		case *fwavv1.StreamFlatnessResponse_Chunk:
			return chunked[*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary]{isChunk: true, first: v.Chunk.GetFirstIndex(), samples: v.Chunk.GetSamples()}, true, nil
		case *fwavv1.StreamFlatnessResponse_Summary:
			if v.Summary == nil {
				v.Summary = &fwavv1.FlatnessSummary{}
			}
			return chunked[*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary]{summary: v.Summary}, true, nil
		}
		return chunked[*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary]{}, false, nil
	}, each)
}

// ReadSimulationStream is ReadFlatnessStream for StreamSimulation.
func ReadSimulationStream(stream grpc.ServerStreamingClient[fwavv1.StreamSimulationResponse], each func(*fwavv1.TraceSample) error) (*fwavv1.SimulationSummary, error) {
	return readChunks("StreamSimulation", func() (chunked[*fwavv1.TraceSample, *fwavv1.SimulationSummary], bool, error) {
		m, err := stream.Recv()
		if err != nil {
			return chunked[*fwavv1.TraceSample, *fwavv1.SimulationSummary]{}, false, err
		}
		switch v := m.GetMessage().(type) {
		case *fwavv1.StreamSimulationResponse_Chunk:
			return chunked[*fwavv1.TraceSample, *fwavv1.SimulationSummary]{isChunk: true, first: v.Chunk.GetFirstIndex(), samples: v.Chunk.GetSamples()}, true, nil
		case *fwavv1.StreamSimulationResponse_Summary:
			if v.Summary == nil {
				v.Summary = &fwavv1.SimulationSummary{}
			}
			return chunked[*fwavv1.TraceSample, *fwavv1.SimulationSummary]{summary: v.Summary}, true, nil
		}
		return chunked[*fwavv1.TraceSample, *fwavv1.SimulationSummary]{}, false, nil
	}, each)
}

// StreamFlatness calls FlatnessService.StreamFlatness (for more samples than
// one EvaluateFlatness answer holds) and passes each FlatnessSample, in
// order across the chunks, to each (nil: none); it returns the summary,
// last. A failed call returns its gRPC error (see ParseError); a stream
// without a summary returns an error wrapping ErrIncompleteStream. An
// error from each stops the call and is returned.
func (c *Client) StreamFlatness(ctx context.Context, req *fwavv1.StreamFlatnessRequest, each func(*fwavv1.FlatnessSample) error, opts ...grpc.CallOption) (*fwavv1.FlatnessSummary, error) {
	ctx, cancel := context.WithCancel(ctx)
	defer cancel()
	stream, err := c.Flatness.StreamFlatness(ctx, req, opts...)
	if err != nil {
		return nil, err
	}
	return ReadFlatnessStream(stream, each)
}

// CollectFlatness is StreamFlatness keeping every sample.
func (c *Client) CollectFlatness(ctx context.Context, req *fwavv1.StreamFlatnessRequest, opts ...grpc.CallOption) ([]*fwavv1.FlatnessSample, *fwavv1.FlatnessSummary, error) {
	var samples []*fwavv1.FlatnessSample
	summary, err := c.StreamFlatness(ctx, req, func(s *fwavv1.FlatnessSample) error {
		samples = append(samples, s)
		return nil
	}, opts...)
	return samples, summary, err
}

// StreamSimulation calls SimulationService.StreamSimulation (the request's
// trace_rate_hz > 0) and passes each TraceSample, in order across the
// chunks, to each (nil: none); it returns the summary, last. Errors as for
// StreamFlatness. The wall-clock time comes as the WallTimeHeader trailer:
// pass grpc.Trailer(&md) and read it with HeaderSeconds.
func (c *Client) StreamSimulation(ctx context.Context, req *fwavv1.StreamSimulationRequest, each func(*fwavv1.TraceSample) error, opts ...grpc.CallOption) (*fwavv1.SimulationSummary, error) {
	ctx, cancel := context.WithCancel(ctx)
	defer cancel()
	stream, err := c.Simulation.StreamSimulation(ctx, req, opts...)
	if err != nil {
		return nil, err
	}
	return ReadSimulationStream(stream, each)
}

// CollectSimulation is StreamSimulation keeping every trace sample.
func (c *Client) CollectSimulation(ctx context.Context, req *fwavv1.StreamSimulationRequest, opts ...grpc.CallOption) ([]*fwavv1.TraceSample, *fwavv1.SimulationSummary, error) {
	var trace []*fwavv1.TraceSample
	summary, err := c.StreamSimulation(ctx, req, func(s *fwavv1.TraceSample) error {
		trace = append(trace, s)
		return nil
	}, opts...)
	return trace, summary, err
}
