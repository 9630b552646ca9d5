# Default values for the fwav chart. deploy/k8s/ holds the same objects as
# plain manifests (what `helm template fwav deploy/helm/fwav` renders, minus
# Helm's bookkeeping labels); tests/deploy_files.rs checks they agree.

# Ignored when autoscaling.enabled is true (the HPA owns the replica count).
replicaCount: 2

image:
  repository: fwav
  # Defaults to the chart's appVersion.
  tag: ""
  pullPolicy: IfNotPresent

imagePullSecrets: []
nameOverride: ""
fullnameOverride: ""

serviceAccount:
  create: true
  # Defaults to the full name.
  name: ""
  annotations: {}

# The gRPC port inside the pod (FWAV_LISTEN=0.0.0.0:<containerPort>).
containerPort: 50051

service:
  type: ClusterIP
  port: 50051
  annotations: {}
  # Also create "<fullname>-headless" (clusterIP: None) so gRPC clients can
  # resolve every ready pod and balance per call (dns:/// + round_robin).
  headless: true

server:
  # FWAV_SHUTDOWN_GRACE_S: how long in-flight calls and TrackControl streams
  # may drain after SIGTERM. Must be below terminationGracePeriodSeconds
  # minus preStopSleepSeconds.
  shutdownGraceSeconds: 10
  # FWAV_MAX_SESSIONS: concurrent TrackControl sessions per pod.
  maxSessions: 64
  # FWAV_LOG (tracing EnvFilter) and FWAV_LOG_FORMAT (text | json).
  log: info
  logFormat: json

# Sleep before SIGTERM so endpoint removal reaches kube-proxy, meshes and
# client resolvers while the pod still serves (needs `sleep` in the image).
preStopSleepSeconds: 3
# Hard kill deadline; > preStopSleepSeconds + server.shutdownGraceSeconds.
terminationGracePeriodSeconds: 20

# Vehicle parameters (TOML, the fields of fwav::vehicle::VehicleParams) used
# where a request gives none. Disabled: the server's built-in defaults.
# Enabled: a ConfigMap holding `toml` is mounted and FWAV_VEHICLE points at it.
vehicle:
  enabled: false
  toml: ""

# Extra environment variables for the container (list of EnvVar).
extraEnv: []

resources:
  requests:
    cpu: 250m
    memory: 64Mi
  limits:
    cpu: "2"
    memory: 512Mi

# Native gRPC probes (grpc.health.v1). Readiness asks for the whole server
# (""), which turns NOT_SERVING as soon as a graceful shutdown starts;
# liveness asks for InfoService, which stays SERVING while draining, so a
# draining pod is taken out of rotation but not restarted.
probes:
  readiness:
    service: ""
    periodSeconds: 5
    timeoutSeconds: 2
    failureThreshold: 2
  liveness:
    service: fwav.v1.InfoService
    periodSeconds: 10
    timeoutSeconds: 3
    failureThreshold: 3
  startup:
    service: ""
    periodSeconds: 1
    timeoutSeconds: 2
    failureThreshold: 30

podSecurityContext:
  runAsNonRoot: true
  runAsUser: 10001
  runAsGroup: 10001
  seccompProfile:
    type: RuntimeDefault

securityContext:
  allowPrivilegeEscalation: false
  readOnlyRootFilesystem: true
  privileged: false
  capabilities:
    drop:
      - ALL

autoscaling:
  enabled: false
  minReplicas: 2
  maxReplicas: 10
  targetCPUUtilizationPercentage: 70

podDisruptionBudget:
  enabled: true
  maxUnavailable: 1

podAnnotations: {}
podLabels: {}
nodeSelector: {}
tolerations: []
affinity: {}
# Spread replicas over nodes (soft).
topologySpread:
  enabled: true
  maxSkew: 1
  topologyKey: kubernetes.io/hostname
