---
# Source: fwav/templates/pdb.yaml
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: fwav
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: fwav
      app.kubernetes.io/instance: fwav

---
# Source: fwav/templates/serviceaccount.yaml
apiVersion: v1
kind: ServiceAccount
metadata:
  name: fwav
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
automountServiceAccountToken: false

---
# Source: fwav/templates/configmap-vehicle.yaml
apiVersion: v1
kind: ConfigMap
metadata:
  name: fwav-vehicle
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
data:
  vehicle.toml: |
    mass_kg = 0.032
    gravity_m_per_s2 = 9.81
    inertia_kg_m2 = [2.3e-5, 2.2e-5, 1.2e-5]
    thrust_coefficient_n_per_hz2 = 0.0023737
    body_drag_n_s2_per_m2 = [0.05, 0.08, 0.05]
    vertical_drag_n_s2_per_m2 = [0.05, 0.08, 0.05]
    tail_velocity_torque_n_m_s2_per_m2_rad = [1.0e-4, 1.0e-4, 2.0e-5]
    tail_flap_torque_n_m_per_hz2_rad = [1.0e-6, 1.0e-6, 2.0e-7]
    wind_vane_n_m_s2_per_m2_rad = 1.0e-4
    rate_damping_n_m_s_per_rad = [1.0e-4, 1.0e-4, 1.0e-4]
    flap_time_constant_s = 0.05
    rudder_time_constant_s = 0.03
    elevator_time_constant_s = 0.03
    flap_frequency_min_hz = 7.0
    flap_frequency_max_hz = 16.0
    rudder_max_rad = 0.7
    elevator_max_rad = 0.5

---
# Source: fwav/templates/service.yaml
apiVersion: v1
kind: Service
metadata:
  name: fwav
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc

---
# Source: fwav/templates/service.yaml
# One DNS A record per ready pod: for client-side load balancing
# (grpc "dns:///<name>:<port>" with the round_robin policy).
apiVersion: v1
kind: Service
metadata:
  name: fwav-headless
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
spec:
  type: ClusterIP
  clusterIP: None
  selector:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc

---
# Source: fwav/templates/deployment.yaml
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fwav
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
spec:
  revisionHistoryLimit: 5
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: fwav
      app.kubernetes.io/instance: fwav
  template:
    metadata:
      annotations:
        # Roll the pods when the vehicle parameters change.
        checksum/vehicle: 045248ee41573d5a45fe63c1663609699266782b5fa3739759e0f89b73505a23
        example.com/team: flight-control
      labels:
        helm.sh/chart: fwav-0.1.0
        app.kubernetes.io/name: fwav
        app.kubernetes.io/instance: fwav
        app.kubernetes.io/version: "0.1.0"
        app.kubernetes.io/component: grpc-server
        app.kubernetes.io/part-of: fwav
        app.kubernetes.io/managed-by: Helm
    spec:
      serviceAccountName: fwav
      automountServiceAccountToken: false
      # No service-link variables: for a Service named "fwav" they would be
      # <NAME>_PORT, <NAME>_SERVICE_HOST, ... with the server's FWAV_ prefix.
      enableServiceLinks: false
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsGroup: 10001
        runAsNonRoot: true
        runAsUser: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: fwav
          image: "fwav:0.1.0"
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: admin
              containerPort: 9090
              protocol: TCP
          env:
            - name: FWAV_LISTEN
              value: "0.0.0.0:50051"
            - name: FWAV_ADMIN_LISTEN
              value: "0.0.0.0:9090"
            # `fwav health` in the pod asks the admin port (plaintext gRPC
            # health, whatever the gRPC port serves).
            - name: FWAV_HEALTH_ADDR
              value: "http://127.0.0.1:9090"
            - name: FWAV_TLS_CERT
              value: /etc/fwav/tls/tls.crt
            - name: FWAV_TLS_KEY
              value: /etc/fwav/tls/tls.key
            - name: FWAV_TLS_CLIENT_CA
              value: /etc/fwav/client-ca/ca.crt
            - name: FWAV_TOKENS_FILE
              value: /etc/fwav/tokens/tokens.toml
            - name: FWAV_SHUTDOWN_GRACE_S
              value: "10"
            - name: FWAV_MAX_SESSIONS
              value: "64"
            - name: FWAV_LOG
              value: "info"
            - name: FWAV_LOG_FORMAT
              value: "json"
            - name: FWAV_VEHICLE
              value: /etc/fwav/vehicle/vehicle.toml
            - name: RUST_BACKTRACE
              value: "1"
          startupProbe:
            grpc:
              port: 9090
              service: ""
            periodSeconds: 1
            timeoutSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 9090
              service: ""
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 9090
              service: "fwav.v1.InfoService"
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            preStop:
              exec:
                command: ["sleep", "3"]
          resources:
            limits:
              cpu: "2"
              memory: 512Mi
            requests:
              cpu: 250m
              memory: 64Mi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop:
              - ALL
            privileged: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: tmp
              mountPath: /tmp
            - name: tls
              mountPath: /etc/fwav/tls
              readOnly: true
            - name: client-ca
              mountPath: /etc/fwav/client-ca
              readOnly: true
            - name: tokens
              mountPath: /etc/fwav/tokens
              readOnly: true
            - name: vehicle
              mountPath: /etc/fwav/vehicle
              readOnly: true
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        - name: tls
          secret:
            secretName: fwav-tls
            items:
              - key: tls.crt
                path: tls.crt
              - key: tls.key
                path: tls.key
        - name: client-ca
          secret:
            secretName: fwav-client-ca
            items:
              - key: ca.crt
                path: ca.crt
        - name: tokens
          secret:
            secretName: fwav-tokens
            items:
              - key: tokens.toml
                path: tokens.toml
        - name: vehicle
          configMap:
            name: fwav-vehicle
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: fwav
              app.kubernetes.io/instance: fwav

---
# Source: fwav/templates/hpa.yaml
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: fwav
  labels:
    helm.sh/chart: fwav-0.1.0
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
    app.kubernetes.io/managed-by: Helm
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: fwav
  minReplicas: 2
  maxReplicas: 6
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 60
  behavior:
    scaleDown:
      # Scale in slowly: a removed pod ends its TrackControl streams.
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
