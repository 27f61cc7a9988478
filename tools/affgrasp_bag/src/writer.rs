//! Writes a rosbag2 bag: a directory with `metadata.yaml` and MCAP files in rosbag2's `ros2`
//! profile (schemas `ros2msg`, messages `cdr`, channel metadata `offered_qos_profiles` and
//! `topic_type_hash`), optionally zstd-compressed chunks, split by size or duration.
//!
//! Crash safety: `metadata.yaml` exists from the start (marked "recording"); [`BagWriter::flush`]
//! (the recorder calls it on a timer) closes the open chunk and hands the file to the kernel,
//! and the reader recovers every whole message record even from an unfinished chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use thiserror::Error;

use crate::metadata::{
    qos_text, BagMetadata, FileInformation, MetadataFile, Nanoseconds, QosProfile, StartingTime,
    TopicMetadata, TopicWithMessageCount, RECORDING_KEY,
};
use crate::split::{FileProgress, SplitPolicy};

#[derive(Debug, Error)]
pub enum WriteError {
    #[error("{0} exists and is not an empty directory: not overwriting a bag")]
    Exists(String),
    #[error("{what}: {source}")]
    Io {
        what: String,
        source: std::io::Error,
    },
    #[error("MCAP {what}: {source}")]
    Mcap {
        what: String,
        source: mcap::McapError,
    },
    #[error("topic {0} is added twice")]
    DuplicateTopic(String),
    #[error("no topic with id {0}")]
    UnknownTopic(usize),
    #[error("the bag is closed")]
    Closed,
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> WriteError {
    let what = what.into();
    move |source| WriteError::Io { what, source }
}

fn mc(what: impl Into<String>) -> impl FnOnce(mcap::McapError) -> WriteError {
    let what = what.into();
    move |source| WriteError::Mcap { what, source }
}

/// How a bag is written.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// zstd-compress each chunk (MCAP chunk compression; metadata's compression stays empty,
    /// as rosbag2 writes it for storage-level compression).
    pub zstd: bool,
    /// zstd level (0 = zstd's default, 3).
    pub zstd_level: u32,
    /// Uncompressed bytes after which a chunk is closed.
    pub chunk_size: u64,
    pub split: SplitPolicy,
    /// `ros_distro` in metadata.
    pub ros_distro: String,
    /// Extra `custom_data` entries.
    pub custom_data: BTreeMap<String, String>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            zstd: false,
            zstd_level: 0,
            chunk_size: 1024 * 1024,
            split: SplitPolicy::none(),
            ros_distro: std::env::var("ROS_DISTRO").unwrap_or_else(|_| "kilted".into()),
            custom_data: BTreeMap::new(),
        }
    }
}

/// A topic as it is stored.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    pub name: String,
    /// `pkg/msg/Type`
    pub type_name: String,
    pub offered_qos: Vec<QosProfile>,
    /// `RIHS01_...`, or empty when unknown.
    pub type_hash: String,
    /// The `ros2msg` definition text; empty when unknown (then the schema has no text).
    pub definition: String,
}

pub type TopicId = usize;

/// File position of what was written, shared with the counting wrapper below.
#[derive(Clone, Default)]
struct Position(Arc<AtomicU64>);

/// A file that keeps count of how far it has been written (for split by size).
struct CountingFile {
    inner: BufWriter<File>,
    pos: u64,
    high: Position,
}

impl Write for CountingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.high.0.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for CountingFile {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}

struct OpenFile {
    mcap: mcap::Writer<CountingFile>,
    name: String,
    size: Position,
    /// topic id -> channel id in this file
    channels: BTreeMap<TopicId, u16>,
    progress: FileProgress,
    last_time_ns: u64,
}

/// Writes one bag. Call [`BagWriter::close`] at the end; dropping it without closing leaves a
/// bag that the reader still recovers (as after a crash).
pub struct BagWriter {
    dir: PathBuf,
    stem: String,
    options: WriterOptions,
    topics: Vec<TopicSpec>,
    counts: Vec<u64>,
    files: Vec<FileInformation>,
    open: Option<OpenFile>,
    sequence: Vec<u32>,
    first_ns: Option<u64>,
    last_ns: u64,
    closed: bool,
}

impl BagWriter {
    /// Creates the bag directory (which must not exist, or be empty) and writes a first
    /// `metadata.yaml` that marks the bag as being recorded.
    pub fn create(dir: &Path, options: WriterOptions) -> Result<Self, WriteError> {
        if dir.exists() {
            let empty = std::fs::read_dir(dir)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false);
            if !empty {
                return Err(WriteError::Exists(dir.display().to_string()));
            }
        }
        std::fs::create_dir_all(dir).map_err(io(format!("create {}", dir.display())))?;
        let stem = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "bag".into());
        let w = BagWriter {
            dir: dir.to_path_buf(),
            stem,
            options,
            topics: Vec::new(),
            counts: Vec::new(),
            files: Vec::new(),
            open: None,
            sequence: Vec::new(),
            first_ns: None,
            last_ns: 0,
            closed: false,
        };
        w.write_metadata(true)?;
        Ok(w)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn topics(&self) -> &[TopicSpec] {
        &self.topics
    }

    /// Adds a topic; its channel goes into the current file and every later one.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId, WriteError> {
        if self.topics.iter().any(|t| t.name == spec.name) {
            return Err(WriteError::DuplicateTopic(spec.name));
        }
        self.topics.push(spec);
        self.counts.push(0);
        self.sequence.push(0);
        let id = self.topics.len() - 1;
        if let Some(f) = self.open.as_mut() {
            let ch = add_channel(&mut f.mcap, &self.topics[id])?;
            f.channels.insert(id, ch);
        }
        // Kept current, so that a bag cut short still names its topics.
        self.write_metadata(true)?;
        Ok(id)
    }

    /// Writes one serialized message (CDR with its 4-byte encapsulation header) received at
    /// `log_time_ns` (and sent at `publish_time_ns`).
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        if self.closed {
            return Err(WriteError::Closed);
        }
        if topic >= self.topics.len() {
            return Err(WriteError::UnknownTopic(topic));
        }
        let split = self.open.as_ref().is_some_and(|f| {
            let progress = FileProgress {
                bytes: f.size.0.load(Ordering::Relaxed),
                ..f.progress
            };
            self.options.split.should_split(&progress, log_time_ns)
        });
        if split {
            self.finish_file()?;
            self.write_metadata(true)?;
        }
        if self.open.is_none() {
            self.open_file()?;
        }
        let Some(f) = self.open.as_mut() else {
            return Err(WriteError::Closed);
        };
        let Some(&channel_id) = f.channels.get(&topic) else {
            return Err(WriteError::UnknownTopic(topic));
        };
        let sequence = self.sequence[topic];
        self.sequence[topic] = sequence.wrapping_add(1);
        f.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time: log_time_ns,
                    publish_time: publish_time_ns,
                },
                data,
            )
            .map_err(mc(format!(
                "write a message of {}",
                self.topics[topic].name
            )))?;
        f.progress.messages += 1;
        f.progress.first_time_ns = Some(
            f.progress
                .first_time_ns
                .map_or(log_time_ns, |t| t.min(log_time_ns)),
        );
        f.last_time_ns = f.last_time_ns.max(log_time_ns);
        self.counts[topic] += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |t| t.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        Ok(())
    }

    /// Closes the open chunk and passes everything written so far to the operating system, so
    /// that a crash after this loses nothing before it.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        if let Some(f) = self.open.as_mut() {
            f.mcap.flush().map_err(mc("flush"))?;
        }
        Ok(())
    }

    /// Finishes the last file (summary, indexes, footer) and writes the final metadata.yaml.
    pub fn close(mut self) -> Result<BagMetadata, WriteError> {
        self.finish_file()?;
        self.closed = true;
        self.write_metadata(false)
    }

    fn open_file(&mut self) -> Result<(), WriteError> {
        let name = format!("{}_{}.mcap", self.stem, self.files.len());
        let path = self.dir.join(&name);
        let file = File::create(&path).map_err(io(format!("create {}", path.display())))?;
        let size = Position::default();
        let counting = CountingFile {
            inner: BufWriter::with_capacity(1 << 20, file),
            pos: 0,
            high: size.clone(),
        };
        let compression = if self.options.zstd {
            Some(mcap::Compression::Zstd)
        } else {
            None
        };
        let mut mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("affgrasp_bag {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(self.options.zstd_level)
            .chunk_size(Some(self.options.chunk_size))
            .create(counting)
            .map_err(mc(format!("start {}", path.display())))?;
        let mut channels = BTreeMap::new();
        for (id, t) in self.topics.iter().enumerate() {
            channels.insert(id, add_channel(&mut mcap, t)?);
        }
        self.open = Some(OpenFile {
            mcap,
            name,
            size,
            channels,
            progress: FileProgress::default(),
            last_time_ns: 0,
        });
        self.write_metadata(true)?;
        Ok(())
    }

    fn finish_file(&mut self) -> Result<(), WriteError> {
        let Some(mut f) = self.open.take() else {
            return Ok(());
        };
        // rosbag2 puts the bag's metadata into each MCAP file as well.
        let mut meta = BTreeMap::new();
        meta.insert(
            "serialized_metadata".to_string(),
            serde_yaml::to_string(&self.metadata(false)).unwrap_or_default(),
        );
        f.mcap
            .write_metadata(&mcap::records::Metadata {
                name: "rosbag2".into(),
                metadata: meta,
            })
            .map_err(mc("write the rosbag2 metadata record"))?;
        f.mcap.finish().map_err(mc(format!("finish {}", f.name)))?;
        let mut inner = f.mcap.into_inner();
        inner.flush().map_err(io(format!("write {}", f.name)))?;
        let first = f.progress.first_time_ns.unwrap_or(0);
        self.files.push(FileInformation {
            path: f.name,
            starting_time: StartingTime {
                nanoseconds_since_epoch: first,
            },
            duration: Nanoseconds {
                nanoseconds: f.last_time_ns.saturating_sub(first),
            },
            message_count: f.progress.messages,
        });
        Ok(())
    }

    /// The bag's metadata as it stands.
    pub fn metadata(&self, recording: bool) -> BagMetadata {
        let mut m = BagMetadata::new_mcap();
        m.ros_distro = self.options.ros_distro.clone();
        let first = self.first_ns.unwrap_or(0);
        m.starting_time.nanoseconds_since_epoch = first;
        m.duration.nanoseconds = self.last_ns.saturating_sub(first);
        m.message_count = self.counts.iter().sum();
        m.topics_with_message_count = self
            .topics
            .iter()
            .zip(&self.counts)
            .map(|(t, c)| TopicWithMessageCount {
                topic_metadata: TopicMetadata {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: crate::metadata::QosProfilesField::List(
                        t.offered_qos.clone(),
                    ),
                    type_description_hash: t.type_hash.clone(),
                },
                message_count: *c,
            })
            .collect();
        let mut files = self.files.clone();
        if let Some(f) = &self.open {
            let start = f.progress.first_time_ns.unwrap_or(0);
            files.push(FileInformation {
                path: f.name.clone(),
                starting_time: StartingTime {
                    nanoseconds_since_epoch: start,
                },
                duration: Nanoseconds {
                    nanoseconds: f.last_time_ns.saturating_sub(start),
                },
                message_count: f.progress.messages,
            });
        }
        m.relative_file_paths = files.iter().map(|f| f.path.clone()).collect();
        m.files = files;
        let mut custom = self.options.custom_data.clone();
        if recording {
            custom.insert(RECORDING_KEY.into(), "in progress".into());
        }
        m.custom_data = if custom.is_empty() {
            None
        } else {
            Some(custom)
        };
        m
    }

    fn write_metadata(&self, recording: bool) -> Result<BagMetadata, WriteError> {
        let m = self.metadata(recording);
        MetadataFile {
            rosbag2_bagfile_information: m.clone(),
        }
        .write(&self.dir)
        .map_err(io(format!("write {}/metadata.yaml", self.dir.display())))?;
        Ok(m)
    }
}

fn add_channel(mcap: &mut mcap::Writer<CountingFile>, t: &TopicSpec) -> Result<u16, WriteError> {
    let schema = mcap
        .add_schema(&t.type_name, "ros2msg", t.definition.as_bytes())
        .map_err(mc(format!("add the schema of {}", t.type_name)))?;
    let mut meta = BTreeMap::new();
    meta.insert("offered_qos_profiles".to_string(), qos_text(&t.offered_qos));
    if !t.type_hash.is_empty() {
        meta.insert("topic_type_hash".to_string(), t.type_hash.clone());
    }
    mcap.add_channel(schema, &t.name, "cdr", &meta)
        .map_err(mc(format!("add the channel of {}", t.name)))
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        // Not closed: leave the file as a crash would, but pass on what is buffered.
        if !self.closed {
            if let Some(f) = self.open.as_mut() {
                let _ = f.mcap.flush();
            }
        }
    }
}
