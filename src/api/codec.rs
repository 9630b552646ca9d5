//! The gRPC codec of every fwav service: tonic-prost's [`ProstCodec`],
//! except that a request body that does not decode is answered
//! `INVALID_ARGUMENT` with a short message naming the message type
//! (`request body is not a valid PlanRequest`), not `INTERNAL` with the
//! decoder's internals. Selected for the generated code in `build.rs`
//! (`codec_path`).
//!
//! No OK answer ever carries a non-finite number: [`Finite`] wraps the
//! computing services and [`require_finite`] walks each encoded answer
//! with the fwav.v1 descriptors ([`non_finite`]); an answer with a NaN or
//! infinite `double` or `float` is refused with `INVALID_ARGUMENT` naming
//! where it is (e.g. `samples[3].attitude.w`): only input that overflows
//! double precision gets there.
//!
//! WatchSessions has a codec of its own, [`WatchCodec`]: its frames are
//! messages or messages encoded already (a snapshot encoded once for every
//! watcher of a tick, `crate::api::fleet`).
//!
//! Principal types: [`WireCodec`], [`WireDecoder`], [`WatchCodec`] and
//! [`Finite`].

use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::OnceLock;

use prost::Message;
use prost::bytes::BufMut;
use tonic::Status;
use tonic::codec::{BufferSettings, Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic_prost::{ProstCodec, ProstEncoder};

use super::fleet::WatchFrame;
use super::pb;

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

/// The codec of WatchSessions as [`crate::api::fleet::FleetServer`] serves
/// it: [`WireDecoder`] for the request, [`WatchEncoder`] for the frames.
#[derive(Debug, Clone, Copy, Default)]
pub struct WatchCodec;

impl Codec for WatchCodec {
    type Encode = WatchFrame;
    type Decode = pb::WatchSessionsRequest;
    type Encoder = WatchEncoder;
    type Decoder = WireDecoder<pb::WatchSessionsRequest>;

    fn encoder(&mut self) -> Self::Encoder {
        WatchEncoder
    }

    fn decoder(&mut self) -> Self::Decoder {
        WireDecoder(PhantomData)
    }
}

/// Encodes a [`WatchFrame`]: a message as prost does, an encoded one by
/// copying its bytes.
#[derive(Debug, Clone, Copy, Default)]
pub struct WatchEncoder;

impl Encoder for WatchEncoder {
    type Item = WatchFrame;
    type Error = Status;

    fn encode(&mut self, item: WatchFrame, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        encode_frame(item, dst)
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}

/// [`WatchEncoder`]'s work, on any buffer.
fn encode_frame(item: WatchFrame, dst: &mut impl BufMut) -> Result<(), Status> {
    match item {
        WatchFrame::Message(m) => m
            .encode(dst)
            .map_err(|e| Status::internal(format!("WatchSessionsResponse: {e}"))),
        WatchFrame::Encoded(b) => {
            if dst.remaining_mut() < b.len() {
                return Err(Status::internal("WatchSessionsResponse: buffer too small"));
            }
            dst.put_slice(&b);
            Ok(())
        }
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

/// `INVALID_ARGUMENT` when `answer` carries a non-finite `double` or
/// `float` (naming where, [`non_finite`]): only input that overflows
/// double precision gets there. `name` is the message's full name
/// (`.fwav.v1.EvaluateFlatnessResponse`).
pub fn require_finite<M: Message>(name: &str, answer: &M) -> Result<(), Status> {
    match non_finite(name, &answer.encode_to_vec()) {
        None => Ok(()),
        Some(at) => Err(super::status::non_finite_answer(&at)),
    }
}

/// A unary service whose OK answers are checked by [`require_finite`]
/// before they are sent (tonic turns an encoder error into `INTERNAL`, so
/// the check cannot live in the codec). Wraps the four computing services
/// in `crate::server::router`.
#[derive(Debug, Clone)]
pub struct Finite<T>(pub T);

macro_rules! finite_service {
    ($module:ident, $svc:ident, $method:ident, $req:ident, $resp:ident
     $(, stream $smethod:ident, $stype:ident, $sreq:ident, $sresp:ident)?) => {
        #[tonic::async_trait]
        impl<T: super::pb::$module::$svc> super::pb::$module::$svc for Finite<T> {
            async fn $method(
                &self,
                request: tonic::Request<super::pb::$req>,
            ) -> Result<tonic::Response<super::pb::$resp>, Status> {
                let answer = self.0.$method(request).await?;
                require_finite(concat!(".fwav.v1.", stringify!($resp)), answer.get_ref())?;
                Ok(answer)
            }
            $(
            type $stype = futures::stream::BoxStream<
                'static,
                Result<super::pb::$sresp, Status>,
            >;

            async fn $smethod(
                &self,
                request: tonic::Request<super::pb::$sreq>,
            ) -> Result<tonic::Response<Self::$stype>, Status> {
                use futures::StreamExt;
                let answer = self.0.$smethod(request).await?;
                let (meta, stream, ext) = answer.into_parts();
                // Each streamed message is checked like a unary answer.
                let checked = stream.map(|m| {
                    let m = m?;
                    require_finite(concat!(".fwav.v1.", stringify!($sresp)), &m)?;
                    Ok(m)
                });
                Ok(tonic::Response::from_parts(meta, checked.boxed(), ext))
            }
            )?
        }
    };
}

finite_service!(
    planning_service_server,
    PlanningService,
    plan_trajectory,
    PlanTrajectoryRequest,
    PlanTrajectoryResponse
);
finite_service!(
    flatness_service_server,
    FlatnessService,
    evaluate_flatness,
    EvaluateFlatnessRequest,
    EvaluateFlatnessResponse,
    stream stream_flatness,
    StreamFlatnessStream,
    StreamFlatnessRequest,
    StreamFlatnessResponse
);
finite_service!(
    simulation_service_server,
    SimulationService,
    simulate_flight,
    SimulateFlightRequest,
    SimulateFlightResponse,
    stream stream_simulation,
    StreamSimulationStream,
    StreamSimulationRequest,
    StreamSimulationResponse
);
finite_service!(
    evaluation_service_server,
    EvaluationService,
    evaluate_tracking,
    EvaluateTrackingRequest,
    EvaluateTrackingResponse
);
/// The path (e.g. `samples[3].attitude.w`) of the first non-finite
/// `double` or `float` in `bytes`, an encoded message of the fully
/// qualified type `message` (e.g. `.fwav.v1.EvaluateFlatnessResponse`),
/// read with the fwav.v1 descriptors; `None` when every number is finite
/// (or the type is unknown).
pub fn non_finite(message: &str, bytes: &[u8]) -> Option<String> {
    let mut path = Vec::new();
    walk(descriptors(), message, bytes, &mut path).err()
}

/// What the walker needs of one field.
#[derive(Debug, Clone)]
enum Kind {
    Double,
    Float,
    Message(String),
    Other,
}

/// Per message type: field number -> (name, repeated, kind).
type Types = HashMap<String, HashMap<u64, (String, bool, Kind)>>;

/// The minimal descriptor messages (the fields the walker reads).
mod desc {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Set {
        #[prost(message, repeated, tag = "1")]
        pub file: Vec<File>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct File {
        #[prost(string, tag = "2")]
        pub package: String,
        #[prost(message, repeated, tag = "4")]
        pub message_type: Vec<Msg>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Msg {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, repeated, tag = "2")]
        pub field: Vec<Field>,
        #[prost(message, repeated, tag = "3")]
        pub nested_type: Vec<Msg>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Field {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(int32, tag = "3")]
        pub number: i32,
        #[prost(int32, tag = "4")]
        pub label: i32,
        #[prost(int32, tag = "5")]
        pub r#type: i32,
        #[prost(string, tag = "6")]
        pub type_name: String,
    }
}

fn descriptors() -> &'static Types {
    static TYPES: OnceLock<Types> = OnceLock::new();
    TYPES.get_or_init(|| {
        let mut types = Types::new();
        fn add(types: &mut Types, scope: &str, m: &desc::Msg) {
            let full = format!("{scope}.{}", m.name);
            let fields = m
                .field
                .iter()
                .map(|f| {
                    let kind = match f.r#type {
                        1 => Kind::Double,
                        2 => Kind::Float,
                        11 => Kind::Message(f.type_name.clone()),
                        _ => Kind::Other,
                    };
                    // label 3: LABEL_REPEATED
                    (
                        u64::try_from(f.number).unwrap_or(0),
                        (f.name.clone(), f.label == 3, kind),
                    )
                })
                .collect();
            types.insert(full.clone(), fields);
            for n in &m.nested_type {
                add(types, &full, n);
            }
        }
        if let Ok(set) = desc::Set::decode(super::pb::FILE_DESCRIPTOR_SET) {
            for f in &set.file {
                for m in &f.message_type {
                    add(&mut types, &format!(".{}", f.package), m);
                }
            }
        }
        types
    })
}

fn varint(b: &[u8], i: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *b.get(*i)?;
        *i += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte < 0x80 {
            return Some(v);
        }
    }
    None
}

/// Walks one encoded message; `Err(path)` at the first non-finite number.
/// Malformed bytes (not ours) end the walk quietly.
fn walk(types: &Types, message: &str, b: &[u8], path: &mut Vec<String>) -> Result<(), String> {
    let Some(fields) = types.get(message) else {
        return Ok(());
    };
    let mut counts: HashMap<u64, usize> = HashMap::new();
    let mut i = 0;
    let at = |path: &[String], name: &str, k: Option<usize>| {
        let mut p = path.join(".");
        if !p.is_empty() {
            p.push('.');
        }
        p.push_str(name);
        if let Some(k) = k {
            p.push_str(&format!("[{k}]"));
        }
        p
    };
    while i < b.len() {
        let Some(key) = varint(b, &mut i) else {
            return Ok(());
        };
        let (number, wire) = (key >> 3, key & 7);
        let field = fields.get(&number);
        let k = {
            let c = counts.entry(number).or_insert(0);
            *c += 1;
            *c - 1
        };
        match wire {
            0 => {
                if varint(b, &mut i).is_none() {
                    return Ok(());
                }
            }
            1 => {
                let Some(w) = b.get(i..i + 8) else {
                    return Ok(());
                };
                i += 8;
                if let Some((name, rep, Kind::Double)) = field {
                    let v = f64::from_le_bytes(w.try_into().unwrap_or([0; 8]));
                    if !v.is_finite() {
                        return Err(at(path, name, rep.then_some(k)));
                    }
                }
            }
            5 => {
                let Some(w) = b.get(i..i + 4) else {
                    return Ok(());
                };
                i += 4;
                if let Some((name, rep, Kind::Float)) = field {
                    let v = f32::from_le_bytes(w.try_into().unwrap_or([0; 4]));
                    if !v.is_finite() {
                        return Err(at(path, name, rep.then_some(k)));
                    }
                }
            }
            2 => {
                let Some(len) = varint(b, &mut i).and_then(|l| usize::try_from(l).ok()) else {
                    return Ok(());
                };
                let Some(sub) = b.get(i..i.saturating_add(len)) else {
                    return Ok(());
                };
                i += len;
                match field {
                    Some((name, rep, Kind::Message(t))) => {
                        path.push(at(&[], name, rep.then_some(k)));
                        let r = walk(types, t, sub, path);
                        path.pop();
                        r?;
                    }
                    Some((name, _, Kind::Double)) => {
                        for (j, w) in sub.chunks_exact(8).enumerate() {
                            let v = f64::from_le_bytes(w.try_into().unwrap_or([0; 8]));
                            if !v.is_finite() {
                                return Err(at(path, name, Some(j)));
                            }
                        }
                    }
                    Some((name, _, Kind::Float)) => {
                        for (j, w) in sub.chunks_exact(4).enumerate() {
                            let v = f32::from_le_bytes(w.try_into().unwrap_or([0; 4]));
                            if !v.is_finite() {
                                return Err(at(path, name, Some(j)));
                            }
                        }
                    }
                    _ => {}
                }
            }
            _ => return Ok(()),
        }
    }
    Ok(())
}

/// The short name of a generated message type (`PlanRequest`).
fn message_name<U>() -> &'static str {
    let full = std::any::type_name::<U>();
    full.rsplit("::").next().unwrap_or(full)
}

/// `INVALID_ARGUMENT` for a body that is not a valid `message`
/// (`UNDECODABLE_MESSAGE`, [`super::status::undecodable`]).
pub fn undecodable(message: &str) -> Status {
    super::status::undecodable(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::pb;

    #[test]
    fn a_watch_frame_encoded_already_goes_out_as_its_message_would() {
        use pb::watch_sessions_response::Message as M;
        let m = pb::WatchSessionsResponse {
            message: Some(M::Snapshot(pb::ListSessionsResponse {
                sessions: vec![pb::SessionRecord {
                    session_id: "s1".into(),
                    commands_sent: 7,
                    ..Default::default()
                }],
                server_unix_time_s: 12.5,
            })),
        };
        let mut direct = Vec::new();
        encode_frame(WatchFrame::Message(Box::new(m.clone())), &mut direct).unwrap();
        assert_eq!(direct, m.encode_to_vec());
        let mut copied = b"prefix".to_vec();
        encode_frame(WatchFrame::Encoded(m.encode_to_vec().into()), &mut copied).unwrap();
        assert_eq!(&copied[..6], b"prefix");
        assert_eq!(copied[6..], direct[..]);
        let back = WatchFrame::Encoded(direct.into()).into_message().unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn non_finite_numbers_in_answers_are_found_with_their_path() {
        let mut r = pb::EvaluateFlatnessResponse::default();
        assert_eq!(
            non_finite(".fwav.v1.EvaluateFlatnessResponse", &r.encode_to_vec()),
            None
        );
        let sample = |w: f64| pb::FlatnessSample {
            time_s: 0.5,
            position_m: Some(pb::Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            }),
            attitude: Some(pb::Quaternion {
                w,
                x: 0.0,
                y: 0.0,
                z: 0.0,
            }),
            ..Default::default()
        };
        r.samples = vec![sample(1.0), sample(1.0), sample(f64::NAN)];
        assert_eq!(
            non_finite(".fwav.v1.EvaluateFlatnessResponse", &r.encode_to_vec()).as_deref(),
            Some("samples[2].attitude.w")
        );
        r.samples[2] = sample(1.0);
        r.samples[0].time_s = f64::INFINITY;
        assert_eq!(
            non_finite(".fwav.v1.EvaluateFlatnessResponse", &r.encode_to_vec()).as_deref(),
            Some("samples[0].time_s")
        );
    }

    #[test]
    fn names_are_short() {
        assert_eq!(
            message_name::<pb::PlanTrajectoryRequest>(),
            "PlanTrajectoryRequest"
        );
        let s = undecodable(message_name::<pb::TrackControlRequest>());
        assert_eq!(s.code(), tonic::Code::InvalidArgument);
        assert_eq!(
            s.message(),
            "request body is not a valid TrackControlRequest"
        );
    }
}
