{{- if .Values.vehicle.enabled }}
apiVersion: v1
kind: ConfigMap
metadata:
  name: {{ include "fwav.vehicleConfigMap" . }}
  labels:
    {{- include "fwav.labels" . | nindent 4 }}
data:
  vehicle.toml: |
    {{- .Values.vehicle.toml | trimSuffix "\n" | nindent 4 }}
{{- end }}
