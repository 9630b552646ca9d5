//! The server as a whole: health, reflection, GetServerInfo, UNIMPLEMENTED
//! answers, and graceful shutdown.

use crate::util;

use std::collections::BTreeSet;

use fwav::api::pb;
use tokio_stream::StreamExt;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
use tonic_reflection::pb::v1::ServerReflectionRequest;
use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

#[tokio::test]
async fn health_reports_serving_overall_and_per_service() {
    let t = util::spawn_server().await;
    let mut health = HealthClient::new(t.channel().await);
    for service in [
        "",
        "fwav.v1.PlanningService",
        "fwav.v1.ControlService",
        "fwav.v1.InfoService",
    ] {
        let r = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status(), ServingStatus::Serving, "service {service:?}");
    }
    let unknown = health
        .check(HealthCheckRequest {
            service: "nope.Service".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), tonic::Code::NotFound);
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn reflection_lists_all_six_services() {
    let t = util::spawn_server().await;
    let mut client = ServerReflectionClient::new(t.channel().await);
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut answers = client
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .unwrap()
        .into_inner();
    let first = answers.next().await.expect("one answer").unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = first.message_response else {
        panic!("unexpected reflection answer {first:?}")
    };
    let names: BTreeSet<String> = list.service.into_iter().map(|s| s.name).collect();
    for s in [
        "fwav.v1.PlanningService",
        "fwav.v1.FlatnessService",
        "fwav.v1.ControlService",
        "fwav.v1.SimulationService",
        "fwav.v1.EvaluationService",
        "fwav.v1.InfoService",
        "grpc.health.v1.Health",
    ] {
        assert!(names.contains(s), "{s} missing from {names:?}");
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn server_info_reports_versions_defaults_and_limits() {
    let t = util::spawn_server().await;
    let info = t
        .info()
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.server_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(info.api_version, "fwav.v1");
    let v = info.default_vehicle.expect("default vehicle");
    assert_eq!(v.mass_kg, Some(0.029));
    assert_eq!(v.gravity_m_per_s2, Some(9.8));
    let gains = info.default_gains.expect("default gains");
    assert_eq!(gains.preset(), pb::GainPreset::Paper);
    assert!(gains.position_gain_per_s.is_some() && gains.filter_damping_ratio.is_some());
    let limits = info.limits.expect("limits");
    assert!(limits.max_segments >= 10_000);
    assert!(
        info.implemented_rpcs
            .contains(&"fwav.v1.InfoService/GetServerInfo".to_owned())
    );
    for (name, on) in fwav::api::RPCS {
        assert_eq!(
            info.implemented_rpcs.contains(&(*name).to_owned()),
            *on,
            "{name}"
        );
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn unimplemented_rpcs_say_what_is_missing() {
    let t = util::spawn_server().await;
    if !fwav::api::planning::IMPLEMENTED {
        let e = t
            .planning()
            .await
            .plan_trajectory(pb::PlanTrajectoryRequest::default())
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unimplemented);
        assert!(e.message().contains("planner"), "{}", e.message());
    }
    if !fwav::api::flatness::IMPLEMENTED {
        let e = t
            .flatness()
            .await
            .evaluate_flatness(pb::EvaluateFlatnessRequest::default())
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unimplemented);
    }
    if !fwav::api::simulation::IMPLEMENTED {
        let e = t
            .simulation()
            .await
            .simulate_flight(pb::SimulateFlightRequest::default())
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unimplemented);
    }
    if !fwav::api::evaluation::IMPLEMENTED {
        let e = t
            .evaluation()
            .await
            .evaluate_tracking(pb::EvaluateTrackingRequest::default())
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unimplemented);
    }
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn shutdown_stops_accepting_calls() {
    let t = util::spawn_server().await;
    let url = t.url();
    t.server.shutdown().await.unwrap();
    let after = pb::info_service_client::InfoServiceClient::connect(url).await;
    assert!(
        after.is_err(),
        "server still accepts connections after shutdown"
    );
}
