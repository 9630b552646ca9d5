//! The wire layer: generated prost/tonic types, conversions to and from the
//! core types, error mapping, and the service implementations. No other
//! module sees prost or tonic types.

/// Generated `fwav.v1` messages, services and proto3 JSON (serde) impls.
pub mod pb {
    #![allow(missing_docs, clippy::all, clippy::pedantic)]
    tonic::include_proto!("fwav.v1");
    include!(concat!(env!("OUT_DIR"), "/fwav.v1.serde.rs"));
    /// Encoded `FileDescriptorSet` of the fwav.v1 protos (for reflection).
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("fwav_descriptor");
}
