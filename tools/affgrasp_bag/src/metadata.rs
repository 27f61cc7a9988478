//! `metadata.yaml`, the index file of a rosbag2 directory, as rosbag2 (version 9) writes it and
//! as versions 4-9 are read: topics with their types, offered QoS profiles and type hashes,
//! message counts, start time and duration, and the storage files.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The metadata version written. rosbag2 Jazzy and Kilted write 9.
pub const VERSION: u32 = 9;
/// The file name inside a bag directory.
pub const FILE_NAME: &str = "metadata.yaml";
/// `custom_data` key the recorder sets while it is writing and removes when it closes the bag
/// cleanly. A bag whose metadata still carries it was cut short (killed, power lost).
pub const RECORDING_KEY: &str = "affgrasp_bag.recording";

#[derive(Debug, Error)]
pub enum MetadataError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not rosbag2 metadata: {reason}")]
    Parse { path: String, reason: String },
    #[error("metadata version {0} is newer than the versions this tool reads (up to 9)")]
    Version(u32),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StartingTime {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    #[serde(default)]
    pub duration: Nanoseconds,
    #[serde(default)]
    pub starting_time: StartingTime,
    #[serde(default)]
    pub message_count: u64,
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    #[serde(default)]
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileInformation>,
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    #[serde(default = "cdr")]
    pub serialization_format: String,
    #[serde(default)]
    pub offered_qos_profiles: QosProfilesField,
    #[serde(default)]
    pub type_description_hash: String,
}

fn cdr() -> String {
    "cdr".into()
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: StartingTime,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// `offered_qos_profiles`: a YAML list (version 9) or a string holding YAML (versions 4-8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum QosProfilesField {
    List(Vec<QosProfile>),
    Text(String),
}

impl Default for QosProfilesField {
    fn default() -> Self {
        QosProfilesField::List(Vec::new())
    }
}

impl QosProfilesField {
    /// The profiles, parsing the older string form. A string that does not parse gives none.
    pub fn profiles(&self) -> Vec<QosProfile> {
        match self {
            QosProfilesField::List(l) => l.clone(),
            QosProfilesField::Text(t) => parse_qos_text(t).unwrap_or_default(),
        }
    }
}

/// Parses the YAML text of a QoS profile list (MCAP channel metadata, old metadata.yaml).
pub fn parse_qos_text(text: &str) -> Result<Vec<QosProfile>, String> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    serde_yaml::from_str::<Vec<QosProfile>>(text).map_err(|e| e.to_string())
}

/// The YAML text of a QoS profile list, as rosbag2 puts it in MCAP channel metadata.
pub fn qos_text(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    serde_yaml::to_string(profiles)
        .map(|s| s.trim_end().to_string())
        .unwrap_or_default()
}

/// One offered QoS profile (rmw_qos_profile_t) as rosbag2 stores it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: History,
    pub depth: u64,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline: QosTime,
    pub lifespan: QosTime,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: QosTime,
    #[serde(default)]
    pub avoid_ros_namespace_conventions: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    pub sec: i64,
    pub nsec: u64,
}

impl QosTime {
    /// RMW_DURATION_INFINITE as rosbag2 (Jazzy and later) writes it: i64::MAX nanoseconds.
    pub const INFINITE: QosTime = QosTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
    /// The older spelling of "infinite" (rosbag2 Humble): i32::MAX s, u32::MAX ns.
    pub fn is_infinite(&self) -> bool {
        *self == Self::INFINITE || (self.sec >= 2_147_483_647 && self.nsec >= 4_294_967_295)
    }
    pub fn is_default(&self) -> bool {
        self.sec == 0 && self.nsec == 0
    }
}

macro_rules! rmw_enum {
    ($name:ident { $($variant:ident = $value:literal, $text:literal;)* }) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name { $($variant,)* }
        impl $name {
            pub fn as_str(&self) -> &'static str {
                match self { $($name::$variant => $text,)* }
            }
            fn from_int(v: i64) -> Option<Self> {
                match v { $($value => Some($name::$variant),)* _ => None }
            }
            fn from_text(s: &str) -> Option<Self> {
                let lower = s.to_ascii_lowercase();
                match lower.as_str() { $($text => Some($name::$variant),)* _ => None }
            }
        }
        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }
        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                // Version 9 writes names, versions 4-8 the rmw enum values.
                match IntOrText::deserialize(d)? {
                    IntOrText::Int(v) => Self::from_int(v),
                    IntOrText::Text(t) => Self::from_text(&t),
                }
                .ok_or_else(|| serde::de::Error::custom(concat!("unknown ", stringify!($name))))
            }
        }
    };
}

#[derive(Deserialize)]
#[serde(untagged)]
enum IntOrText {
    Int(i64),
    Text(String),
}

rmw_enum!(History {
    SystemDefault = 0, "system_default";
    KeepLast = 1, "keep_last";
    KeepAll = 2, "keep_all";
    Unknown = 3, "unknown";
});
rmw_enum!(Reliability {
    SystemDefault = 0, "system_default";
    Reliable = 1, "reliable";
    BestEffort = 2, "best_effort";
    Unknown = 3, "unknown";
    BestAvailable = 4, "best_available";
});
rmw_enum!(Durability {
    SystemDefault = 0, "system_default";
    TransientLocal = 1, "transient_local";
    Volatile = 2, "volatile";
    Unknown = 3, "unknown";
    BestAvailable = 4, "best_available";
});
rmw_enum!(Liveliness {
    SystemDefault = 0, "system_default";
    Automatic = 1, "automatic";
    ManualByNode = 2, "manual_by_node";
    ManualByTopic = 3, "manual_by_topic";
    Unknown = 4, "unknown";
    BestAvailable = 5, "best_available";
});

impl QosProfile {
    /// What a recorder knows of a writer from discovery: reliability and durability (history
    /// and depth are not sent over discovery, hence `unknown`/0, as rosbag2 records them).
    pub fn offered(reliability: Reliability, durability: Durability) -> Self {
        QosProfile {
            history: History::Unknown,
            depth: 0,
            reliability,
            durability,
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// The QoS a player offers for a topic, from the profiles recorded for it (rosbag2's rule):
/// reliable only if every recorded publisher was, transient local only if every one was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlaybackQos {
    pub reliable: bool,
    pub transient_local: bool,
    /// History depth for the writer: the recorded depth where known, else 10.
    pub depth: usize,
}

impl PlaybackQos {
    pub fn from_profiles(profiles: &[QosProfile]) -> Self {
        if profiles.is_empty() {
            // Nothing recorded: the rclcpp default (reliable, volatile, keep last 10).
            return PlaybackQos {
                reliable: true,
                transient_local: false,
                depth: 10,
            };
        }
        let reliable = profiles
            .iter()
            .all(|p| !matches!(p.reliability, Reliability::BestEffort));
        let transient_local = profiles
            .iter()
            .all(|p| matches!(p.durability, Durability::TransientLocal));
        let depth = profiles
            .iter()
            .filter(|p| matches!(p.history, History::KeepLast))
            .map(|p| p.depth as usize)
            .max()
            .filter(|d| *d > 0)
            .unwrap_or(10);
        PlaybackQos {
            reliable,
            transient_local,
            depth,
        }
    }
}

impl BagMetadata {
    /// Empty metadata for a new bag written by this tool.
    pub fn new_mcap() -> Self {
        BagMetadata {
            version: VERSION,
            storage_identifier: "mcap".into(),
            duration: Nanoseconds::default(),
            starting_time: StartingTime::default(),
            message_count: 0,
            topics_with_message_count: Vec::new(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: Vec::new(),
            files: Vec::new(),
            custom_data: None,
            ros_distro: std::env::var("ROS_DISTRO").unwrap_or_else(|_| "kilted".into()),
        }
    }

    /// Whether the recorder marked the bag as still being written.
    pub fn recording_in_progress(&self) -> bool {
        self.custom_data
            .as_ref()
            .is_some_and(|c| c.contains_key(RECORDING_KEY))
    }

    pub fn topic(&self, name: &str) -> Option<&TopicWithMessageCount> {
        self.topics_with_message_count
            .iter()
            .find(|t| t.topic_metadata.name == name)
    }
}

impl MetadataFile {
    pub fn parse(text: &str, path: &str) -> Result<Self, MetadataError> {
        let file: MetadataFile = serde_yaml::from_str(text).map_err(|e| MetadataError::Parse {
            path: path.to_string(),
            reason: e.to_string(),
        })?;
        if file.rosbag2_bagfile_information.version > VERSION {
            return Err(MetadataError::Version(
                file.rosbag2_bagfile_information.version,
            ));
        }
        Ok(file)
    }

    pub fn read(dir: &Path) -> Result<Self, MetadataError> {
        let path = dir.join(FILE_NAME);
        let text = std::fs::read_to_string(&path).map_err(|source| MetadataError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).unwrap_or_default()
    }

    /// Writes `metadata.yaml` atomically (a temporary file renamed over it), so that a reader or
    /// a crash never sees half a file.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let tmp = dir.join(".metadata.yaml.tmp");
        std::fs::write(&tmp, self.to_yaml())?;
        std::fs::rename(&tmp, dir.join(FILE_NAME))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROSBAG2_V9: &str = r#"
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 7
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
      message_count: 3
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - bag_0.mcap
  files:
    - path: bag_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 2000000000
      message_count: 3
  custom_data: ~
  ros_distro: kilted
"#;

    // rosbag2 Humble (version 5) stored the profiles as a string of YAML with rmw enum numbers.
    const ROSBAG2_V5: &str = r#"
rosbag2_bagfile_information:
  version: 5
  storage_identifier: sqlite3
  duration: {nanoseconds: 10}
  starting_time: {nanoseconds_since_epoch: 5}
  message_count: 1
  topics_with_message_count:
    - topic_metadata:
        name: /scan
        type: sensor_msgs/msg/LaserScan
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 2\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths: [a.db3]
  files: []
"#;

    #[test]
    fn reads_rosbag2_version_9() {
        let m = MetadataFile::parse(ROSBAG2_V9, "t").unwrap();
        let b = &m.rosbag2_bagfile_information;
        assert_eq!(b.message_count, 3);
        assert_eq!(b.duration.nanoseconds, 2_000_000_000);
        let t = &b.topics_with_message_count[0].topic_metadata;
        assert_eq!(t.type_name, "std_msgs/msg/String");
        let q = t.offered_qos_profiles.profiles();
        assert_eq!(q.len(), 1);
        assert_eq!(q[0].history, History::KeepLast);
        assert_eq!(q[0].depth, 7);
        assert!(q[0].deadline.is_infinite());
        assert!(!b.recording_in_progress());
    }

    #[test]
    fn reads_the_old_string_form_of_qos() {
        let m = MetadataFile::parse(ROSBAG2_V5, "t").unwrap();
        let q = m.rosbag2_bagfile_information.topics_with_message_count[0]
            .topic_metadata
            .offered_qos_profiles
            .profiles();
        assert_eq!(q[0].reliability, Reliability::BestEffort);
        assert_eq!(q[0].durability, Durability::Volatile);
        assert!(q[0].lifespan.is_infinite());
        assert!(!PlaybackQos::from_profiles(&q).reliable);
    }

    #[test]
    fn round_trips_through_yaml() {
        let m = MetadataFile::parse(ROSBAG2_V9, "t").unwrap();
        let again = MetadataFile::parse(&m.to_yaml(), "t").unwrap();
        assert_eq!(m, again);
        // Enums are written by name, as version 9 does.
        assert!(m.to_yaml().contains("reliability: reliable"));
    }

    #[test]
    fn qos_text_round_trips() {
        let p = vec![QosProfile::offered(
            Reliability::BestEffort,
            Durability::TransientLocal,
        )];
        assert_eq!(parse_qos_text(&qos_text(&p)).unwrap(), p);
        assert_eq!(parse_qos_text("").unwrap(), vec![]);
    }

    #[test]
    fn playback_qos_follows_rosbag2_rules() {
        let be = QosProfile::offered(Reliability::BestEffort, Durability::Volatile);
        let rel_tl = QosProfile::offered(Reliability::Reliable, Durability::TransientLocal);
        let q = PlaybackQos::from_profiles(std::slice::from_ref(&rel_tl));
        assert!(q.reliable && q.transient_local);
        let q = PlaybackQos::from_profiles(&[rel_tl, be]);
        assert!(!q.reliable && !q.transient_local);
        assert!(PlaybackQos::from_profiles(&[]).reliable);
    }

    #[test]
    fn newer_versions_and_garbage_are_refused() {
        let v10 = ROSBAG2_V9.replace("version: 9", "version: 10");
        assert!(matches!(
            MetadataFile::parse(&v10, "t"),
            Err(MetadataError::Version(10))
        ));
        assert!(matches!(
            MetadataFile::parse("just: [text", "t"),
            Err(MetadataError::Parse { .. })
        ));
    }
}
