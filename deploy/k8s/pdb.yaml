# Plain-manifest equivalent of the Helm chart's defaults (deploy/helm/fwav).
# Voluntary disruptions (drains) take down at most one pod at a time.
# Apply with: kubectl apply -n fwav -k deploy/k8s
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: fwav
  labels:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: fwav
      app.kubernetes.io/instance: fwav
