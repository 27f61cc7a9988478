//! The DDS side of recording and playing: readers and writers of serialized messages (raw CDR,
//! never decoded), ROS <-> DDS names, QoS from discovery and for playback.

use std::time::Duration;

use ros2_client::qos::{Durability, History, Liveliness, QosProfile, Reliability, WhenFull};
use rustdds::bytes::Bytes;
use rustdds::no_key;
use rustdds::RepresentationIdentifier;

use crate::metadata::{self, PlaybackQos};

/// One serialized message: the 4-byte encapsulation header (representation id and options)
/// followed by the CDR payload, as rosbag2 stores it.
#[derive(Debug, Clone)]
pub struct RawCdr(pub Bytes);

/// Reads and writes [`RawCdr`]: keeps the payload as it came, adds or strips the header.
pub struct RawAdapter;

#[derive(Debug, thiserror::Error)]
pub enum RawError {
    #[error("serialized message of {0} bytes is shorter than its 4-byte header")]
    Short(usize),
}

// Payloads this recorder keeps (XCDR1 and XCDR2, both byte orders; ROS 2 uses CDR_LE).
const ENCODINGS: &[RepresentationIdentifier] = &[
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
    RepresentationIdentifier::CDR2_LE,
    RepresentationIdentifier::CDR2_BE,
    RepresentationIdentifier::D_CDR_LE,
    RepresentationIdentifier::D_CDR_BE,
    RepresentationIdentifier::PL_CDR_LE,
    RepresentationIdentifier::PL_CDR_BE,
];

impl no_key::DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = RawError;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        ENCODINGS
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> no_key::Decode<'de, RawCdr> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, RawError> {
        // RustDDS hands over the payload without its header; the options bytes are not passed
        // on (RTPS 2.3 says receivers ignore them), so they are stored as zero.
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(Bytes::from(v)))
    }
}

impl no_key::DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl no_key::SerializerAdapter<RawCdr> for RawAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<Bytes, RawError> {
        if value.0.len() < 4 {
            return Err(RawError::Short(value.0.len()));
        }
        Ok(value.0.slice(4..))
    }
}

/// Whether a stored message can go out through [`RawAdapter`] (little-endian CDR, what the
/// writer announces).
pub fn playable(data: &[u8]) -> bool {
    data.len() >= 4 && data[0] == 0 && data[1] == 1
}

/// ROS topic `/x` is DDS topic `rt/x`.
pub fn dds_topic(ros: &str) -> String {
    format!("rt{ros}")
}

/// DDS topic `rt/x` is ROS topic `/x`; other DDS topics (services, discovery) are not topics.
pub fn ros_topic(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|t| format!("/{t}"))
}

/// `typehash=RIHS01_...;` from an endpoint's USER_DATA (what rmw_fastrtps announces).
pub fn type_hash_from_user_data(user_data: &[u8]) -> Option<String> {
    let text = std::str::from_utf8(user_data).ok()?;
    text.split(';')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| k.trim() == "typehash")
        .map(|(_, v)| v.trim().trim_end_matches('\0').to_string())
        .filter(|v| v.starts_with("RIHS01_"))
}

/// What the recorder offers to record a topic with, from its publishers' QoS (rosbag2's rule:
/// reliable if every publisher is, transient local if every one is). Keeps a deep queue so
/// that bursts are not dropped before the writer thread takes them.
pub fn recording_qos(offered: &[metadata::QosProfile]) -> QosProfile {
    let reliable = !offered.is_empty()
        && offered
            .iter()
            .all(|p| matches!(p.reliability, metadata::Reliability::Reliable));
    let transient_local = !offered.is_empty()
        && offered
            .iter()
            .all(|p| matches!(p.durability, metadata::Durability::TransientLocal));
    QosProfile {
        reliability: if reliable {
            Reliability::Reliable {
                when_full: WhenFull::DEFAULT,
            }
        } else {
            Reliability::BestEffort
        },
        durability: if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth: 64 },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    }
}

/// The writer QoS a player offers for a topic (sensor data stays best effort).
pub fn playback_qos(q: &PlaybackQos) -> QosProfile {
    QosProfile {
        reliability: if q.reliable {
            Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(500)),
            }
        } else {
            Reliability::BestEffort
        },
        durability: if q.transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth: q.depth },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    }
}

/// A discovered writer's QoS in the form rosbag2 stores.
pub fn offered_profile(w: &rustdds::discovery::DiscoveredWriterData) -> metadata::QosProfile {
    let d = &w.publication_topic_data;
    // Absent from discovery means the DDS default: reliable and volatile for writers.
    let reliability = match d.reliability {
        Some(rustdds::policy::Reliability::BestEffort) => metadata::Reliability::BestEffort,
        _ => metadata::Reliability::Reliable,
    };
    let durability = match d.durability {
        Some(rustdds::policy::Durability::TransientLocal)
        | Some(rustdds::policy::Durability::Transient)
        | Some(rustdds::policy::Durability::Persistent) => metadata::Durability::TransientLocal,
        _ => metadata::Durability::Volatile,
    };
    metadata::QosProfile::offered(reliability, durability)
}

/// Nanoseconds since the Unix epoch of a DDS timestamp.
pub fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xffff_ffff;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

/// Now, in nanoseconds since the Unix epoch (the recorder's log time).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::no_key::{DeserializerAdapter, SerializerAdapter};

    #[test]
    fn raw_messages_keep_their_bytes_both_ways() {
        let payload = [5u8, 0, 0, 0, b'h', b'i', b'!', b'!', 0];
        let got = RawAdapter::from_bytes(&payload, RepresentationIdentifier::CDR_LE).unwrap();
        assert_eq!(&got.0[..4], &[0, 1, 0, 0]);
        assert_eq!(&got.0[4..], &payload);
        let back = RawAdapter::to_bytes(&got).unwrap();
        assert_eq!(&back[..], &payload);
        assert!(RawAdapter::to_bytes(&RawCdr(Bytes::from_static(&[0, 1]))).is_err());
        assert!(playable(&got.0));
        assert!(!playable(&[0, 0, 0, 0, 1]));
    }

    #[test]
    fn topic_names() {
        assert_eq!(dds_topic("/camera/info"), "rt/camera/info");
        assert_eq!(ros_topic("rt/camera/info").as_deref(), Some("/camera/info"));
        assert_eq!(ros_topic("rq/add_twoRequest"), None);
    }

    #[test]
    fn type_hash_from_fast_dds_user_data() {
        let ud =
            b"typehash=RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47;";
        assert_eq!(
            type_hash_from_user_data(ud).unwrap(),
            "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"
        );
        assert_eq!(type_hash_from_user_data(b"other=1;"), None);
    }

    #[test]
    fn recording_follows_the_publishers() {
        use metadata::{Durability as D, QosProfile as P, Reliability as R};
        let q = recording_qos(&[P::offered(R::BestEffort, D::Volatile)]);
        assert_eq!(q.reliability, Reliability::BestEffort);
        let q = recording_qos(&[P::offered(R::Reliable, D::TransientLocal)]);
        assert!(matches!(q.reliability, Reliability::Reliable { .. }));
        assert_eq!(q.durability, Durability::TransientLocal);
    }

    #[test]
    fn dds_timestamps_convert_to_nanoseconds() {
        let t = rustdds::Timestamp::from_ticks((1_700_000_000u64 << 32) | (1u64 << 31));
        assert_eq!(timestamp_ns(t), 1_700_000_000_500_000_000);
    }
}
