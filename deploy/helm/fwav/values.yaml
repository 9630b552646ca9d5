# Default values for the fwav chart. deploy/k8s/ holds the same objects as
# plain manifests (what `helm template fwav deploy/helm/fwav` renders, minus
# Helm's bookkeeping labels); tests/it/deploy_files.rs checks they agree.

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
# The admin port (FWAV_ADMIN_LISTEN=0.0.0.0:<adminPort>): plaintext
# Prometheus /metrics, /healthz and grpc.health.v1, for the kubelet's probes
# and in-cluster scrapers (port name "admin"). The probes use it, so they work
# when the gRPC port serves TLS.
adminPort: 9090

# TLS on the gRPC port: the name of a `kubernetes.io/tls` Secret (keys
# tls.crt, tls.key), mounted read-only at /etc/fwav/tls (FWAV_TLS_CERT,
# FWAV_TLS_KEY):
#   kubectl -n fwav create secret tls fwav-tls --cert=server.crt --key=server.key
# "" serves plaintext (then set server.insecure).
# clientCaSecretName: a Secret with key ca.crt; enables mutual TLS
# (FWAV_TLS_CLIENT_CA).
tls:
  secretName: fwav-tls
  clientCaSecretName: ""

# Bearer tokens: a Secret holding the tokens file (TOML, [[token]] with name,
# secret, scopes) under `key`, mounted read-only at /etc/fwav/tokens
# (FWAV_TOKENS_FILE):
#   kubectl -n fwav create secret generic fwav-tokens --from-file=tokens.toml
# "" disables tokens (then set server.insecure).
tokens:
  secretName: fwav-tokens
  key: tokens.toml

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
  # FWAV_INSECURE: the server refuses to listen on the pod address without
  # TLS and tokens unless this is set; the chart refuses to render either.
  insecure: false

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

# Native gRPC probes (grpc.health.v1) on the admin port. Readiness asks for the whole server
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
