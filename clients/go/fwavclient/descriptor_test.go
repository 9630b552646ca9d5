package fwavclient_test

// AllRPCs and Services come from the generated descriptors: they name every
// service and method of package fwav.v1 in the registry, once each, and the
// names resolve. No server is needed for these (TestMain still wants
// FWAV_ADDR set; any value does: FWAV_ADDR=x go test -run Descriptor ./...).

import (
	"slices"
	"strings"
	"testing"

	"google.golang.org/grpc"
	"google.golang.org/protobuf/reflect/protoreflect"
	"google.golang.org/protobuf/reflect/protoregistry"

	"github.com/fwav/fwav/clients/go/fwav/v1"
	"github.com/fwav/fwav/clients/go/fwavclient"
)

func TestDescriptorListsCoverThePackage(t *testing.T) {
	var services, rpcs []string
	protoregistry.GlobalFiles.RangeFilesByPackage("fwav.v1", func(f protoreflect.FileDescriptor) bool {
		for i := 0; i < f.Services().Len(); i++ {
			s := f.Services().Get(i)
			services = append(services, string(s.FullName()))
			for j := 0; j < s.Methods().Len(); j++ {
				rpcs = append(rpcs, string(s.FullName())+"/"+string(s.Methods().Get(j).Name()))
			}
		}
		return true
	})
	sameSet := func(what string, got, want []string) {
		t.Helper()
		g, w := slices.Sorted(slices.Values(got)), slices.Sorted(slices.Values(want))
		if !slices.Equal(g, w) || len(slices.Compact(g)) != len(got) {
			t.Errorf("%s = %v, the registry's fwav.v1 has %v", what, got, want)
		}
	}
	sameSet("Services", fwavclient.Services, services)
	sameSet("AllRPCs", fwavclient.AllRPCs, rpcs)
	if len(fwavclient.AllRPCs) == 0 || len(fwavclient.Services) == 0 {
		t.Fatal("empty lists")
	}
}

func TestDescriptorListsMatchTheGRPCServiceDescs(t *testing.T) {
	// The generated grpc.ServiceDescs, in the API's declaration order.
	descs := []grpc.ServiceDesc{
		fwavv1.PlanningService_ServiceDesc,
		fwavv1.FlatnessService_ServiceDesc,
		fwavv1.ControlService_ServiceDesc,
		fwavv1.SimulationService_ServiceDesc,
		fwavv1.EvaluationService_ServiceDesc,
		fwavv1.FleetService_ServiceDesc,
		fwavv1.InfoService_ServiceDesc,
	}
	var services []string
	for _, d := range descs {
		services = append(services, d.ServiceName)
	}
	if !slices.Equal(fwavclient.Services, services) {
		t.Errorf("Services = %v, want %v", fwavclient.Services, services)
	}
	// Each service's RPCs in AllRPCs are its descriptor's methods in order.
	for _, svc := range fwavclient.Services {
		d, err := protoregistry.GlobalFiles.FindDescriptorByName(protoreflect.FullName(svc))
		if err != nil {
			t.Fatalf("%s: %v", svc, err)
		}
		var want []string
		ms := d.(protoreflect.ServiceDescriptor).Methods()
		for j := 0; j < ms.Len(); j++ {
			want = append(want, svc+"/"+string(ms.Get(j).Name()))
		}
		var got []string
		for _, r := range fwavclient.AllRPCs {
			if strings.HasPrefix(r, svc+"/") {
				got = append(got, r)
			}
		}
		if !slices.Equal(got, want) {
			t.Errorf("%s RPCs = %v, want %v", svc, got, want)
		}
	}
	if fwavclient.AllRPCs[0] != "fwav.v1.PlanningService/PlanTrajectory" ||
		fwavclient.AllRPCs[len(fwavclient.AllRPCs)-1] != "fwav.v1.InfoService/GetServerInfo" {
		t.Errorf("AllRPCs order: %v", fwavclient.AllRPCs)
	}
}
