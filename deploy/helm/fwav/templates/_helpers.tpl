{{/* Chart name, truncated to the 63-character DNS label limit. */}}
{{- define "fwav.name" -}}
{{- default .Chart.Name .Values.nameOverride | trunc 63 | trimSuffix "-" }}
{{- end }}

{{/*
Full name: the release name when it already contains the chart name (so
`helm install fwav ...` gives objects named "fwav"), else "<release>-<chart>".
*/}}
{{- define "fwav.fullname" -}}
{{- if .Values.fullnameOverride }}
{{- .Values.fullnameOverride | trunc 63 | trimSuffix "-" }}
{{- else }}
{{- $name := default .Chart.Name .Values.nameOverride }}
{{- if contains $name .Release.Name }}
{{- .Release.Name | trunc 63 | trimSuffix "-" }}
{{- else }}
{{- printf "%s-%s" .Release.Name $name | trunc 63 | trimSuffix "-" }}
{{- end }}
{{- end }}
{{- end }}

{{/* Headless service name (leaves room for the suffix). */}}
{{- define "fwav.headlessName" -}}
{{- printf "%s-headless" (include "fwav.fullname" . | trunc 54 | trimSuffix "-") }}
{{- end }}

{{- define "fwav.chart" -}}
{{- printf "%s-%s" .Chart.Name .Chart.Version | replace "+" "_" | trunc 63 | trimSuffix "-" }}
{{- end }}

{{/* Labels on every object. */}}
{{- define "fwav.labels" -}}
helm.sh/chart: {{ include "fwav.chart" . }}
{{ include "fwav.selectorLabels" . }}
app.kubernetes.io/version: {{ .Chart.AppVersion | quote }}
app.kubernetes.io/component: grpc-server
app.kubernetes.io/part-of: fwav
app.kubernetes.io/managed-by: {{ .Release.Service }}
{{- end }}

{{/* Labels that select the pods (immutable once deployed). */}}
{{- define "fwav.selectorLabels" -}}
app.kubernetes.io/name: {{ include "fwav.name" . }}
app.kubernetes.io/instance: {{ .Release.Name }}
{{- end }}

{{- define "fwav.serviceAccountName" -}}
{{- if .Values.serviceAccount.create }}
{{- default (include "fwav.fullname" .) .Values.serviceAccount.name }}
{{- else }}
{{- default "default" .Values.serviceAccount.name }}
{{- end }}
{{- end }}

{{/* The vehicle ConfigMap's name. */}}
{{- define "fwav.vehicleConfigMap" -}}
{{- printf "%s-vehicle" (include "fwav.fullname" . | trunc 55 | trimSuffix "-") }}
{{- end }}

{{/* Fails the render when the grace periods are not ordered. */}}
{{- define "fwav.checkGrace" -}}
{{- $need := add (int .Values.preStopSleepSeconds) (int .Values.server.shutdownGraceSeconds) }}
{{- if le (int .Values.terminationGracePeriodSeconds) (int $need) }}
{{- fail (printf "terminationGracePeriodSeconds (%d) must exceed preStopSleepSeconds + server.shutdownGraceSeconds (%d)" (int .Values.terminationGracePeriodSeconds) (int $need)) }}
{{- end }}
{{- if and (not (and .Values.tls.secretName .Values.tokens.secretName)) (not .Values.server.insecure) }}
{{- fail "the server refuses a non-loopback listener without TLS and tokens: set tls.secretName and tokens.secretName, or server.insecure=true" }}
{{- end }}
{{- if and .Values.vehicle.enabled (not .Values.vehicle.toml) }}
{{- fail "vehicle.enabled is true but vehicle.toml is empty" }}
{{- end }}
{{- end }}
