apiVersion: v2
name: fwav
description: >-
  fwav gRPC server: minimum-snap trajectory planning, differential flatness and
  tracking control for flapping-wing aerial vehicles.
type: application
# Chart version (bump on any chart change).
version: 0.1.0
# The fwav version this chart deploys by default (image tag); tests check it
# equals the crate version in Cargo.toml.
appVersion: "0.1.0"
kubeVersion: ">=1.27.0-0"
keywords:
  - grpc
  - trajectory-planning
  - flapping-wing
