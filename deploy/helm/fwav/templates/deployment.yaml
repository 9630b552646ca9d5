{{- include "fwav.checkGrace" . }}
apiVersion: apps/v1
kind: Deployment
metadata:
  name: {{ include "fwav.fullname" . }}
  labels:
    {{- include "fwav.labels" . | nindent 4 }}
spec:
  {{- if not .Values.autoscaling.enabled }}
  replicas: {{ .Values.replicaCount }}
  {{- end }}
  revisionHistoryLimit: 5
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  selector:
    matchLabels:
      {{- include "fwav.selectorLabels" . | nindent 6 }}
  template:
    metadata:
      {{- if or .Values.podAnnotations .Values.vehicle.enabled }}
      annotations:
        {{- if .Values.vehicle.enabled }}
        # Roll the pods when the vehicle parameters change.
        checksum/vehicle: {{ .Values.vehicle.toml | sha256sum }}
        {{- end }}
        {{- with .Values.podAnnotations }}
        {{- toYaml . | nindent 8 }}
        {{- end }}
      {{- end }}
      labels:
        {{- include "fwav.labels" . | nindent 8 }}
        {{- with .Values.podLabels }}
        {{- toYaml . | nindent 8 }}
        {{- end }}
    spec:
      serviceAccountName: {{ include "fwav.serviceAccountName" . }}
      automountServiceAccountToken: false
      # No service-link variables: for a Service named "fwav" they would be
      # <NAME>_PORT, <NAME>_SERVICE_HOST, ... with the server's FWAV_ prefix.
      enableServiceLinks: false
      terminationGracePeriodSeconds: {{ .Values.terminationGracePeriodSeconds }}
      {{- with .Values.imagePullSecrets }}
      imagePullSecrets:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      securityContext:
        {{- toYaml .Values.podSecurityContext | nindent 8 }}
      containers:
        - name: fwav
          image: "{{ .Values.image.repository }}:{{ .Values.image.tag | default .Chart.AppVersion }}"
          imagePullPolicy: {{ .Values.image.pullPolicy }}
          args: ["serve"]
          ports:
            - name: grpc
              containerPort: {{ .Values.containerPort }}
              protocol: TCP
            - name: admin
              containerPort: {{ .Values.adminPort }}
              protocol: TCP
          env:
            - name: FWAV_LISTEN
              value: "0.0.0.0:{{ .Values.containerPort }}"
            - name: FWAV_ADMIN_LISTEN
              value: "0.0.0.0:{{ .Values.adminPort }}"
            # `fwav health` in the pod asks the admin port (plaintext gRPC
            # health, whatever the gRPC port serves).
            - name: FWAV_HEALTH_ADDR
              value: "http://127.0.0.1:{{ .Values.adminPort }}"
            {{- if .Values.tls.secretName }}
            - name: FWAV_TLS_CERT
              value: /etc/fwav/tls/tls.crt
            - name: FWAV_TLS_KEY
              value: /etc/fwav/tls/tls.key
            {{- end }}
            {{- if .Values.tls.clientCaSecretName }}
            - name: FWAV_TLS_CLIENT_CA
              value: /etc/fwav/client-ca/ca.crt
            {{- end }}
            {{- if .Values.tokens.secretName }}
            - name: FWAV_TOKENS_FILE
              value: /etc/fwav/tokens/{{ .Values.tokens.key }}
            {{- end }}
            {{- if .Values.server.insecure }}
            - name: FWAV_INSECURE
              value: "1"
            {{- end }}
            - name: FWAV_SHUTDOWN_GRACE_S
              value: {{ .Values.server.shutdownGraceSeconds | quote }}
            - name: FWAV_MAX_SESSIONS
              value: {{ .Values.server.maxSessions | quote }}
            - name: FWAV_LOG
              value: {{ .Values.server.log | quote }}
            - name: FWAV_LOG_FORMAT
              value: {{ .Values.server.logFormat | quote }}
            {{- if .Values.vehicle.enabled }}
            - name: FWAV_VEHICLE
              value: /etc/fwav/vehicle/vehicle.toml
            {{- end }}
            {{- with .Values.extraEnv }}
            {{- toYaml . | nindent 12 }}
            {{- end }}
          startupProbe:
            grpc:
              port: {{ .Values.adminPort }}
              service: {{ .Values.probes.startup.service | quote }}
            periodSeconds: {{ .Values.probes.startup.periodSeconds }}
            timeoutSeconds: {{ .Values.probes.startup.timeoutSeconds }}
            failureThreshold: {{ .Values.probes.startup.failureThreshold }}
          readinessProbe:
            grpc:
              port: {{ .Values.adminPort }}
              service: {{ .Values.probes.readiness.service | quote }}
            periodSeconds: {{ .Values.probes.readiness.periodSeconds }}
            timeoutSeconds: {{ .Values.probes.readiness.timeoutSeconds }}
            failureThreshold: {{ .Values.probes.readiness.failureThreshold }}
          livenessProbe:
            grpc:
              port: {{ .Values.adminPort }}
              service: {{ .Values.probes.liveness.service | quote }}
            periodSeconds: {{ .Values.probes.liveness.periodSeconds }}
            timeoutSeconds: {{ .Values.probes.liveness.timeoutSeconds }}
            failureThreshold: {{ .Values.probes.liveness.failureThreshold }}
          {{- if gt (int .Values.preStopSleepSeconds) 0 }}
          lifecycle:
            preStop:
              exec:
                command: ["sleep", "{{ .Values.preStopSleepSeconds }}"]
          {{- end }}
          resources:
            {{- toYaml .Values.resources | nindent 12 }}
          securityContext:
            {{- toYaml .Values.securityContext | nindent 12 }}
          volumeMounts:
            - name: tmp
              mountPath: /tmp
            {{- if .Values.tls.secretName }}
            - name: tls
              mountPath: /etc/fwav/tls
              readOnly: true
            {{- end }}
            {{- if .Values.tls.clientCaSecretName }}
            - name: client-ca
              mountPath: /etc/fwav/client-ca
              readOnly: true
            {{- end }}
            {{- if .Values.tokens.secretName }}
            - name: tokens
              mountPath: /etc/fwav/tokens
              readOnly: true
            {{- end }}
            {{- if .Values.vehicle.enabled }}
            - name: vehicle
              mountPath: /etc/fwav/vehicle
              readOnly: true
            {{- end }}
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        {{- if .Values.tls.secretName }}
        - name: tls
          secret:
            secretName: {{ .Values.tls.secretName }}
            items:
              - key: tls.crt
                path: tls.crt
              - key: tls.key
                path: tls.key
        {{- end }}
        {{- if .Values.tls.clientCaSecretName }}
        - name: client-ca
          secret:
            secretName: {{ .Values.tls.clientCaSecretName }}
            items:
              - key: ca.crt
                path: ca.crt
        {{- end }}
        {{- if .Values.tokens.secretName }}
        - name: tokens
          secret:
            secretName: {{ .Values.tokens.secretName }}
            items:
              - key: {{ .Values.tokens.key }}
                path: {{ .Values.tokens.key }}
        {{- end }}
        {{- if .Values.vehicle.enabled }}
        - name: vehicle
          configMap:
            name: {{ include "fwav.vehicleConfigMap" . }}
        {{- end }}
      {{- if .Values.topologySpread.enabled }}
      topologySpreadConstraints:
        - maxSkew: {{ .Values.topologySpread.maxSkew }}
          topologyKey: {{ .Values.topologySpread.topologyKey }}
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              {{- include "fwav.selectorLabels" . | nindent 14 }}
      {{- end }}
      {{- with .Values.nodeSelector }}
      nodeSelector:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with .Values.affinity }}
      affinity:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with .Values.tolerations }}
      tolerations:
        {{- toYaml . | nindent 8 }}
      {{- end }}
