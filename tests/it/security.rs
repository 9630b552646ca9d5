//! TLS, mutual TLS, bearer tokens with scopes and the loopback rule,
//! against the real server on loopback, with certificates made here (rcgen):
//! a CA, a server certificate for `localhost` and 127.0.0.1, a client
//! certificate from that CA and one from another CA. Also the idle timeout
//! under TLS (streams are found through `TlsConnectInfo`).

use crate::util;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use fwav::api::pb;
use fwav::server::auth::Tokens;
use fwav::server::security::SecurityError;
use fwav::server::tls::TlsConfig;
use fwav::server::{RunningServer, SecurityConfig, ServerConfig, ServerError};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Code;
use tonic::metadata::MetadataValue;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};

const PLAN_SECRET: &str = "plan-only-secret-7f3a9c2e1b";
const CONTROL_SECRET: &str = "station-secret-4d8e2a6f0c9b";
const TOKENS: &str = r#"
[[token]]
name = "mission-planner"
secret = "plan-only-secret-7f3a9c2e1b"
scopes = ["plan"]

[[token]]
name = "ground-station-1"
secret = "station-secret-4d8e2a6f0c9b"
scopes = ["plan", "control"]
"#;

/// A certificate and its key, in PEM.
struct Pem {
    cert: String,
    key: String,
}

/// The test PKI, with every file also written to a temporary directory.
struct Pki {
    ca: String,
    server: Pem,
    client: Pem,
    /// A client certificate signed by another CA.
    stranger: Pem,
    dir: tempfile::TempDir,
}

fn ca(name: &str) -> (String, Issuer<'static, KeyPair>) {
    let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
    params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    params.distinguished_name.push(DnType::CommonName, name);
    params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let key = KeyPair::generate().unwrap();
    let cert = params.self_signed(&key).unwrap();
    (cert.pem(), Issuer::new(params, key))
}

fn leaf(issuer: &Issuer<'static, KeyPair>, names: &[&str], usage: ExtendedKeyUsagePurpose) -> Pem {
    let mut params =
        CertificateParams::new(names.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
    params.distinguished_name.push(DnType::CommonName, names[0]);
    params.use_authority_key_identifier_extension = true;
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![usage];
    let key = KeyPair::generate().unwrap();
    let cert = params.signed_by(&key, issuer).unwrap();
    Pem {
        cert: cert.pem(),
        key: key.serialize_pem(),
    }
}

impl Pki {
    fn new() -> Self {
        let (ca_pem, issuer) = ca("fwav test CA");
        let (_, other_issuer) = ca("some other CA");
        let pki = Self {
            server: leaf(
                &issuer,
                &["localhost", "127.0.0.1"],
                ExtendedKeyUsagePurpose::ServerAuth,
            ),
            client: leaf(
                &issuer,
                &["ground-station-1"],
                ExtendedKeyUsagePurpose::ClientAuth,
            ),
            stranger: leaf(
                &other_issuer,
                &["intruder"],
                ExtendedKeyUsagePurpose::ClientAuth,
            ),
            ca: ca_pem,
            dir: tempfile::tempdir().unwrap(),
        };
        for (name, text) in [
            ("ca.pem", &pki.ca),
            ("server.pem", &pki.server.cert),
            ("server.key", &pki.server.key),
            ("client.pem", &pki.client.cert),
            ("client.key", &pki.client.key),
            ("stranger.pem", &pki.stranger.cert),
            ("stranger.key", &pki.stranger.key),
            ("tokens.toml", &TOKENS.to_string()),
            ("plan.token", &format!("{PLAN_SECRET}\n")),
            ("control.token", &format!("{CONTROL_SECRET}\n")),
        ] {
            std::fs::write(pki.dir.path().join(name), text).unwrap();
        }
        pki
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Server TLS from the files, optionally with the client CA (mTLS).
    fn server_tls(&self, mutual: bool) -> TlsConfig {
        let ca = self.path("ca.pem");
        TlsConfig::from_pem_files(
            &self.path("server.pem"),
            &self.path("server.key"),
            mutual.then_some(ca.as_path()),
        )
        .unwrap()
    }

    fn client_tls(&self) -> ClientTlsConfig {
        ClientTlsConfig::new()
            .ca_certificate(Certificate::from_pem(&self.ca))
            .domain_name("localhost")
    }
}

fn tokens() -> Arc<Tokens> {
    Arc::new(Tokens::from_toml(TOKENS, "tokens.toml").unwrap())
}

async fn serve(security: SecurityConfig) -> util::TestServer {
    util::spawn_server_with(ServerConfig {
        security,
        ..ServerConfig::default()
    })
    .await
}

/// A channel to `url`, with TLS settings if given; errors as text.
async fn channel(url: String, tls: Option<ClientTlsConfig>) -> Result<Channel, String> {
    let mut endpoint = Endpoint::from_shared(url).unwrap();
    if let Some(tls) = tls {
        endpoint = endpoint.tls_config(tls).map_err(|e| format!("{e:?}"))?;
    }
    tokio::time::timeout(Duration::from_secs(10), endpoint.connect())
        .await
        .map_err(|_| "connect timed out".to_string())?
        .map_err(|e| format!("{e:?}"))
}

/// GetServerInfo over a fresh connection; `Err` if connecting or the call
/// fails (bounded by 10 s).
async fn info_call(
    url: String,
    tls: Option<ClientTlsConfig>,
    token: Option<&str>,
) -> Result<pb::GetServerInfoResponse, String> {
    let ch = channel(url, tls).await?;
    let mut client = pb::info_service_client::InfoServiceClient::new(ch);
    let mut request = tonic::Request::new(pb::GetServerInfoRequest {});
    if let Some(t) = token {
        request.metadata_mut().insert(
            "authorization",
            MetadataValue::try_from(format!("Bearer {t}")).unwrap(),
        );
    }
    tokio::time::timeout(Duration::from_secs(10), client.get_server_info(request))
        .await
        .map_err(|_| "call timed out".to_string())?
        .map(|r| r.into_inner())
        .map_err(|s| format!("{:?}: {}", s.code(), s.message()))
}

fn quickstart_request() -> pb::PlanTrajectoryRequest {
    serde_json::from_str(fwav::cli::quickstart::QUICKSTART_REQUEST).unwrap()
}

fn with_token<T>(message: T, token: Option<&str>) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    if let Some(t) = token {
        request.metadata_mut().insert(
            "authorization",
            MetadataValue::try_from(format!("Bearer {t}")).unwrap(),
        );
    }
    request
}

/// Asserts a refusal carries exactly the agreed message and no detail but
/// its ErrorInfo (reason UNAUTHENTICATED, or SCOPE_MISSING with the scope
/// only).
fn assert_bare(status: &tonic::Status, code: Code, message: &str) {
    assert_eq!(status.code(), code, "{status:?}");
    assert_eq!(status.message(), message, "{status:?}");
    let (reason, domain, meta) = fwav::api::status::error_info(status).expect("ErrorInfo");
    assert_eq!(domain, "fwav.v1");
    match code {
        Code::Unauthenticated => {
            assert_eq!(reason, "UNAUTHENTICATED");
            assert!(meta.is_empty(), "{meta:?}");
        }
        _ => {
            assert_eq!(reason, "SCOPE_MISSING");
            assert_eq!(meta.keys().collect::<Vec<_>>(), ["scope"], "{meta:?}");
        }
    }
    assert!(util::violations(status).is_empty(), "{status:?}");
    for name in ["mission-planner", "ground-station-1", "secret"] {
        assert!(
            !format!("{:?} {meta:?}", status.metadata()).contains(name),
            "{status:?}"
        );
    }
}

#[tokio::test]
async fn plaintext_client_cannot_talk_to_a_tls_server() {
    let pki = Pki::new();
    let t = serve(SecurityConfig {
        tls: Some(pki.server_tls(false)),
        ..Default::default()
    })
    .await;
    let plain = info_call(format!("http://{}", t.addr), None, None).await;
    assert!(plain.is_err(), "plaintext call answered: {plain:?}");
    // TLS with a CA that did not sign the server's certificate: refused too
    let (other_ca, _) = ca("not the server's CA");
    let untrusted = info_call(
        format!("https://{}", t.addr),
        Some(
            ClientTlsConfig::new()
                .ca_certificate(Certificate::from_pem(other_ca))
                .domain_name("localhost"),
        ),
        None,
    )
    .await;
    assert!(
        untrusted.is_err(),
        "untrusted server accepted: {untrusted:?}"
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn tls_client_with_the_ca_gets_info_and_a_plan() {
    let pki = Pki::new();
    let t = serve(SecurityConfig {
        tls: Some(pki.server_tls(false)),
        ..Default::default()
    })
    .await;
    // by name, and by IP address (the certificate has both)
    let info = info_call(format!("https://{}", t.addr), Some(pki.client_tls()), None)
        .await
        .unwrap();
    assert_eq!(info.api_version, "fwav.v1");
    let by_ip = info_call(
        format!("https://{}", t.addr),
        Some(ClientTlsConfig::new().ca_certificate(Certificate::from_pem(&pki.ca))),
        None,
    )
    .await
    .unwrap();
    assert_eq!(by_ip.api_version, "fwav.v1");

    let ch = channel(format!("https://{}", t.addr), Some(pki.client_tls()))
        .await
        .unwrap();
    let mut planner = pb::planning_service_client::PlanningServiceClient::new(ch.clone());
    let plan = planner
        .plan_trajectory(quickstart_request())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(plan.status(), pb::PlanStatus::Ok, "{}", plan.reason);
    assert!(
        !plan
            .trajectory
            .as_ref()
            .expect("a trajectory")
            .segments
            .is_empty()
    );
    // the same plan as over plaintext (answers are deterministic)
    let plain = util::spawn_server().await;
    let reference = plain
        .planning()
        .await
        .plan_trajectory(quickstart_request())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reference, plan);
    let health = HealthClient::new(ch)
        .check(HealthCheckRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(health.status(), ServingStatus::Serving);
    plain.server.shutdown().await.unwrap();
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn mutual_tls_needs_a_client_certificate_from_the_client_ca() {
    let pki = Pki::new();
    let t = serve(SecurityConfig {
        tls: Some(pki.server_tls(true)),
        ..Default::default()
    })
    .await;
    let url = format!("https://{}", t.addr);
    let none = info_call(url.clone(), Some(pki.client_tls()), None).await;
    assert!(none.is_err(), "no client certificate, answered: {none:?}");
    let stranger = info_call(
        url.clone(),
        Some(
            pki.client_tls()
                .identity(Identity::from_pem(&pki.stranger.cert, &pki.stranger.key)),
        ),
        None,
    )
    .await;
    assert!(
        stranger.is_err(),
        "certificate of another CA accepted: {stranger:?}"
    );
    let good = info_call(
        url.clone(),
        Some(
            pki.client_tls()
                .identity(Identity::from_pem(&pki.client.cert, &pki.client.key)),
        ),
        None,
    )
    .await
    .unwrap();
    assert_eq!(good.api_version, "fwav.v1");
    // the server keeps serving after the refused handshakes
    let again = info_call(
        url,
        Some(
            pki.client_tls()
                .identity(Identity::from_pem(&pki.client.cert, &pki.client.key)),
        ),
        None,
    )
    .await;
    assert!(again.is_ok(), "{again:?}");
    t.server.shutdown().await.unwrap();
}

/// A TrackControl stream opened with `token`: the first response or the
/// refusal.
async fn open_session(
    ch: Channel,
    token: Option<&str>,
) -> Result<pb::track_control_response::Message, tonic::Status> {
    use pb::track_control_request::Message as In;
    let mut client = pb::control_service_client::ControlServiceClient::new(ch);
    let (tx, rx) = mpsc::channel(4);
    tx.send(pb::TrackControlRequest {
        message: Some(In::Start(util::line_session_start(5.0))),
    })
    .await
    .unwrap();
    let mut responses = client
        .track_control(with_token(ReceiverStream::new(rx), token))
        .await?
        .into_inner();
    let first = tokio::time::timeout(Duration::from_secs(10), responses.message())
        .await
        .expect("an answer within 10 s")?
        .expect("a first message");
    drop(tx);
    Ok(first.message.expect("a message"))
}

#[tokio::test]
async fn tokens_and_scopes_guard_every_rpc_but_health() {
    use pb::track_control_response::Message as Out;
    let t = serve(SecurityConfig {
        tokens: Some(tokens()),
        ..Default::default()
    })
    .await;
    let ch = t.channel().await;
    let mut info = pb::info_service_client::InfoServiceClient::new(ch.clone());
    let mut planner = pb::planning_service_client::PlanningServiceClient::new(ch.clone());
    let mut flatness = pb::flatness_service_client::FlatnessServiceClient::new(ch.clone());
    const BAD: &str = "missing or invalid credentials";

    // no token, a bogus one, a prefix of a real one, a real one under
    // another scheme: UNAUTHENTICATED with nothing else
    for token in [
        None,
        Some("bogus-bogus-bogus-bogus"),
        Some(&PLAN_SECRET[..20]),
    ] {
        let s = info
            .get_server_info(with_token(pb::GetServerInfoRequest {}, token))
            .await
            .unwrap_err();
        assert_bare(&s, Code::Unauthenticated, BAD);
        let s = planner
            .plan_trajectory(with_token(quickstart_request(), token))
            .await
            .unwrap_err();
        assert_bare(&s, Code::Unauthenticated, BAD);
        let s = open_session(ch.clone(), token).await.unwrap_err();
        assert_bare(&s, Code::Unauthenticated, BAD);
    }
    let mut basic = tonic::Request::new(pb::GetServerInfoRequest {});
    basic.metadata_mut().insert(
        "authorization",
        format!("Basic {CONTROL_SECRET}").parse().unwrap(),
    );
    assert_bare(
        &info.get_server_info(basic).await.unwrap_err(),
        Code::Unauthenticated,
        BAD,
    );
    // bad input with no token is refused before it is looked at
    let s = flatness
        .evaluate_flatness(pb::EvaluateFlatnessRequest::default())
        .await
        .unwrap_err();
    assert_bare(&s, Code::Unauthenticated, BAD);

    // plan-only token: plans, but may not fly
    let plan = planner
        .plan_trajectory(with_token(quickstart_request(), Some(PLAN_SECRET)))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(plan.status(), pb::PlanStatus::Ok);
    assert!(
        info.get_server_info(with_token(pb::GetServerInfoRequest {}, Some(PLAN_SECRET)))
            .await
            .is_ok()
    );
    let s = open_session(ch.clone(), Some(PLAN_SECRET))
        .await
        .unwrap_err();
    assert_bare(
        &s,
        Code::PermissionDenied,
        "this token may not call fwav.v1.ControlService/TrackControl",
    );
    // bad input with a valid token reaches the service (its own error)
    let s = flatness
        .evaluate_flatness(with_token(
            pb::EvaluateFlatnessRequest::default(),
            Some(PLAN_SECRET),
        ))
        .await
        .unwrap_err();
    assert_eq!(s.code(), Code::InvalidArgument, "{s:?}");

    // control token: a session starts
    match open_session(ch.clone(), Some(CONTROL_SECRET))
        .await
        .unwrap()
    {
        Out::Accepted(a) => assert!(!a.session_id.is_empty(), "{a:?}"),
        other => panic!("expected SessionAccepted, got {other:?}"),
    }

    // health needs no token
    let mut health = HealthClient::new(ch.clone());
    for service in ["", "fwav.v1.ControlService"] {
        let r = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status(), ServingStatus::Serving);
    }

    // reflection needs a token
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    let list = || {
        tokio_stream::iter(vec![ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        }])
    };
    let mut reflection = ServerReflectionClient::new(ch.clone());
    let s = reflection.server_reflection_info(list()).await.unwrap_err();
    assert_bare(&s, Code::Unauthenticated, BAD);
    let mut answers = reflection
        .server_reflection_info(with_token(list(), Some(PLAN_SECRET)))
        .await
        .unwrap()
        .into_inner();
    assert!(answers.message().await.unwrap().is_some());
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn tls_mutual_tls_and_tokens_together() {
    let pki = Pki::new();
    let t = serve(SecurityConfig {
        tls: Some(pki.server_tls(true)),
        tokens: Some(tokens()),
        insecure: false,
    })
    .await;
    let url = format!("https://{}", t.addr);
    let tls = || {
        Some(
            pki.client_tls()
                .identity(Identity::from_pem(&pki.client.cert, &pki.client.key)),
        )
    };
    let s = info_call(url.clone(), tls(), None).await.unwrap_err();
    assert_eq!(s, "Unauthenticated: missing or invalid credentials");
    assert!(
        info_call(url.clone(), tls(), Some(CONTROL_SECRET))
            .await
            .is_ok()
    );
    // a good token does not replace the client certificate
    assert!(
        info_call(url, Some(pki.client_tls()), Some(CONTROL_SECRET))
            .await
            .is_err()
    );
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_non_loopback_address_needs_tls_and_tokens_or_insecure() {
    let pki = Pki::new();
    // The rule is checked before binding: nothing listens on these.
    for addr in ["0.0.0.0:0", "[::]:0", "192.0.2.1:50051"] {
        for (security, missing) in [
            (SecurityConfig::default(), "TLS and tokens"),
            (
                SecurityConfig {
                    tls: Some(pki.server_tls(false)),
                    ..Default::default()
                },
                "tokens",
            ),
            (
                SecurityConfig {
                    tokens: Some(tokens()),
                    ..Default::default()
                },
                "TLS",
            ),
        ] {
            let e = RunningServer::start(ServerConfig {
                listen: addr.parse().unwrap(),
                security,
                ..ServerConfig::default()
            })
            .await
            .unwrap_err();
            assert!(
                matches!(
                    &e,
                    ServerError::Security(SecurityError::Unprotected { missing: m, .. }) if *m == missing
                ),
                "{e}"
            );
            assert!(e.to_string().contains("--insecure"), "{e}");
        }
    }
}

/// Runs the `fwav` binary with `args`, at most 60 s; (exit code, stdout, stderr).
fn fwav(args: &[&str], env: &[(&str, &str)]) -> (Option<i32>, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_fwav"));
    cmd.args(args)
        .env_remove("FWAV_LISTEN")
        .env_remove("FWAV_TOKEN")
        .env_remove("FWAV_INSECURE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("start fwav");
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "fwav {args:?} still running after 60 s; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn serve_on_all_interfaces_without_tls_and_tokens_refuses_to_start() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, stderr) = fwav(&["serve", "--listen", "0.0.0.0:0"], &[]);
    assert_ne!(code, Some(0), "{stderr}");
    assert!(code.is_some(), "killed by a signal: {stderr}");
    assert!(
        stderr.contains("refusing to serve on 0.0.0.0:0, which is not a loopback address, without TLS and tokens"),
        "{stderr}"
    );
    assert!(
        stderr.contains("--tls-cert FILE --tls-key FILE"),
        "{stderr}"
    );
    assert!(stderr.contains("--tokens FILE"), "{stderr}");
    assert!(!stderr.contains("fwav server listening"), "{stderr}");
    // the same through the environment, as a container would set it
    let (code, _, stderr) = fwav(
        &["serve"],
        &[("FWAV_LISTEN", "0.0.0.0:0"), ("FWAV_INSECURE", "false")],
    );
    assert_ne!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("refusing to serve on 0.0.0.0:0"),
        "{stderr}"
    );
    // only the missing half is asked for
    let (code, _, stderr) = fwav(
        &[
            "serve",
            "--listen",
            "[::]:0",
            "--tokens",
            &tokens_file(&dir),
        ],
        &[],
    );
    assert_ne!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("refusing to serve on [::]:0, which is not a loopback address, without TLS: add --tls-cert FILE --tls-key FILE"),
        "{stderr}"
    );
    // a value FWAV_INSECURE cannot mean is refused, not taken as yes or no
    let (code, _, stderr) = fwav(
        &["serve", "--listen", "127.0.0.1:0"],
        &[("FWAV_INSECURE", "perhaps")],
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("perhaps"), "{stderr}");
}

/// A valid tokens file in `dir`.
fn tokens_file(dir: &tempfile::TempDir) -> String {
    let path = dir.path().join("tokens.toml");
    std::fs::write(&path, TOKENS).unwrap();
    path.display().to_string()
}

#[test]
fn serve_names_the_bad_file_and_entry() {
    let pki = Pki::new();
    let bad_tokens = pki.path("bad-tokens.toml");
    std::fs::write(
        &bad_tokens,
        "[[token]]\nname = \"a\"\nsecret = \"aaaaaaaaaaaaaaaaaaaa\"\nscopes = [\"plan\"]\n\
         [[token]]\nname = \"b\"\nsecret = \"short\"\nscopes = [\"plan\"]\n",
    )
    .unwrap();
    let p = |n: &str| pki.path(n).display().to_string();
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            vec!["--tokens".into(), bad_tokens.display().to_string()],
            format!(
                "tokens file {}: token 2 (\"b\"): secret has 5 bytes; at least 16 are required",
                bad_tokens.display()
            ),
        ),
        (
            vec![
                "--tls-cert".into(),
                p("server.pem"),
                "--tls-key".into(),
                p("client.key"),
            ],
            format!(
                "TLS private key {} does not match the TLS certificate {}",
                p("client.key"),
                p("server.pem")
            ),
        ),
        (
            vec![
                "--tls-cert".into(),
                p("nope.pem"),
                "--tls-key".into(),
                p("server.key"),
            ],
            format!("TLS certificate chain {}: cannot read", p("nope.pem")),
        ),
        (
            vec![
                "--tls-cert".into(),
                p("server.pem"),
                "--tls-key".into(),
                p("server.key"),
                "--tls-client-ca".into(),
                p("tokens.toml"),
            ],
            format!("TLS client CA {}: not PEM", p("tokens.toml")),
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["serve", "--listen", "127.0.0.1:0"];
        args.extend(extra.iter().map(String::as_str));
        let (code, _, stderr) = fwav(&args, &[]);
        assert_ne!(code, Some(0), "{stderr}");
        assert!(stderr.contains(&expected), "{stderr:?} lacks {expected:?}");
        assert!(!stderr.contains("aaaaaaaaaaaaaaaa"), "{stderr}");
    }
}

#[tokio::test]
async fn cli_clients_use_tls_client_certificates_and_tokens() {
    let pki = Pki::new();
    let t = serve(SecurityConfig {
        tls: Some(pki.server_tls(true)),
        tokens: Some(tokens()),
        insecure: false,
    })
    .await;
    let url = format!("https://localhost:{}", t.addr.port());
    let ip_url = format!("https://{}", t.addr);
    let p = |n: &str| pki.path(n).display().to_string();
    let mtls = [
        "--ca-cert".to_string(),
        p("ca.pem"),
        "--client-cert".into(),
        p("client.pem"),
        "--client-key".into(),
        p("client.key"),
    ];
    let run = move |args: Vec<String>, env: Vec<(&'static str, String)>| {
        tokio::task::spawn_blocking(move || {
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
            fwav(&args, &env)
        })
    };
    let cmd = |head: &[&str], tail: &[String]| {
        head.iter()
            .map(|s| s.to_string())
            .chain(tail.iter().cloned())
            .collect::<Vec<_>>()
    };

    // info with a token file
    let mut args = cmd(
        &["info", "--addr", &url, "--token-file", &p("plan.token")],
        &mtls,
    );
    let (code, stdout, stderr) = run(args.clone(), vec![]).await.unwrap();
    assert_eq!(code, Some(0), "{stderr}");
    let info: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["api_version"], "fwav.v1", "{stdout}");
    // the token from the environment, the address by IP
    args = cmd(&["info", "--addr", &ip_url], &mtls);
    let (code, _, stderr) = run(args.clone(), vec![("FWAV_TOKEN", CONTROL_SECRET.into())])
        .await
        .unwrap();
    assert_eq!(code, Some(0), "{stderr}");
    // without a token
    let (code, _, stderr) = run(args, vec![]).await.unwrap();
    assert_ne!(code, Some(0));
    assert!(
        stderr.contains("missing or invalid credentials"),
        "{stderr}"
    );
    // without the CA for an https:// address
    let (code, _, stderr) = run(
        cmd(&["info", "--addr", &url, "--token", PLAN_SECRET], &[]),
        vec![],
    )
    .await
    .unwrap();
    assert_ne!(code, Some(0));
    assert!(stderr.contains("give --ca-cert"), "{stderr}");
    // TLS flags with an http:// address: an error, not a silent downgrade
    let (code, _, stderr) = run(
        cmd(&["info", "--addr", &format!("http://{}", t.addr)], &mtls),
        vec![],
    )
    .await
    .unwrap();
    assert_ne!(code, Some(0));
    assert!(stderr.contains("not an https:// address"), "{stderr}");

    // health: TLS and the client certificate, no token; the container's
    // health command reads its settings from the environment
    let (code, stdout, stderr) = run(
        vec!["health".into()],
        vec![
            ("FWAV_HEALTH_ADDR", url.clone()),
            ("FWAV_CA_CERT", p("ca.pem")),
            ("FWAV_CLIENT_CERT", p("client.pem")),
            ("FWAV_CLIENT_KEY", p("client.key")),
        ],
    )
    .await
    .unwrap();
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(stdout.trim(), "SERVING");
    // health without the client certificate: refused at the handshake
    let (code, _, stderr) = run(
        vec![
            "health".into(),
            "--addr".into(),
            url.clone(),
            "--ca-cert".into(),
            p("ca.pem"),
        ],
        vec![],
    )
    .await
    .unwrap();
    assert_ne!(code, Some(0), "{stderr}");

    // load: every call through the token interceptor
    let (code, stdout, stderr) = run(
        cmd(
            &[
                "load",
                "--addr",
                &url,
                "--rpc",
                "info",
                "--requests",
                "40",
                "--concurrency",
                "2",
                "--max-duration-s",
                "30",
                "--token-file",
                &p("plan.token"),
            ],
            &mtls,
        ),
        vec![],
    )
    .await
    .unwrap();
    assert_eq!(code, Some(0), "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["ok"], 40, "{stdout}");
    // the plan-only token may not run TrackControl sessions
    let (code, stdout, stderr) = run(
        cmd(
            &[
                "load",
                "--addr",
                &url,
                "--rpc",
                "track",
                "--requests",
                "4",
                "--concurrency",
                "1",
                "--max-duration-s",
                "30",
                "--token-file",
                &p("plan.token"),
            ],
            &mtls,
        ),
        vec![],
    )
    .await
    .unwrap();
    assert_eq!(code, Some(0), "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["ok"], 0, "{stdout}");
    assert!(
        report["errors"]["PermissionDenied"].as_u64().unwrap_or(0) >= 1,
        "{stdout}"
    );
    t.server.shutdown().await.unwrap();
}

/// `fwav_connections_closed_total{reason="idle"}` of this process.
fn idle_closes() -> u64 {
    let text = fwav::server::telemetry::prometheus().render();
    text.lines()
        .find_map(|l| l.strip_prefix("fwav_connections_closed_total{reason=\"idle\"} "))
        .map_or(0, |n| n.trim().parse().unwrap())
}

#[tokio::test]
async fn under_tls_an_open_stream_keeps_its_connection_and_an_idle_one_is_closed() {
    use pb::track_control_request::Message as In;
    use pb::track_control_response::Message as Out;
    let pki = Pki::new();
    let mut config = ServerConfig {
        security: SecurityConfig {
            tls: Some(pki.server_tls(false)),
            ..Default::default()
        },
        ..ServerConfig::default()
    };
    config.streams.idle_timeout = Some(Duration::from_secs(1));
    let t = util::spawn_server_with(config).await;
    let ch = channel(format!("https://{}", t.addr), Some(pki.client_tls()))
        .await
        .unwrap();
    let mut client = pb::control_service_client::ControlServiceClient::new(ch.clone());
    let (tx, rx) = mpsc::channel(4);
    let req = |m| pb::TrackControlRequest { message: Some(m) };
    tx.send(req(In::Start(pb::SessionStart {
        trajectory: Some(pb::Trajectory {
            segments: vec![pb::PolynomialSegment {
                duration_s: 10.0,
                x: vec![0.0, 0.4],
                y: vec![0.0],
                z: vec![0.0],
            }],
        }),
        start_mode: pb::StartMode::TrackImmediately as i32,
        watchdog_timeout_s: Some(30.0),
        ..Default::default()
    })))
    .await
    .unwrap();
    let mut rx = client
        .track_control(ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    let next = |m: Option<pb::TrackControlResponse>| m.and_then(|r| r.message);
    assert!(matches!(
        next(rx.message().await.unwrap()),
        Some(Out::Accepted(_))
    ));
    // 2.5 s with the stream open and quiet: the connection stays (the
    // stream is found through TlsConnectInfo).
    let before = idle_closes();
    tokio::time::sleep(Duration::from_millis(2500)).await;
    let v = |x, y, z| Some(pb::Vector3 { x, y, z });
    tx.send(req(In::State(pb::VehicleState {
        sequence: 1,
        sample_time_s: 0.1,
        position_m: v(0.04, 0.0, 0.0),
        velocity_m_per_s: v(0.4, 0.0, 0.0),
        attitude: Some(pb::Quaternion {
            w: 1.0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        angular_velocity_rad_per_s: v(0.0, 0.0, 0.0),
    })))
    .await
    .unwrap();
    match next(rx.message().await.unwrap()) {
        Some(Out::Command(c)) => assert_eq!(c.sequence, 1),
        other => panic!("expected a command, got {other:?}"),
    }
    assert_eq!(
        idle_closes(),
        before,
        "no idle close while the stream is open"
    );
    // End the stream, keep the channel: the idle connection is closed.
    drop(tx);
    while let Ok(Some(_)) = rx.message().await {}
    drop(rx);
    let ended = Instant::now();
    while idle_closes() == before {
        assert!(
            ended.elapsed() < Duration::from_secs(3),
            "the idle TLS connection was not closed within 3 s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let took = ended.elapsed();
    assert!(took > Duration::from_millis(800), "closed after {took:?}");
}
