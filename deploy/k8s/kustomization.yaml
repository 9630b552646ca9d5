# The chart's defaults as plain manifests:
#   kubectl create namespace fwav
#   kubectl apply -n fwav -k deploy/k8s
# Keep in sync with `helm template fwav deploy/helm/fwav` (tests/it/deploy_files.rs
# compares them with deploy/helm/rendered/default.yaml).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - serviceaccount.yaml
  - service.yaml
  - deployment.yaml
  - pdb.yaml
