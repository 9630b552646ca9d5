apiVersion: v1
kind: Service
metadata:
  name: {{ include "fwav.fullname" . }}
  labels:
    {{- include "fwav.labels" . | nindent 4 }}
  {{- with .Values.service.annotations }}
  annotations:
    {{- toYaml . | nindent 4 }}
  {{- end }}
spec:
  type: {{ .Values.service.type }}
  selector:
    {{- include "fwav.selectorLabels" . | nindent 4 }}
  ports:
    - name: grpc
      port: {{ .Values.service.port }}
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
{{- if .Values.service.headless }}
---
# One DNS A record per ready pod: for client-side load balancing
# (grpc "dns:///<name>:<port>" with the round_robin policy).
apiVersion: v1
kind: Service
metadata:
  name: {{ include "fwav.headlessName" . }}
  labels:
    {{- include "fwav.labels" . | nindent 4 }}
spec:
  type: ClusterIP
  clusterIP: None
  selector:
    {{- include "fwav.selectorLabels" . | nindent 4 }}
  ports:
    - name: grpc
      port: {{ .Values.service.port }}
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
{{- end }}
