# Every optional feature on: mutual TLS, HPA, vehicle ConfigMap, extra env,
# annotations.
# Used by `helm lint`/`helm template` in .ci/deploy and rendered to
# deploy/helm/rendered/all-features.yaml; tests/it/deploy_integration.rs runs the
# server with the vehicle TOML below through FWAV_VEHICLE.
tls:
  secretName: fwav-tls
  clientCaSecretName: fwav-client-ca
autoscaling:
  enabled: true
  minReplicas: 2
  maxReplicas: 6
  targetCPUUtilizationPercentage: 60
vehicle:
  enabled: true
  # A heavier airframe (32 g, e.g. with a camera payload), every
  # VehicleParams field given (the TOML format refuses unknown or missing
  # fields). Thrust coefficient chosen for hover at 11.5 Hz.
  toml: |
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
extraEnv:
  - name: RUST_BACKTRACE
    value: "1"
podAnnotations:
  example.com/team: flight-control
