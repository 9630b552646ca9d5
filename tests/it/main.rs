//! fwav's integration tests: one test binary (`cargo test --test it`), one
//! module per behaviour, one shared harness.
//!
//! - [`util`]: the harness: an in-process server on a loopback port, typed
//!   clients, control-stream helpers, and [`util::shared_data`], the one way
//!   to find the shared reference data (`$FWAV_SHARED_DATA`, else
//!   `../shared/data` beside the repository).
//! - [`planner_check`]: an independent dense check of planned trajectories.
//! - [`deploy_support`]: readers for the deployment files.
//!
//! Run one area with a filter on the module path, e.g.
//! `cargo test --test it planner_` or `cargo test --test it track_control::`.
//! The container tests (`container::`) need `FWAV_CONTAINER_IMAGE` (set by
//! `.ci/run`) and otherwise say they are skipped.

mod deploy_support;
mod planner_check;
mod util;

mod architecture_doc;
mod banded;
mod bounded_work;
mod cli_pipes;
mod closed_loop;
mod container;
mod contract_defaults;
mod contract_stream;
mod control_simulate_rpc;
mod control_unit;
mod deploy_files;
mod deploy_integration;
mod error_info;
mod evaluate_tracking;
mod flatness_cli;
mod flatness_map;
mod flatness_rpc;
mod flatness_sim;
mod fleet;
mod fleet_page;
mod hostile;
mod load;
mod metrics_alloc;
mod metrics_flights;
mod planner_api;
mod planner_cases;
mod planner_cli;
mod planner_free_joints;
mod planner_golden;
mod planner_known;
mod planner_robust;
mod planner_routing;
mod planner_time;
mod plots;
mod position_hold;
mod readme_figures;
mod robust_tracking;
mod security;
mod server;
mod sim_disturbances;
mod sim_dynamics;
mod sim_turn;
mod stream;
mod streaming;
mod track_control;
mod track_control_planned;
mod trajectory_files;
