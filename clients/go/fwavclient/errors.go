package fwavclient

import (
	"fmt"

	"google.golang.org/genproto/googleapis/rpc/errdetails"
	"google.golang.org/grpc/codes"
	"google.golang.org/grpc/status"

	fwavv1 "github.com/fwav/fwav/clients/go/fwav/v1"
)

// ErrorDomain is google.rpc.ErrorInfo.domain of every error a fwav server
// sends.
const ErrorDomain = "fwav.v1"

// Error is the decoded status of a failed fwav call: the gRPC code and
// message, the google.rpc.ErrorInfo (Reason, Domain, Metadata) and the
// google.rpc.BadRequest field violations of its grpc-status-details-bin.
// ParseError makes one from a call's error.
type Error struct {
	// Code is the gRPC status code.
	Code codes.Code
	// Message is the status message.
	Message string
	// FieldViolations are the BadRequest field violations (nil when none).
	FieldViolations []*errdetails.BadRequest_FieldViolation
	// Info is the first google.rpc.ErrorInfo detail (nil when none).
	Info *errdetails.ErrorInfo
	// Reason is Info.Reason, e.g. "INVALID_FIELD" (the name of an
	// ErrorReason value without its prefix); "" without ErrorInfo.
	Reason string
	// Domain is Info.Domain ("fwav.v1" from a fwav server); "" without it.
	Domain string
	// Metadata is Info.Metadata (e.g. "features" for UNKNOWN_FEATURE); nil
	// without ErrorInfo.
	Metadata map[string]string
	// Status is the whole status.
	Status *status.Status
}

func (e *Error) Error() string {
	if e.Reason != "" {
		return fmt.Sprintf("%s [%s]: %s", e.Code, e.Reason, e.Message)
	}
	return fmt.Sprintf("%s: %s", e.Code, e.Message)
}

// GRPCStatus makes status.FromError and status.Code work on an *Error.
func (e *Error) GRPCStatus() *status.Status { return e.Status }

// ErrorReason returns Reason as an ErrorReason value:
// ERROR_REASON_UNSPECIFIED when there is none, the domain is not fwav.v1, or
// the reason is one this client does not know (the enum is open: branch on
// Code then).
func (e *Error) ErrorReason() fwavv1.ErrorReason {
	if e.Domain != ErrorDomain || e.Reason == "" {
		return fwavv1.ErrorReason_ERROR_REASON_UNSPECIFIED
	}
	if v, ok := fwavv1.ErrorReason_value["ERROR_REASON_"+e.Reason]; ok {
		return fwavv1.ErrorReason(v)
	}
	return fwavv1.ErrorReason_ERROR_REASON_UNSPECIFIED
}

// ParseError decodes the status of a failed call (any error holding a gRPC
// status, wrapped or not); nil for a nil error or one without a status.
func ParseError(err error) *Error {
	if err == nil {
		return nil
	}
	st, ok := status.FromError(err)
	if !ok {
		return nil
	}
	return FromStatus(st)
}

// FromStatus decodes a gRPC status with its details.
func FromStatus(st *status.Status) *Error {
	e := &Error{Code: st.Code(), Message: st.Message(), Status: st}
	for _, d := range st.Details() {
		switch v := d.(type) {
		case *errdetails.BadRequest:
			e.FieldViolations = append(e.FieldViolations, v.GetFieldViolations()...)
		case *errdetails.ErrorInfo:
			if e.Info == nil {
				e.Info, e.Reason, e.Domain, e.Metadata = v, v.GetReason(), v.GetDomain(), v.GetMetadata()
			}
		}
	}
	return e
}

// ErrorInfo returns the google.rpc.ErrorInfo carried by a failed call's
// status details (the grpc-status-details-bin trailer); nil when there is
// none.
func ErrorInfo(err error) *errdetails.ErrorInfo {
	if e := ParseError(err); e != nil {
		return e.Info
	}
	return nil
}

// FieldViolations returns the google.rpc.BadRequest field violations carried
// by a failed call's status details (the grpc-status-details-bin trailer);
// nil when there are none.
func FieldViolations(err error) []*errdetails.BadRequest_FieldViolation {
	if e := ParseError(err); e != nil {
		return e.FieldViolations
	}
	return nil
}
