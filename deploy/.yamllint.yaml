# yamllint settings for the deployment YAML (used by .ci/deploy).
extends: default
rules:
  line-length: {max: 120}
  document-start: disable
  indentation: {indent-sequences: whatever}
  comments: {min-spaces-from-content: 1}
  truthy: {check-keys: false}
