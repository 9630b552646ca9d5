//! The gRPC codec of every fwav service: tonic-prost's [`ProstCodec`],
//! except that a request body that does not decode is answered
//! `INVALID_ARGUMENT` with a short message naming the message type
//! (`request body is not a valid PlanRequest`), not `INTERNAL` with the
//! decoder's internals. Selected for the generated code in `build.rs`
//! (`codec_path`).
//!
//! Principal types: [`WireCodec`] and [`WireDecoder`].

use std::marker::PhantomData;

use prost::Message;
use tonic::Status;
use tonic::codec::{BufferSettings, Codec, DecodeBuf, Decoder};
use tonic_prost::{ProstCodec, ProstEncoder};

/// [`ProstCodec`] with [`WireDecoder`] as its decoder.
#[derive(Debug, Clone, Copy)]
pub struct WireCodec<T, U>(PhantomData<(T, U)>);

impl<T, U> Default for WireCodec<T, U> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<T, U> Codec for WireCodec<T, U>
where
    T: Message + Send + 'static,
    U: Message + Default + Send + 'static,
{
    type Encode = T;
    type Decode = U;
    type Encoder = ProstEncoder<T>;
    type Decoder = WireDecoder<U>;

    fn encoder(&mut self) -> Self::Encoder {
        ProstCodec::<T, U>::default().encoder()
    }

    fn decoder(&mut self) -> Self::Decoder {
        WireDecoder(PhantomData)
    }
}

/// Decodes `U`; a body that is not a valid `U` is `INVALID_ARGUMENT`
/// ([`undecodable`]).
#[derive(Debug, Clone, Copy)]
pub struct WireDecoder<U>(PhantomData<U>);

impl<U: Message + Default> Decoder for WireDecoder<U> {
    type Item = U;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<U>, Status> {
        U::decode(buf)
            .map(Some)
            .map_err(|_| undecodable(message_name::<U>()))
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}

/// The short name of a generated message type (`PlanRequest`).
fn message_name<U>() -> &'static str {
    let full = std::any::type_name::<U>();
    full.rsplit("::").next().unwrap_or(full)
}

/// `INVALID_ARGUMENT` for a body that is not a valid `message`.
pub fn undecodable(message: &str) -> Status {
    Status::invalid_argument(format!("request body is not a valid {message}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::pb;

    #[test]
    fn names_are_short() {
        assert_eq!(message_name::<pb::PlanRequest>(), "PlanRequest");
        let s = undecodable(message_name::<pb::TrackControlRequest>());
        assert_eq!(s.code(), tonic::Code::InvalidArgument);
        assert_eq!(
            s.message(),
            "request body is not a valid TrackControlRequest"
        );
    }
}
