"""ALL_RPCS and SERVICES come from the generated descriptors: they name every
service and method of the generated fwav.v1 modules, once each, grouped by
service in declaration order. No server is needed (conftest still wants
FWAV_ADDR set; any value does: FWAV_ADDR=x pytest tests/test_descriptors.py)."""

import importlib
import pkgutil

from google.protobuf import descriptor_pool

import fwav_client.v1
from fwav_client import ALL_RPCS, SERVICES


def _generated_modules():
    for m in pkgutil.iter_modules(fwav_client.v1.__path__):
        if m.name.endswith("_pb2"):
            yield importlib.import_module(f"fwav_client.v1.{m.name}")


def test_lists_cover_every_generated_service_once():
    services: list[str] = []
    rpcs: list[str] = []
    for module in _generated_modules():
        for s in module.DESCRIPTOR.services_by_name.values():
            services.append(s.full_name)
            rpcs.extend(f"{s.full_name}/{m.name}" for m in s.methods)
    assert sorted(SERVICES) == sorted(services)
    assert sorted(ALL_RPCS) == sorted(rpcs)
    assert len(set(ALL_RPCS)) == len(ALL_RPCS) > 0
    assert isinstance(ALL_RPCS, tuple) and all(isinstance(r, str) for r in ALL_RPCS)
    assert isinstance(SERVICES, tuple) and all(isinstance(s, str) for s in SERVICES)


def test_rpcs_are_grouped_by_service_in_declaration_order():
    pool = descriptor_pool.Default()
    grouped: list[str] = []
    for service in SERVICES:
        grouped.extend(f"{service}/{m.name}" for m in pool.FindServiceByName(service).methods)
    assert list(ALL_RPCS) == grouped
    assert ALL_RPCS[0] == "fwav.v1.PlanningService/PlanTrajectory"
    assert ALL_RPCS[-1] == "fwav.v1.InfoService/GetServerInfo"
    assert SERVICES[0] == "fwav.v1.PlanningService"
    assert SERVICES[-1] == "fwav.v1.InfoService"

