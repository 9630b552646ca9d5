# Plain-manifest equivalent of the Helm chart's defaults (deploy/helm/fwav).
# ServiceAccount without an API token (fwav never talks to the API server).
# Apply with: kubectl apply -n fwav -k deploy/k8s
apiVersion: v1
kind: ServiceAccount
metadata:
  name: fwav
  labels:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
automountServiceAccountToken: false
