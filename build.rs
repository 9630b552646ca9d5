//! Generates the gRPC wire types from `proto/` without a system `protoc`:
//! `protox` parses the protos, `tonic-prost-build` writes messages and
//! services, and `pbjson-build` adds proto3 JSON (serde) for every message.
//! The encoded descriptor set is written to `OUT_DIR` for server reflection,
//! and the list of every RPC it declares to `OUT_DIR/fwav_rpcs.rs` (the one
//! list of RPC names: `fwav::api::RPCS`).

use std::{env, fs, path::PathBuf};

use prost::Message;

const PROTOS: &[&str] = &[
    "fwav/v1/common.proto",
    "fwav/v1/planning.proto",
    "fwav/v1/flatness.proto",
    "fwav/v1/control.proto",
    "fwav/v1/simulation.proto",
    "fwav/v1/evaluation.proto",
    "fwav/v1/fleet.proto",
    "fwav/v1/info.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    println!("cargo:rerun-if-env-changed=FWAV_GIT_COMMIT");
    for git_file in [".git/HEAD", ".git/refs/heads"] {
        if std::path::Path::new(git_file).exists() {
            println!("cargo:rerun-if-changed={git_file}");
        }
    }
    if std::env::var_os("FWAV_GIT_COMMIT").is_none() {
        let commit = std::process::Command::new("git")
            .args(["rev-parse", "--short=12", "HEAD"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok());
        if let Some(c) = commit {
            println!("cargo:rustc-env=FWAV_GIT_COMMIT={}", c.trim());
        }
    }
    let out = PathBuf::from(env::var("OUT_DIR")?);
    let fds = protox::compile(PROTOS, ["proto"])?;
    let descriptor_path = out.join("fwav_descriptor.bin");
    fs::write(&descriptor_path, fds.encode_to_vec())?;
    fs::write(out.join("fwav_rpcs.rs"), rpc_list(&fds))?;

    // Undecodable request bodies are INVALID_ARGUMENT (src/api/codec.rs).
    tonic_prost_build::configure()
        .build_server(true)
        .build_client(true)
        .codec_path("crate::api::codec::WireCodec")
        .compile_fds(fds)?;

    let descriptors = fs::read(&descriptor_path)?;
    pbjson_build::Builder::new()
        .register_descriptors(&descriptors)?
        .preserve_proto_field_names()
        .build(&[".fwav.v1"])?;
    Ok(())
}

/// `&[...]`: the fully qualified name (`fwav.v1.Service/Method`) of every
/// method of every service in the fwav protos, in the order of `PROTOS` and
/// of declaration.
fn rpc_list(fds: &prost_types::FileDescriptorSet) -> String {
    let mut names = Vec::new();
    for proto in PROTOS {
        let Some(file) = fds.file.iter().find(|f| f.name() == *proto) else {
            continue;
        };
        for service in &file.service {
            for method in &service.method {
                names.push(format!(
                    "    \"{}.{}/{}\",\n",
                    file.package(),
                    service.name(),
                    method.name()
                ));
            }
        }
    }
    format!("&[\n{}]\n", names.concat())
}
