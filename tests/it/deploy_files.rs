//! Static checks of the deployment files (no Docker engine or cluster here):
//! the Dockerfile, `.dockerignore`, `deploy/compose.yaml`, the Helm chart and
//! its golden renders (`deploy/helm/rendered/`), and the plain manifests in
//! `deploy/k8s/`. Each check compares a file against another file or against
//! what the built `fwav` binary documents, so a change on one side without
//! the other fails here.

use crate::deploy_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

use deploy_support::*;
use serde_yaml_ng::Value;

const BINARY: &str = "fwav";

fn cargo_toml() -> toml::Table {
    read("Cargo.toml").parse().expect("Cargo.toml parses")
}

fn crate_version() -> String {
    cargo_toml()["package"]["version"]
        .as_str()
        .unwrap()
        .to_owned()
}

/// `(major, minor, patch)` of "1.89", "1.89.0".
fn semver(v: &str) -> (u64, u64, u64) {
    let mut it = v
        .split('.')
        .map(|p| p.parse::<u64>().expect("numeric version"));
    (
        it.next().unwrap(),
        it.next().unwrap_or(0),
        it.next().unwrap_or(0),
    )
}

/// The host target triple (the image builds for the same Linux family).
fn host_triple() -> String {
    let out = Command::new("rustc")
        .arg("-vV")
        .output()
        .expect("rustc -vV");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("host line")
        .to_owned()
}

/// The highest `rust-version` among the locked dependencies the host
/// platform builds (and the crate).
fn highest_dependency_msrv() -> ((u64, u64, u64), String) {
    let out = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--locked"])
        .args(["--filter-platform", &host_triple()])
        .current_dir(root())
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut best = ((0, 0, 0), String::new());
    for p in meta["packages"].as_array().unwrap() {
        if let Some(rv) = p["rust_version"].as_str() {
            let v = semver(rv);
            if v > best.0 {
                best = (v, format!("{} {}", p["name"], p["version"]));
            }
        }
    }
    best
}

/// (image, tag) of `image:tag`.
fn split_image(image: &str) -> (&str, &str) {
    image
        .rsplit_once(':')
        .unwrap_or_else(|| panic!("image {image:?} has no pinned tag"))
}

#[test]
fn dockerfile_has_a_pinned_rust_builder_and_a_slim_debian_runtime() {
    let df = Dockerfile::load();
    assert_eq!(
        df.stages.len(),
        4,
        "builder, prebuilt, build-output (= FWAV_BUILD), runtime"
    );
    let builder = df.stage("builder");
    let runtime = df.stage("runtime");
    assert_eq!(
        df.final_stage().name.as_deref(),
        Some("runtime"),
        "the image is the runtime stage"
    );

    let (repo, tag) = split_image(&builder.image);
    assert_eq!(repo, "rust", "official rust image");
    let (version, variant) = tag.split_once('-').expect("rust:<version>-slim-<debian>");
    assert_eq!(
        version.split('.').count(),
        3,
        "pin the full Rust version, got {version}"
    );
    let rust = semver(version);
    assert!(rust >= (1, 88, 0), "Rust {version} < 1.88");
    let (msrv, who) = highest_dependency_msrv();
    assert!(
        rust >= msrv,
        "builder Rust {version} is older than {who} needs ({msrv:?})"
    );
    let debian = variant
        .strip_prefix("slim-")
        .expect("builder uses a slim rust variant");

    let (repo, tag) = split_image(&runtime.image);
    assert_eq!(repo, "debian");
    assert_eq!(
        tag,
        format!("{debian}-slim"),
        "runtime must be the builder's Debian release (same glibc)"
    );
}

#[test]
fn dockerfile_builds_locked_release_with_a_dependency_layer() {
    let df = Dockerfile::load();
    let builder = df.stage("builder");
    let builds: Vec<usize> = builder
        .instructions
        .iter()
        .enumerate()
        .filter(|(_, i)| i.keyword == "RUN" && i.args.contains("cargo build"))
        .map(|(n, _)| n)
        .collect();
    assert_eq!(builds.len(), 2, "a dependency build and the real build");
    for &n in &builds {
        let args = &builder.instructions[n].args;
        assert!(args.contains("--release"), "not --release: {args}");
        assert!(args.contains("--locked"), "not --locked: {args}");
    }
    let copy_all = builder
        .instructions
        .iter()
        .position(|i| i.keyword == "COPY" && i.args.trim() == ". .")
        .expect("COPY . . of the sources");
    assert!(
        builds[0] < copy_all && copy_all < builds[1],
        "the dependency build must come before the sources are copied"
    );
    // Before the dependency build only the manifest, lock file, build script
    // and protos are copied, so source edits do not invalidate that layer.
    let allowed: BTreeSet<&str> = ["Cargo.toml", "Cargo.lock", "build.rs", "proto"].into();
    for i in &builder.instructions[..builds[0]] {
        if i.keyword == "COPY" {
            let (_, rest) = i.flags();
            let words: Vec<&str> = rest.split_whitespace().collect();
            for src in &words[..words.len() - 1] {
                assert!(allowed.contains(src), "early COPY of {src} defeats caching");
                assert!(root().join(src).exists(), "COPY source {src} missing");
            }
        }
    }
    assert!(
        builder
            .one("SHELL")
            .exec_form()
            .unwrap()
            .contains(&"pipefail".to_owned()),
        "pipes in RUN need pipefail"
    );
}

/// Runs the Dockerfile's stub step (the RUN before the first `cargo build`)
/// in a scratch directory holding `manifest` as Cargo.toml.
fn run_stub_step(manifest: &str) -> tempfile::TempDir {
    let df = Dockerfile::load();
    let builder = df.stage("builder");
    let shell = builder.one("SHELL").exec_form().unwrap();
    let stub = builder
        .instructions
        .iter()
        .take_while(|i| !(i.keyword == "RUN" && i.args.contains("cargo build")))
        .filter(|i| i.keyword == "RUN")
        .last()
        .expect("a stub RUN before the dependency build");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("Cargo.toml"), manifest).unwrap();
    let status = Command::new(&shell[0])
        .args(&shell[1..])
        .arg(&stub.args)
        .current_dir(dir.path())
        .status()
        .expect("run the stub step");
    assert!(status.success(), "stub step failed: {}", stub.args);
    dir
}

/// The files cargo requires for the explicit targets of a manifest.
fn explicit_target_files(manifest: &toml::Table) -> Vec<String> {
    let mut files = vec!["src/main.rs".to_owned(), "src/lib.rs".to_owned()];
    for (kind, dir) in [
        ("bench", "benches"),
        ("example", "examples"),
        ("test", "tests"),
    ] {
        for t in manifest
            .get(kind)
            .and_then(|v| v.as_array())
            .into_iter()
            .flatten()
        {
            let name = t["name"].as_str().unwrap();
            files.push(match t.get("path").and_then(|p| p.as_str()) {
                Some(p) => p.to_owned(),
                None => format!("{dir}/{name}.rs"),
            });
        }
    }
    files
}

#[test]
fn dockerfile_stub_step_creates_every_target_the_manifest_names() {
    // The real manifest, and one with every kind of explicit target added
    // (benches arrive with criterion; cargo refuses missing target files).
    let real = read("Cargo.toml");
    let extended = format!(
        "{real}\n[[bench]]\nname = \"plan_speed\"\nharness = false\n\n\
         [[example]]\nname = \"demo\"\n\n[[test]]\nname = \"extra\"\n"
    );
    for manifest in [real, extended] {
        let table: toml::Table = manifest.parse().unwrap();
        let dir = run_stub_step(&manifest);
        let files = explicit_target_files(&table);
        for f in &files {
            assert!(
                dir.path().join(f).is_file(),
                "stub step did not create {f} (a [[target]] with a custom path needs the Dockerfile updated)"
            );
        }
    }
}

#[test]
fn dockerfile_runtime_runs_only_the_built_binary_as_non_root() {
    let df = Dockerfile::load();
    let builder = df.stage("builder");
    let runtime = df.stage("runtime");

    // The binary the manifest builds is what the builder exports ...
    let bins = cargo_toml()["bin"].as_array().unwrap().clone();
    assert!(bins.iter().any(|b| b["name"].as_str() == Some(BINARY)));
    let build = builder
        .all("RUN")
        .into_iter()
        .rfind(|i| i.args.contains("cargo build"))
        .unwrap();
    let exported = format!("strip --strip-debug -o /out/bin/{BINARY} target/release/{BINARY}");
    assert!(
        build.args.contains(&exported),
        "the release build must export target/release/{BINARY}: {}",
        build.args
    );

    // ... by default the build-output stage is the builder; with
    // FWAV_BUILD=prebuilt it is a context holding the same /out layout, made
    // by deploy/container/build-image.sh with the builder's export commands
    // (what .ci/run builds and tests/it/container.rs runs) ...
    assert_eq!(df.global_args["FWAV_BUILD"], "builder");
    let output = df.stage("build-output");
    assert_eq!(
        output.image, "builder",
        "FWAV_BUILD defaults to the builder"
    );
    assert!(output.instructions.is_empty(), "build-output only selects");
    let prebuilt = df.stage("prebuilt");
    assert_eq!(prebuilt.image, "scratch");
    assert_eq!(prebuilt.instructions.len(), 1);
    assert_eq!(prebuilt.one("COPY").args, "out/ /out/");
    let script = read("deploy/container/build-image.sh");
    for needle in [
        format!("strip --strip-debug -o \"$context/out/bin/{BINARY}\" \"$binary\""),
        "cp -R config/. \"$context/out/config/\"".to_owned(),
        "cargo build --release --locked".to_owned(),
        "--build-arg FWAV_BUILD=prebuilt".to_owned(),
        "--target runtime".to_owned(),
        "--format docker".to_owned(),
    ] {
        assert!(
            script.contains(&needle),
            "build-image.sh does not export as the builder does: {needle}"
        );
    }
    let stages_before_runtime: Vec<&str> = df
        .stages
        .iter()
        .map_while(|st| st.name.as_deref().filter(|n| *n != "runtime"))
        .collect();
    assert_eq!(
        stages_before_runtime,
        ["builder", "prebuilt", "build-output"]
    );

    // ... and the runtime copies exactly that and config/, nothing else.
    let copies = runtime.all("COPY");
    let mut sources = BTreeMap::new();
    for c in &copies {
        let (flags, rest) = c.flags();
        assert_eq!(
            flags.get("from").map(String::as_str),
            Some("build-output"),
            "runtime copies only from the build output: {}",
            c.args
        );
        let words: Vec<&str> = rest.split_whitespace().collect();
        assert_eq!(words.len(), 2, "one source per COPY: {rest}");
        sources.insert(words[0].to_owned(), words[1].to_owned());
    }
    let bin_out = format!("/out/bin/{BINARY}");
    let expected: BTreeSet<&str> = [bin_out.as_str(), "/out/config/"].into_iter().collect();
    assert_eq!(
        sources.keys().map(String::as_str).collect::<BTreeSet<_>>(),
        expected
    );
    let installed = &sources[&format!("/out/bin/{BINARY}")];
    assert!(build.args.contains("cp -R config/. /out/config/"));

    let entry = runtime.one("ENTRYPOINT").exec_form().expect("exec form");
    assert_eq!(&entry[0], installed, "ENTRYPOINT runs the copied binary");
    let cmd = runtime.one("CMD").exec_form().expect("exec form");
    assert_eq!(cmd, vec!["serve"]);
    assert!(subcommands().contains("serve"));

    // Non-root, numeric (Kubernetes' runAsNonRoot can only verify a numeric
    // USER), and the account the RUN creates.
    let user = &runtime.one("USER").args;
    let (uid, gid) = user.split_once(':').expect("USER uid:gid");
    let uid: u32 = uid.parse().expect("numeric uid");
    let gid: u32 = gid.parse().expect("numeric gid");
    assert!(uid != 0 && gid != 0, "USER must not be root");
    let useradd = runtime
        .all("RUN")
        .into_iter()
        .find(|i| i.args.contains("useradd"))
        .expect("the user is created");
    assert!(useradd.args.contains(&format!("--uid {uid}")));
    assert!(useradd.args.contains(&format!("--gid {gid}")));
    // Nothing runs after USER as root, and no toolchain reaches the runtime.
    let user_at = runtime
        .instructions
        .iter()
        .position(|i| i.keyword == "USER")
        .unwrap();
    assert!(
        !runtime.instructions[user_at..]
            .iter()
            .any(|i| i.keyword == "RUN"),
        "RUN after USER"
    );
    assert!(
        !runtime
            .instructions
            .iter()
            .any(|i| i.args.contains("cargo"))
    );
    assert_eq!(runtime.one("STOPSIGNAL").args, "SIGTERM");
}

#[test]
fn dockerfile_ports_env_and_health_check_agree_with_the_binary() {
    let df = Dockerfile::load();
    let runtime = df.stage("runtime");
    let env = runtime.env();
    let documented = documented_env();
    for name in env.keys() {
        assert!(
            documented.contains(name),
            "Dockerfile ENV {name} is not read by fwav (documented: {documented:?})"
        );
    }
    let expose: u16 = runtime.one("EXPOSE").args.parse().expect("one port");
    assert_eq!(env["FWAV_LISTEN"], format!("0.0.0.0:{expose}"));
    assert_eq!(port_of(&env["FWAV_HEALTH_ADDR"]), expose);
    assert_eq!(env["FWAV_LOG_FORMAT"], "json");
    let grace: f64 = env["FWAV_SHUTDOWN_GRACE_S"].parse().unwrap();
    assert!(grace > 0.0);

    let hc = runtime.one("HEALTHCHECK");
    let (flags, rest) = hc.flags();
    let argv = json_array(rest.strip_prefix("CMD").expect("HEALTHCHECK CMD").trim())
        .expect("exec-form health check");
    let entry = runtime.one("ENTRYPOINT").exec_form().unwrap();
    assert_eq!(argv[0], entry[0], "the health check runs the same binary");
    assert_eq!(argv[1], "health");
    assert!(
        subcommands().contains("health"),
        "fwav --help lists no health"
    );
    let options = long_options(&fwav_output(&["health", "--help"]));
    for a in argv[2..].iter().filter(|a| a.starts_with("--")) {
        assert!(options.contains(a.as_str()), "fwav health has no {a}");
    }
    // The check's own timeout fits inside Docker's.
    let check_timeout: f64 = argv
        .iter()
        .position(|a| a == "--timeout-s")
        .map(|i| argv[i + 1].parse().unwrap())
        .expect("bounded health check");
    assert!(check_timeout < duration_s(&flags["timeout"]));
    for f in ["interval", "timeout", "start-period", "retries"] {
        assert!(flags.contains_key(f), "HEALTHCHECK --{f}");
    }
}

#[test]
fn dockerfile_labels_follow_oci_and_the_crate() {
    let df = Dockerfile::load();
    let runtime = df.stage("runtime");
    let mut args = BTreeMap::new();
    for a in runtime.all("ARG") {
        let (k, v) = a.args.split_once('=').unwrap_or((&a.args, ""));
        args.insert(k.to_owned(), v.to_owned());
    }
    let mut labels = BTreeMap::new();
    for l in runtime.all("LABEL") {
        for (k, v) in key_values(&l.args) {
            labels.insert(k, substitute(&v, &args));
        }
    }
    let pkg = &cargo_toml()["package"];
    for key in ["title", "description", "version", "revision", "licenses"] {
        assert!(
            labels.contains_key(&format!("org.opencontainers.image.{key}")),
            "OCI label {key}"
        );
    }
    assert_eq!(labels["org.opencontainers.image.version"], crate_version());
    assert_eq!(
        labels["org.opencontainers.image.licenses"],
        pkg["license"].as_str().unwrap()
    );
    // The build commit ARG feeds build.rs through the same variable name.
    assert!(read("build.rs").contains("FWAV_GIT_COMMIT"));
    let builder = df.stage("builder");
    let build = builder
        .all("RUN")
        .into_iter()
        .rfind(|i| i.args.contains("cargo build"))
        .unwrap();
    assert!(
        build
            .args
            .starts_with("FWAV_GIT_COMMIT=\"${FWAV_GIT_COMMIT}\"")
    );
}

#[test]
fn binary_needs_only_libraries_of_a_slim_debian_base() {
    let out = Command::new("ldd")
        .arg(env!("CARGO_BIN_EXE_fwav"))
        .output()
        .expect("ldd is available on Linux");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    // libc6 and libgcc-s1 are "required" packages, in every debian:*-slim.
    let base = [
        "linux-vdso.so.1",
        "libc.so.6",
        "libm.so.6",
        "libgcc_s.so.1",
        "libpthread.so.0",
        "libdl.so.2",
        "librt.so.1",
    ];
    let mut seen = 0;
    for line in text.lines() {
        let lib = line.split_whitespace().next().unwrap_or("");
        if lib.starts_with('/') && lib.contains("ld-linux") {
            continue;
        }
        assert!(
            base.contains(&lib),
            "fwav links {lib}, absent from the runtime image"
        );
        seen += 1;
    }
    assert!(seen >= 2, "ldd output not understood: {text}");
}

/// Whether a .dockerignore pattern (directory forms only, as used here)
/// excludes a repository-relative path.
fn ignored(patterns: &[String], path: &str) -> bool {
    patterns.iter().any(|p| {
        let p = p.trim_end_matches('/');
        if let Some(any) = p.strip_prefix("**/") {
            path.split('/').any(|c| c == any)
        } else if p.contains('*') {
            let suffix = p.trim_start_matches('*');
            path.ends_with(suffix)
        } else {
            path == p || path.starts_with(&format!("{p}/"))
        }
    })
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn dockerignore_keeps_every_build_input() {
    let patterns: Vec<String> = read(".dockerignore")
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_owned)
        .collect();
    assert!(
        patterns.iter().all(|p| !p.starts_with('!')),
        "no negations expected"
    );
    for must in ["target/x", ".git/HEAD", ".ci/node_modules/x"] {
        assert!(ignored(&patterns, must), "{must} should be ignored");
    }
    for keep in [
        "Cargo.toml",
        "Cargo.lock",
        "build.rs",
        "src/main.rs",
        "proto/fwav/v1/common.proto",
        "config/vehicle.toml",
        "benches/x.rs",
        "examples/quickstart-plan.json",
    ] {
        assert!(!ignored(&patterns, keep), "{keep} must reach the build");
    }
    // Every file the sources embed at compile time reaches the build.
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    let mut embedded = 0;
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, _) in text.match_indices("include_str!(\"") {
            let rel = text[i + 14..].split('"').next().unwrap();
            let full = f.parent().unwrap().join(rel);
            let full = full.canonicalize().unwrap_or(full);
            let repo_rel = full
                .strip_prefix(root().canonicalize().unwrap())
                .unwrap_or_else(|_| panic!("{rel} outside the repository"))
                .to_string_lossy()
                .into_owned();
            assert!(
                !ignored(&patterns, &repo_rel),
                "{} embeds {repo_rel}, which .dockerignore drops",
                f.display()
            );
            embedded += 1;
        }
    }
    assert!(
        embedded >= 1,
        "expected the quickstart example to be embedded"
    );
}

#[test]
fn compose_service_matches_the_image() {
    let df = Dockerfile::load();
    let runtime = df.stage("runtime");
    let svc = compose_service();
    let build_dir = root().join("deploy").join(s(&svc, "build.context"));
    assert_eq!(
        build_dir.canonicalize().unwrap(),
        root().canonicalize().unwrap(),
        "compose builds from the repository root"
    );
    assert!(build_dir.join(s(&svc, "build.dockerfile")).is_file());

    let env = compose_env(&svc);
    let documented = documented_env();
    for k in env.keys() {
        assert!(documented.contains(k), "compose sets unknown {k}");
    }
    let expose: u16 = runtime.one("EXPOSE").args.parse().unwrap();
    assert_eq!(port_of(&env["FWAV_LISTEN"]), expose);
    assert_eq!(port_of(&env["FWAV_HEALTH_ADDR"]), expose);
    let ports: Vec<&str> = svc["ports"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    let admin = port_of(&env["FWAV_ADMIN_LISTEN"]);
    assert_eq!(env["FWAV_ADMIN_LISTEN"], format!("0.0.0.0:{admin}"));
    assert_eq!(ports.len(), 2, "the gRPC and the admin port");
    assert_eq!(port_of(ports[0]), expose, "container side of {}", ports[0]);
    assert_eq!(port_of(ports[1]), admin, "container side of {}", ports[1]);
    // Plaintext without tokens only on the host's loopback, and then the
    // server must be told (it refuses 0.0.0.0 otherwise).
    let tls = env.contains_key("FWAV_TLS_CERT") && env.contains_key("FWAV_TOKENS_FILE");
    if !tls {
        for p in &ports {
            assert!(
                p.starts_with("127.0.0.1:"),
                "plaintext compose publishes {p} beyond the loopback"
            );
        }
        assert_eq!(
            env.get("FWAV_INSECURE").map(String::as_str),
            Some("1"),
            "a plaintext server on 0.0.0.0 needs FWAV_INSECURE"
        );
    }
    let text = read("deploy/compose.yaml");
    for name in [
        "FWAV_TLS_CERT",
        "FWAV_TLS_KEY",
        "FWAV_TOKENS_FILE",
        "FWAV_TLS_CLIENT_CA",
    ] {
        assert!(
            text.contains(&format!("#   {name}: /run/secrets/")),
            "the commented TLS variant sets {name} to a secret file"
        );
    }

    // Same health check as the image.
    let test: Vec<String> = svc["healthcheck"]["test"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_owned())
        .collect();
    let (_, rest) = runtime.one("HEALTHCHECK").flags();
    let image_check = json_array(rest.strip_prefix("CMD").unwrap().trim()).unwrap();
    assert_eq!(test[0], "CMD");
    assert_eq!(test[1..], image_check[..]);

    assert!(
        ["always", "unless-stopped", "on-failure"].contains(&s(&svc, "restart")),
        "restart policy"
    );
    assert_eq!(s(&svc, "stop_signal"), "SIGTERM");
    let grace: f64 = env["FWAV_SHUTDOWN_GRACE_S"].parse().unwrap();
    let stop = duration_s(s(&svc, "stop_grace_period"));
    assert!(
        stop > grace + 1.0,
        "stop_grace_period {stop}s must exceed FWAV_SHUTDOWN_GRACE_S {grace}s"
    );
    assert_eq!(svc["read_only"].as_bool(), Some(true), "read-only root fs");
    assert_eq!(s(&svc, "user"), runtime.one("USER").args);
    assert_eq!(s(&svc, "cap_drop.0"), "ALL");
}

// ---------------------------------------------------------------- Kubernetes

/// `(apiVersion, kind)` pairs the manifests may use (all GA APIs).
const KNOWN_KINDS: &[(&str, &str)] = &[
    ("v1", "Service"),
    ("v1", "ServiceAccount"),
    ("v1", "ConfigMap"),
    ("apps/v1", "Deployment"),
    ("autoscaling/v2", "HorizontalPodAutoscaler"),
    ("policy/v1", "PodDisruptionBudget"),
];

fn kind(doc: &Value) -> &str {
    s(doc, "kind")
}

fn name(doc: &Value) -> &str {
    s(doc, "metadata.name")
}

fn is_dns_label(n: &str) -> bool {
    !n.is_empty()
        && n.len() <= 63
        && n.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        && !n.starts_with('-')
        && !n.ends_with('-')
}

/// Whether every `matchLabels`/selector entry appears in `labels`.
fn selects(selector: &Value, labels: &Value) -> bool {
    let sel = selector.as_mapping().expect("selector mapping");
    !sel.is_empty() && sel.iter().all(|(k, v)| labels.get(k) == Some(v))
}

/// The gRPC service names the server registers with grpc.health.v1.
fn health_services() -> BTreeSet<String> {
    let mut names: BTreeSet<String> = [String::new()].into();
    for e in std::fs::read_dir(root().join("proto/fwav/v1")).unwrap() {
        let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
        for line in text.lines() {
            if let Some(rest) = line.trim().strip_prefix("service ") {
                names.insert(format!(
                    "fwav.v1.{}",
                    rest.split_whitespace().next().unwrap()
                ));
            }
        }
    }
    assert!(names.contains("fwav.v1.InfoService"));
    names
}

/// Structural checks of one set of manifests; returns a short summary
/// (kinds present) for the caller to compare.
fn check_manifests(what: &str, docs: &[Value]) -> BTreeSet<String> {
    let df = Dockerfile::load();
    let runtime = df.stage("runtime");
    let expose: u16 = runtime.one("EXPOSE").args.parse().unwrap();
    let (uid, gid) = runtime.one("USER").args.split_once(':').unwrap();
    let uid: i64 = uid.parse().unwrap();
    let gid: i64 = gid.parse().unwrap();
    let documented = documented_env();
    let health = health_services();

    let mut kinds = BTreeSet::new();
    let mut seen = BTreeSet::new();
    for d in docs {
        let pair = (s(d, "apiVersion"), kind(d));
        assert!(KNOWN_KINDS.contains(&pair), "{what}: unknown {pair:?}");
        assert!(is_dns_label(name(d)), "{what}: bad name {}", name(d));
        assert!(
            seen.insert((kind(d).to_owned(), name(d).to_owned())),
            "{what}: duplicate {} {}",
            kind(d),
            name(d)
        );
        kinds.insert(kind(d).to_owned());
    }
    fn of<'a>(docs: &'a [Value], k: &'a str) -> impl Iterator<Item = &'a Value> + 'a {
        docs.iter().filter(move |d| kind(d) == k)
    }
    let deployments: Vec<&Value> = of(docs, "Deployment").collect();
    assert_eq!(deployments.len(), 1, "{what}: one Deployment");
    let dep = deployments[0];
    let selector = at(dep, "spec.selector.matchLabels");
    let pod = at(dep, "spec.template");
    let pod_labels = at(pod, "metadata.labels");
    assert!(
        selects(selector, pod_labels),
        "{what}: selector does not match the pod labels"
    );
    let spec = at(pod, "spec");
    let containers = spec["containers"].as_sequence().unwrap();
    assert_eq!(containers.len(), 1, "{what}: one container");
    let c = &containers[0];

    // Image tag = chart appVersion = crate version.
    let chart = &yaml_docs(&root().join("deploy/helm/fwav/Chart.yaml"))[0];
    let (_, tag) = split_image(s(c, "image"));
    assert_eq!(tag, s(chart, "appVersion"), "{what}: image tag");
    assert!(
        at(c, "command").is_null(),
        "{what}: keep the image ENTRYPOINT"
    );

    // Ports.
    let port = &c["ports"][0];
    assert_eq!(s(port, "name"), "grpc");
    assert_eq!(
        int(port, "containerPort"),
        i64::from(expose),
        "{what}: port"
    );

    // Environment: only names fwav reads; listen/health on the port.
    let mut env = BTreeMap::new();
    for e in c["env"].as_sequence().unwrap() {
        let n = s(e, "name");
        if n.starts_with("FWAV_") {
            assert!(documented.contains(n), "{what}: fwav does not read {n}");
        }
        env.insert(n.to_owned(), e["value"].as_str().map(str::to_owned));
    }
    let env_s = |k: &str| {
        env.get(k)
            .cloned()
            .flatten()
            .unwrap_or_else(|| panic!("{what}: env {k}"))
    };
    assert_eq!(env_s("FWAV_LISTEN"), format!("0.0.0.0:{expose}"));
    // The admin port (metrics, health for probes) is the second port.
    let admin = port_of(&env_s("FWAV_ADMIN_LISTEN"));
    assert_eq!(env_s("FWAV_ADMIN_LISTEN"), format!("0.0.0.0:{admin}"));
    assert_ne!(admin, expose);
    let admin_port = c["ports"]
        .as_sequence()
        .unwrap()
        .iter()
        .find(|p| p["name"].as_str() == Some("admin"))
        .unwrap_or_else(|| panic!("{what}: no port named admin"));
    assert_eq!(int(admin_port, "containerPort"), i64::from(admin));
    assert_eq!(port_of(&env_s("FWAV_HEALTH_ADDR")), admin);
    assert_eq!(env_s("FWAV_LOG_FORMAT"), "json");
    let grace: f64 = env_s("FWAV_SHUTDOWN_GRACE_S").parse().unwrap();

    // Native gRPC probes on the admin port (plaintext whatever the gRPC port
    // serves) and known health services; readiness on the whole server
    // (NOT_SERVING during the drain).
    for probe in ["readinessProbe", "livenessProbe", "startupProbe"] {
        let p = &c[probe];
        assert!(p.is_mapping(), "{what}: {probe} missing");
        assert_eq!(int(p, "grpc.port"), i64::from(admin), "{what}: {probe}");
        let svc = s(p, "grpc.service");
        assert!(
            health.contains(svc),
            "{what}: {probe} asks for {svc:?}, not registered with grpc.health.v1"
        );
        assert!(at(p, "httpGet").is_null() && at(p, "exec").is_null());
    }
    assert_eq!(s(c, "readinessProbe.grpc.service"), "");

    // Grace periods ordered: preStop sleep + drain < kill deadline.
    let pre_stop = match at(c, "lifecycle.preStop.exec.command").as_sequence() {
        Some(cmd) => {
            assert_eq!(cmd[0].as_str(), Some("sleep"));
            cmd[1].as_str().unwrap().parse::<f64>().unwrap()
        }
        None => 0.0,
    };
    let termination = int(spec, "terminationGracePeriodSeconds") as f64;
    assert!(
        termination > pre_stop + grace,
        "{what}: terminationGracePeriodSeconds {termination} <= preStop {pre_stop} + FWAV_SHUTDOWN_GRACE_S {grace}"
    );

    // Security: non-root as the image's user, read-only root, no privileges.
    let psc = &spec["securityContext"];
    let csc = &c["securityContext"];
    let either = |k: &str| {
        if csc[k].is_null() {
            psc[k].clone()
        } else {
            csc[k].clone()
        }
    };
    assert_eq!(either("runAsNonRoot").as_bool(), Some(true), "{what}");
    assert_eq!(either("runAsUser").as_i64(), Some(uid), "{what}: uid");
    assert_eq!(either("runAsGroup").as_i64(), Some(gid), "{what}: gid");
    assert_eq!(csc["readOnlyRootFilesystem"].as_bool(), Some(true));
    assert_eq!(csc["allowPrivilegeEscalation"].as_bool(), Some(false));
    assert_eq!(s(csc, "capabilities.drop.0"), "ALL");
    assert_eq!(spec["enableServiceLinks"].as_bool(), Some(false));
    assert_eq!(spec["automountServiceAccountToken"].as_bool(), Some(false));

    // Resources.
    for k in [
        "requests.cpu",
        "requests.memory",
        "limits.cpu",
        "limits.memory",
    ] {
        assert!(!at(c, &format!("resources.{k}")).is_null(), "{what}: {k}");
    }

    // Volumes that are mounted exist, and FWAV_VEHICLE names a mounted key.
    let volumes: BTreeMap<&str, &Value> = spec["volumes"]
        .as_sequence()
        .map(|v| v.iter().map(|v| (s(v, "name"), v)).collect())
        .unwrap_or_default();
    let mut mounts = BTreeMap::new();
    for m in c["volumeMounts"].as_sequence().into_iter().flatten() {
        let v = volumes
            .get(s(m, "name"))
            .unwrap_or_else(|| panic!("{what}: mount of unknown volume"));
        mounts.insert(s(m, "mountPath").to_owned(), *v);
    }
    // TLS and tokens: files of Secret volumes mounted read-only, or the
    // server told it may run without them.
    let secured = ["FWAV_TLS_CERT", "FWAV_TLS_KEY", "FWAV_TOKENS_FILE"]
        .iter()
        .all(|k| env.contains_key(*k));
    assert!(
        secured || env_s("FWAV_INSECURE") == "1",
        "{what}: neither TLS + tokens nor FWAV_INSECURE"
    );
    for k in [
        "FWAV_TLS_CERT",
        "FWAV_TLS_KEY",
        "FWAV_TLS_CLIENT_CA",
        "FWAV_TOKENS_FILE",
    ] {
        let Some(Some(path)) = env.get(k) else {
            continue;
        };
        let (dir, file) = path.rsplit_once('/').unwrap();
        let vol = mounts
            .get(dir)
            .unwrap_or_else(|| panic!("{what}: {k} {path} not in a mount"));
        assert!(
            !at(vol, "secret.secretName").is_null(),
            "{what}: {k} is not from a Secret"
        );
        let items = vol["secret"]["items"].as_sequence().unwrap();
        assert!(
            items.iter().any(|i| s(i, "path") == file),
            "{what}: Secret volume of {k} has no {file}"
        );
        if k == "FWAV_TLS_CERT" || k == "FWAV_TLS_KEY" {
            // A kubernetes.io/tls Secret's keys.
            assert!(items.iter().any(|i| s(i, "key") == file), "{what}: {k}");
            assert!(["tls.crt", "tls.key"].contains(&file));
        }
        let m = c["volumeMounts"]
            .as_sequence()
            .unwrap()
            .iter()
            .find(|m| s(m, "mountPath") == dir)
            .unwrap();
        assert_eq!(m["readOnly"].as_bool(), Some(true), "{what}: {k} mount");
    }
    if let Some(Some(path)) = env.get("FWAV_VEHICLE") {
        let (dir, file) = path.rsplit_once('/').unwrap();
        let vol = mounts
            .get(dir)
            .unwrap_or_else(|| panic!("{what}: FWAV_VEHICLE {path} not in a mount"));
        let cm_name = s(vol, "configMap.name");
        let cm = of(docs, "ConfigMap")
            .find(|d| name(d) == cm_name)
            .unwrap_or_else(|| panic!("{what}: ConfigMap {cm_name} missing"));
        let text = cm["data"][file]
            .as_str()
            .unwrap_or_else(|| panic!("{what}: ConfigMap {cm_name} has no {file}"));
        let params: fwav::vehicle::VehicleParams =
            toml::from_str(text).unwrap_or_else(|e| panic!("{what}: vehicle TOML: {e}"));
        params.validate().unwrap();
        assert!(
            at(pod, "metadata.annotations.checksum/vehicle").is_string(),
            "{what}: pods must roll when the vehicle ConfigMap changes"
        );
    }

    // Service account.
    let sa = s(spec, "serviceAccountName");
    assert!(
        sa == "default" || of(docs, "ServiceAccount").any(|d| name(d) == sa),
        "{what}: service account {sa}"
    );

    // Services: select the pods, name the port grpc, speak grpc.
    let mut headless = 0;
    let mut cluster = 0;
    for svc in of(docs, "Service") {
        assert_eq!(s(svc, "spec.type"), "ClusterIP", "{what}");
        assert!(selects(&svc["spec"]["selector"], pod_labels), "{what}");
        let p = &svc["spec"]["ports"][0];
        assert_eq!(s(p, "name"), "grpc");
        assert_eq!(s(p, "appProtocol"), "grpc");
        assert_eq!(s(p, "protocol"), "TCP");
        let target = &p["targetPort"];
        assert!(
            target.as_str() == Some("grpc") || target.as_i64() == Some(i64::from(expose)),
            "{what}: targetPort {target:?}"
        );
        if at(svc, "spec.clusterIP").as_str() == Some("None") {
            headless += 1;
        } else {
            cluster += 1;
        }
    }
    assert_eq!(cluster, 1, "{what}: one ClusterIP service");
    assert!(headless <= 1);

    // PodDisruptionBudget.
    let pdbs: Vec<&Value> = of(docs, "PodDisruptionBudget").collect();
    assert_eq!(pdbs.len(), 1, "{what}: a PodDisruptionBudget");
    assert!(selects(
        at(pdbs[0], "spec.selector.matchLabels"),
        pod_labels
    ));
    assert!(
        !at(pdbs[0], "spec.maxUnavailable").is_null()
            || !at(pdbs[0], "spec.minAvailable").is_null()
    );

    // HPA: targets the Deployment, which then leaves replicas to it.
    let hpas: Vec<&Value> = of(docs, "HorizontalPodAutoscaler").collect();
    match hpas.as_slice() {
        [] => assert!(int(dep, "spec.replicas") >= 2, "{what}: >= 2 replicas"),
        [hpa] => {
            assert_eq!(s(hpa, "spec.scaleTargetRef.kind"), "Deployment");
            assert_eq!(s(hpa, "spec.scaleTargetRef.name"), name(dep));
            assert!(
                at(dep, "spec.replicas").is_null(),
                "{what}: HPA owns replicas"
            );
            let (lo, hi) = (int(hpa, "spec.minReplicas"), int(hpa, "spec.maxReplicas"));
            assert!(2 <= lo && lo <= hi, "{what}: replicas {lo}..{hi}");
            assert_eq!(s(hpa, "spec.metrics.0.resource.name"), "cpu");
        }
        _ => panic!("{what}: several HPAs"),
    }
    kinds
}

fn rendered(file: &str) -> Vec<Value> {
    yaml_docs(&root().join("deploy/helm/rendered").join(file))
}

fn plain_manifests() -> Vec<Value> {
    let kustomization = &yaml_docs(&root().join("deploy/k8s/kustomization.yaml"))[0];
    let mut docs = Vec::new();
    for r in kustomization["resources"].as_sequence().unwrap() {
        docs.extend(yaml_docs(
            &root().join("deploy/k8s").join(r.as_str().unwrap()),
        ));
    }
    docs
}

#[test]
fn plain_manifests_are_structurally_sound() {
    let kinds = check_manifests("deploy/k8s", &plain_manifests());
    let expected: BTreeSet<String> = [
        "Deployment",
        "Service",
        "ServiceAccount",
        "PodDisruptionBudget",
    ]
    .map(String::from)
    .into();
    assert_eq!(kinds, expected);
}

#[test]
fn rendered_chart_defaults_and_all_features_are_structurally_sound() {
    let kinds = check_manifests("helm defaults", &rendered("default.yaml"));
    assert!(!kinds.contains("HorizontalPodAutoscaler") && !kinds.contains("ConfigMap"));
    let kinds = check_manifests("helm all features", &rendered("all-features.yaml"));
    assert!(kinds.contains("HorizontalPodAutoscaler") && kinds.contains("ConfigMap"));
    // The defaults serve TLS with tokens; all features adds mutual TLS.
    for (file, names) in [
        ("default.yaml", &["FWAV_TLS_CERT", "FWAV_TOKENS_FILE"][..]),
        (
            "all-features.yaml",
            &["FWAV_TLS_CERT", "FWAV_TOKENS_FILE", "FWAV_TLS_CLIENT_CA"][..],
        ),
    ] {
        let text = read(&format!("deploy/helm/rendered/{file}"));
        for n in names {
            assert!(text.contains(&format!("name: {n}")), "{file}: {n}");
        }
        assert!(!text.contains("FWAV_INSECURE"), "{file}: insecure");
    }
}

/// Drops Helm's bookkeeping labels, so a render compares with plain manifests.
fn without_helm_labels(v: &Value) -> Value {
    match v {
        Value::Mapping(m) => {
            let mut out = serde_yaml_ng::Mapping::new();
            for (k, val) in m {
                if matches!(
                    k.as_str(),
                    Some("helm.sh/chart") | Some("app.kubernetes.io/managed-by")
                ) {
                    continue;
                }
                out.insert(k.clone(), without_helm_labels(val));
            }
            Value::Mapping(out)
        }
        Value::Sequence(s) => Value::Sequence(s.iter().map(without_helm_labels).collect()),
        other => other.clone(),
    }
}

fn by_kind_and_name(docs: &[Value]) -> BTreeMap<(String, String), Value> {
    docs.iter()
        .map(|d| {
            (
                (kind(d).to_owned(), name(d).to_owned()),
                without_helm_labels(d),
            )
        })
        .collect()
}

#[test]
fn plain_manifests_equal_the_chart_defaults() {
    let chart = by_kind_and_name(&rendered("default.yaml"));
    let plain = by_kind_and_name(&plain_manifests());
    assert_eq!(
        chart.keys().collect::<Vec<_>>(),
        plain.keys().collect::<Vec<_>>()
    );
    for (key, doc) in &chart {
        assert_eq!(
            &plain[key], doc,
            "deploy/k8s differs from `helm template` defaults for {key:?}"
        );
    }
    // The rendered labels carry Helm's bookkeeping; the plain ones do not.
    let dep = &rendered("default.yaml")
        .into_iter()
        .find(|d| kind(d) == "Deployment")
        .unwrap();
    assert_eq!(
        dep["metadata"]["labels"]["app.kubernetes.io/managed-by"].as_str(),
        Some("Helm")
    );
}

#[test]
fn chart_metadata_and_values_are_consistent() {
    let chart = &yaml_docs(&root().join("deploy/helm/fwav/Chart.yaml"))[0];
    assert_eq!(s(chart, "apiVersion"), "v2");
    assert_eq!(s(chart, "name"), "fwav");
    assert_eq!(s(chart, "appVersion"), crate_version(), "appVersion");
    let values = &yaml_docs(&root().join("deploy/helm/fwav/values.yaml"))[0];
    let df = Dockerfile::load();
    let expose: i64 = df.stage("runtime").one("EXPOSE").args.parse().unwrap();
    assert_eq!(int(values, "containerPort"), expose);
    assert_eq!(int(values, "service.port"), expose);
    assert_eq!(s(values, "service.type"), "ClusterIP");
    assert!(
        int(values, "terminationGracePeriodSeconds")
            > int(values, "preStopSleepSeconds") + int(values, "server.shutdownGraceSeconds")
    );
    // Every FWAV_* name a template or values file mentions is read by fwav.
    let documented = documented_env();
    let mut texts = vec![
        read("deploy/helm/fwav/values.yaml"),
        read("deploy/helm/fwav/ci/all-features-values.yaml"),
        read("deploy/compose.yaml"),
        read("deploy/README.md"),
    ];
    for e in std::fs::read_dir(root().join("deploy/helm/fwav/templates")).unwrap() {
        texts.push(std::fs::read_to_string(e.unwrap().path()).unwrap());
    }
    for e in std::fs::read_dir(root().join("deploy/k8s")).unwrap() {
        texts.push(std::fs::read_to_string(e.unwrap().path()).unwrap());
    }
    let mut mentioned = BTreeSet::new();
    for t in &texts {
        for (i, _) in t.match_indices("FWAV_") {
            let name: String = t[i..]
                .chars()
                .take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || *c == '_')
                .collect();
            if name.len() > "FWAV_".len() {
                mentioned.insert(name);
            }
        }
    }
    // Build- and CI-side names, not server settings: the compose image
    // override, the Docker build args, the .ci/deploy switch.
    let build_side = [
        "FWAV_IMAGE",
        "FWAV_BUILD",
        "FWAV_BINARY",
        "FWAV_CONTAINER_IMAGE",
        "FWAV_PODMAN",
        "FWAV_GIT_COMMIT",
        "FWAV_VERSION",
        "FWAV_CI_SKIP_HELM",
    ];
    for n in &mentioned {
        if build_side.contains(&n.as_str()) {
            continue;
        }
        assert!(
            documented.contains(n),
            "{n} is mentioned but fwav does not read it"
        );
    }
    assert!(mentioned.contains("FWAV_VEHICLE") && mentioned.contains("FWAV_MAX_SESSIONS"));
    // The example vehicle file is a complete, valid parameter set.
    let params: fwav::vehicle::VehicleParams = toml::from_str(&chart_vehicle_toml()).unwrap();
    params.validate().unwrap();
}

#[test]
fn dockerfile_parser_understands_continuations_and_forms() {
    // The parser the checks above rely on, on a known input.
    let df = Dockerfile::parse(
        "# c\nARG V=1.2\nFROM img:${V} AS a\nRUN one \\\n  # inner comment\n  two\n\
         ENV A=1 B=\"x y\"\nFROM b\nCMD [\"x\", \"y\"]\n",
    );
    assert_eq!(df.stages.len(), 2);
    assert_eq!(df.stages[0].image, "img:1.2");
    assert_eq!(df.stages[0].one("RUN").args, "one two");
    let env = df.stages[0].env();
    assert_eq!(env["B"], "x y");
    assert_eq!(df.stages[1].name, None);
    assert_eq!(df.stages[1].one("CMD").exec_form().unwrap(), vec!["x", "y"]);
    assert!((duration_s("1m30s") - 90.0).abs() < 1e-9);
    assert_eq!(port_of("http://127.0.0.1:50051"), 50051);
    assert_eq!(
        env_names_in_help("  --x <X>  [env: FWAV_X=] [default: 1]"),
        ["FWAV_X".to_owned()].into()
    );
}
