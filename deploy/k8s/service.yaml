# Plain-manifest equivalent of the Helm chart's defaults (deploy/helm/fwav).
# ClusterIP service (port "grpc", appProtocol grpc) and a headless service
# for client-side load balancing (dns:///fwav-headless.<ns>.svc:50051).
# Apply with: kubectl apply -n fwav -k deploy/k8s
apiVersion: v1
kind: Service
metadata:
  name: fwav
  labels:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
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
# One DNS A record per ready pod: for client-side load balancing
# (grpc "dns:///<name>:<port>" with the round_robin policy).
apiVersion: v1
kind: Service
metadata:
  name: fwav-headless
  labels:
    app.kubernetes.io/name: fwav
    app.kubernetes.io/instance: fwav
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/component: grpc-server
    app.kubernetes.io/part-of: fwav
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
