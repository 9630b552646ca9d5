//! Wire layer placeholder.
pub mod pb {
    #![allow(missing_docs, clippy::all)]
    tonic::include_proto!("fwav.v1");
    include!(concat!(env!("OUT_DIR"), "/fwav.v1.serde.rs"));
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("fwav_descriptor");
}
