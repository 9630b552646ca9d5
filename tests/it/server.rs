//! The server as a whole: health, reflection, GetServerInfo, every RPC of
//! the contract routed, and graceful shutdown. The RPC and service names come
//! from the descriptor (`fwav::api::RPCS`), not from lists written here.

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
    let mut services = vec![String::new()];
    services.extend(contract_services());
    for service in services {
        let r = health
            .check(HealthCheckRequest {
                service: service.clone(),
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
async fn reflection_lists_every_service_of_the_contract() {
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
    let mut expected = contract_services();
    expected.insert("grpc.health.v1.Health".into());
    assert_eq!(
        expected.len(),
        8,
        "seven fwav services and health: {expected:?}"
    );
    for s in &expected {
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
    // every RPC the descriptor declares, in its order, and nothing else
    assert_eq!(info.implemented_rpcs, fwav::api::RPCS);
    assert!(
        info.implemented_rpcs
            .contains(&"fwav.v1.InfoService/GetServerInfo".to_owned())
    );
    t.server.shutdown().await.unwrap();
}

/// The service names of the contract (`fwav.v1.PlanningService`, ...), from
/// the descriptor's RPC list.
fn contract_services() -> BTreeSet<String> {
    fwav::api::RPCS
        .iter()
        .map(|rpc| rpc.split_once('/').expect("Service/Method").0.to_owned())
        .collect()
}

/// Every RPC of the descriptor has a handler: an empty body (sent as a
/// one-message stream, which serves unary methods too) is answered with
/// anything but UNIMPLEMENTED, while a method outside the contract is
/// UNIMPLEMENTED (so the check can tell the two apart).
#[tokio::test]
async fn every_rpc_of_the_contract_is_served() {
    let t = util::spawn_server().await;
    assert!(fwav::api::RPCS.len() >= 8, "{:?}", fwav::api::RPCS);
    for rpc in fwav::api::RPCS {
        let code = empty_call(&t, &format!("/{rpc}")).await;
        assert_ne!(code, tonic::Code::Unimplemented, "{rpc}");
    }
    let code = empty_call(&t, "/fwav.v1.PlanningService/NoSuchMethod").await;
    assert_eq!(code, tonic::Code::Unimplemented);
    t.server.shutdown().await.unwrap();
}

/// The code of a call of `path` with one empty message (OK when it succeeds
/// or streams an answer).
async fn empty_call(t: &util::TestServer, path: &str) -> tonic::Code {
    let mut grpc = tonic::client::Grpc::new(t.channel().await);
    grpc.ready().await.expect("channel ready");
    let path: http::uri::PathAndQuery = path.parse().expect("path");
    let call = grpc.streaming(
        tonic::Request::new(tokio_stream::iter(vec![Vec::new()])),
        path,
        util::RawCodec,
    );
    match tokio::time::timeout(std::time::Duration::from_secs(10), call).await {
        Err(_) => panic!("no answer within 10 s"),
        Ok(Err(status)) => status.code(),
        Ok(Ok(response)) => {
            let mut stream = response.into_inner();
            match tokio::time::timeout(std::time::Duration::from_secs(10), stream.message()).await {
                Ok(Err(status)) => status.code(),
                _ => tonic::Code::Ok,
            }
        }
    }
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
