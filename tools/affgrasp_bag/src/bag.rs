//! A bag as a whole: its `metadata.yaml` and storage files, checked against each other, with
//! messages streamed across files in log-time order. Everything that is wrong (a missing file,
//! counts that do not match, a truncated file, a corrupt chunk) is collected as a problem while
//! every message that can still be read is read.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use thiserror::Error;

use crate::mcap_read::{McapFileReader, Message, Problem, ProblemKind};
use crate::metadata::{self, parse_qos_text, BagMetadata, MetadataFile, QosProfile};

#[derive(Debug, Error)]
pub enum OpenError {
    #[error("{0} does not exist")]
    NotFound(String),
    #[error(
        "{path}: storage format {storage:?} is not supported (this tool reads and writes mcap)"
    )]
    UnsupportedStorage { path: String, storage: String },
    #[error("{path}: compression mode {mode:?} is not supported (bags compressed per file or message; this tool reads zstd chunk compression)")]
    UnsupportedCompression { path: String, mode: String },
    #[error(transparent)]
    Metadata(#[from] metadata::MetadataError),
    #[error("{0}: no readable storage file (every listed file is missing or not MCAP)")]
    NoFiles(String),
}

/// A topic of the bag, from metadata.yaml and the files' channels and schemas.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos: Vec<QosProfile>,
    pub type_hash: String,
    /// The `ros2msg` schema text where a file holds one.
    pub definition: String,
    /// The count metadata.yaml gives (None: not in metadata.yaml).
    pub metadata_count: Option<u64>,
}

/// One message read from the bag.
#[derive(Debug, Clone)]
pub struct BagMessage {
    pub topic: Arc<TopicInfo>,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// An opened bag.
pub struct Bag {
    pub dir: PathBuf,
    pub metadata: Option<BagMetadata>,
    /// Storage files, in play order, that exist.
    pub files: Vec<PathBuf>,
    pub topics: Vec<Arc<TopicInfo>>,
    /// Problems found while opening (missing files, metadata that does not fit the files).
    pub problems: Vec<String>,
    /// metadata.yaml says the recorder never closed the bag (killed, crashed).
    pub interrupted: bool,
}

impl Bag {
    /// Opens a bag directory, or a single `.mcap` file.
    pub fn open(path: &Path) -> Result<Bag, OpenError> {
        if !path.exists() {
            return Err(OpenError::NotFound(path.display().to_string()));
        }
        if path.is_file() && path.file_name().is_some_and(|n| n == metadata::FILE_NAME) {
            return Self::open(path.parent().unwrap_or(Path::new(".")));
        }
        if path.is_file() {
            return Self::open_files(
                path.parent().unwrap_or(Path::new(".")).to_path_buf(),
                None,
                vec![path.to_path_buf()],
                Vec::new(),
            );
        }
        let dir = path.to_path_buf();
        let mut problems = Vec::new();
        let meta_path = dir.join(metadata::FILE_NAME);
        let metadata = if meta_path.exists() {
            Some(MetadataFile::read(&dir)?.rosbag2_bagfile_information)
        } else {
            problems.push(format!(
                "{} is missing: reading the MCAP files in the directory",
                meta_path.display()
            ));
            None
        };
        let mut files = Vec::new();
        if let Some(m) = &metadata {
            if m.storage_identifier != "mcap" {
                return Err(OpenError::UnsupportedStorage {
                    path: dir.display().to_string(),
                    storage: m.storage_identifier.clone(),
                });
            }
            let mode = m.compression_mode.to_ascii_lowercase();
            if !(mode.is_empty() || mode == "none") {
                return Err(OpenError::UnsupportedCompression {
                    path: dir.display().to_string(),
                    mode: m.compression_mode.clone(),
                });
            }
            for rel in &m.relative_file_paths {
                // rosbag2 keeps names relative to the bag directory (older versions kept the
                // directory name in front).
                let name = Path::new(rel)
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_else(|| PathBuf::from(rel));
                let p = dir.join(&name);
                if p.is_file() {
                    files.push(p);
                } else {
                    problems.push(format!(
                        "metadata.yaml lists {rel}, which is not in {}",
                        dir.display()
                    ));
                }
            }
        }
        // MCAP files the metadata does not list (or all of them without metadata).
        let mut extra: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map(|d| {
                d.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "mcap") && !files.contains(p))
                    .collect()
            })
            .unwrap_or_default();
        extra.sort_by_key(|p| natural_key(p));
        if metadata.is_some() {
            for p in &extra {
                problems.push(format!(
                    "{} is not listed in metadata.yaml: read as well",
                    p.display()
                ));
            }
        }
        if metadata.is_none() {
            let others: Vec<String> = std::fs::read_dir(&dir)
                .map(|d| {
                    d.filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|p| p.extension().is_some_and(|x| x == "db3"))
                        .map(|p| p.display().to_string())
                        .collect()
                })
                .unwrap_or_default();
            if extra.is_empty() && !others.is_empty() {
                return Err(OpenError::UnsupportedStorage {
                    path: dir.display().to_string(),
                    storage: "sqlite3".into(),
                });
            }
        }
        files.extend(extra);
        Self::open_files(dir, metadata, files, problems)
    }

    fn open_files(
        dir: PathBuf,
        metadata: Option<BagMetadata>,
        files: Vec<PathBuf>,
        mut problems: Vec<String>,
    ) -> Result<Bag, OpenError> {
        let mut topics: Vec<TopicInfo> = Vec::new();
        if let Some(m) = &metadata {
            for t in &m.topics_with_message_count {
                let tm = &t.topic_metadata;
                topics.push(TopicInfo {
                    name: tm.name.clone(),
                    type_name: tm.type_name.clone(),
                    serialization_format: tm.serialization_format.clone(),
                    offered_qos: tm.offered_qos_profiles.profiles(),
                    type_hash: tm.type_description_hash.clone(),
                    definition: String::new(),
                    metadata_count: Some(t.message_count),
                });
            }
        }
        // Channels and schemas of each file (from its summary, or from the records before its
        // first message when it has no summary).
        let mut readable = Vec::new();
        for f in &files {
            match McapFileReader::open(f) {
                Ok(r) => {
                    let (channels, schemas) = match &r.summary {
                        Some(s) if !s.channels.is_empty() => {
                            (s.channels.clone(), s.schemas.clone())
                        }
                        _ => {
                            let mut r = r;
                            let _ = r.next_batch();
                            (r.channels.clone(), r.schemas.clone())
                        }
                    };
                    for c in channels.values() {
                        let schema = schemas.get(&c.schema_id);
                        let type_name = schema.map(|s| s.name.clone()).unwrap_or_default();
                        let definition = schema
                            .filter(|s| s.encoding == "ros2msg")
                            .map(|s| String::from_utf8_lossy(&s.data).to_string())
                            .unwrap_or_default();
                        match topics.iter_mut().find(|t| t.name == c.topic) {
                            Some(t) => {
                                if t.definition.is_empty() {
                                    t.definition = definition;
                                }
                                if !type_name.is_empty() && t.type_name != type_name {
                                    problems.push(format!(
                                        "{}: topic {} has type {type_name}, metadata.yaml says {}",
                                        f.display(),
                                        c.topic,
                                        t.type_name
                                    ));
                                }
                            }
                            None => {
                                if metadata.is_some() {
                                    problems.push(format!(
                                        "{}: topic {} is not in metadata.yaml",
                                        f.display(),
                                        c.topic
                                    ));
                                }
                                topics.push(TopicInfo {
                                    name: c.topic.clone(),
                                    type_name,
                                    serialization_format: c.message_encoding.clone(),
                                    offered_qos: c
                                        .metadata
                                        .get("offered_qos_profiles")
                                        .and_then(|q| parse_qos_text(q).ok())
                                        .unwrap_or_default(),
                                    type_hash: c
                                        .metadata
                                        .get("topic_type_hash")
                                        .cloned()
                                        .unwrap_or_default(),
                                    definition,
                                    metadata_count: None,
                                });
                            }
                        }
                    }
                    readable.push(f.clone());
                }
                Err(p) => problems.push(p.to_string()),
            }
        }
        if readable.is_empty() && !files.is_empty() {
            return Err(OpenError::NoFiles(dir.display().to_string()));
        }
        let interrupted = metadata
            .as_ref()
            .is_some_and(BagMetadata::recording_in_progress);
        Ok(Bag {
            dir,
            metadata,
            files: readable,
            topics: topics.into_iter().map(Arc::new).collect(),
            problems,
            interrupted,
        })
    }

    pub fn topic(&self, name: &str) -> Option<&Arc<TopicInfo>> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// Streams the messages of the topics `wanted` accepts, in log-time order.
    pub fn messages<F: Fn(&str) -> bool>(&self, wanted: F) -> Messages<F> {
        Messages {
            files: self.files.clone(),
            next_file: 0,
            reader: None,
            topics: self.topics.clone(),
            channel_topics: HashMap::new(),
            wanted,
            heap: BinaryHeap::new(),
            watermark: 0,
            seq: 0,
            problems: Vec::new(),
            counts: BTreeMap::new(),
            file_done: true,
        }
    }

    /// Total size of the storage files in bytes.
    pub fn size(&self) -> u64 {
        self.files
            .iter()
            .filter_map(|f| std::fs::metadata(f).ok())
            .map(|m| m.len())
            .sum()
    }
}

/// "bag_10.mcap" after "bag_9.mcap".
fn natural_key(p: &Path) -> (String, u64) {
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let digits: String = stem
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_digit())
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    let n = digits.parse().unwrap_or(0);
    (stem[..stem.len() - digits.len()].to_string(), n)
}

struct Queued {
    log_time: u64,
    seq: u64,
    topic: Arc<TopicInfo>,
    message: Message,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        (self.log_time, self.seq) == (o.log_time, o.seq)
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (self.log_time, self.seq).cmp(&(o.log_time, o.seq))
    }
}

/// Iterator over a bag's messages. Chunks that overlap in time are merged; a message is handed
/// out once no later chunk can hold an earlier one.
pub struct Messages<F> {
    files: Vec<PathBuf>,
    next_file: usize,
    reader: Option<McapFileReader>,
    topics: Vec<Arc<TopicInfo>>,
    channel_topics: HashMap<u16, Option<Arc<TopicInfo>>>,
    wanted: F,
    heap: BinaryHeap<Reverse<Queued>>,
    watermark: u64,
    seq: u64,
    /// Problems met while reading (truncation, corrupt chunks), in order.
    pub problems: Vec<Problem>,
    /// Messages read per topic (all topics, before the filter).
    pub counts: BTreeMap<String, u64>,
    file_done: bool,
}

impl<F: Fn(&str) -> bool> Messages<F> {
    fn topic_of(&mut self, channel_id: u16) -> Option<Arc<TopicInfo>> {
        let r = self.reader.as_ref()?;
        if let Some(t) = self.channel_topics.get(&channel_id) {
            return t.clone();
        }
        let topic = r
            .channels
            .get(&channel_id)
            .or_else(|| r.summary.as_ref().and_then(|s| s.channels.get(&channel_id)))
            .and_then(|c| self.topics.iter().find(|t| t.name == c.topic).cloned());
        if topic.is_some() {
            self.channel_topics.insert(channel_id, topic.clone());
        }
        topic
    }

    /// Reads the next batch into the heap; false at the end of the bag.
    fn fill(&mut self) -> bool {
        loop {
            if self.reader.is_none() {
                let Some(path) = self.files.get(self.next_file).cloned() else {
                    return false;
                };
                self.next_file += 1;
                self.channel_topics.clear();
                match McapFileReader::open(&path) {
                    Ok(r) => self.reader = Some(r),
                    Err(p) => {
                        self.problems.push(p);
                        continue;
                    }
                }
                self.file_done = false;
            }
            let batch = self.reader.as_mut().and_then(McapFileReader::next_batch);
            match batch {
                Some((start, msgs)) => {
                    self.watermark = start;
                    for m in msgs {
                        let Some(topic) = self.topic_of(m.channel_id) else {
                            *self
                                .counts
                                .entry(format!("<channel {}>", m.channel_id))
                                .or_default() += 1;
                            continue;
                        };
                        *self.counts.entry(topic.name.clone()).or_default() += 1;
                        if !(self.wanted)(&topic.name) {
                            continue;
                        }
                        self.seq += 1;
                        self.heap.push(Reverse(Queued {
                            log_time: m.log_time,
                            seq: self.seq,
                            topic,
                            message: m,
                        }));
                    }
                    return true;
                }
                None => {
                    if let Some(mut r) = self.reader.take() {
                        self.problems.append(&mut r.problems);
                    }
                    // Files are played one after the other: empty the queue at each end.
                    self.watermark = u64::MAX;
                    self.file_done = true;
                    return true;
                }
            }
        }
    }
}

impl<F: Fn(&str) -> bool> Iterator for Messages<F> {
    type Item = BagMessage;

    fn next(&mut self) -> Option<BagMessage> {
        loop {
            if let Some(Reverse(top)) = self.heap.peek() {
                if top.log_time <= self.watermark
                    || (self.file_done && self.next_file >= self.files.len())
                {
                    let Reverse(q) = self.heap.pop()?;
                    return Some(BagMessage {
                        topic: q.topic,
                        log_time: q.log_time,
                        publish_time: q.message.publish_time,
                        data: q.message.data,
                    });
                }
            }
            if !self.fill() {
                // End: hand out what is left.
                let Reverse(q) = self.heap.pop()?;
                return Some(BagMessage {
                    topic: q.topic,
                    log_time: q.log_time,
                    publish_time: q.message.publish_time,
                    data: q.message.data,
                });
            }
        }
    }
}

/// What `info` reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagSummary {
    pub path: String,
    pub storage_identifier: String,
    pub ros_distro: String,
    pub files: Vec<String>,
    pub size_bytes: u64,
    pub message_count: u64,
    /// Nanoseconds from the first message to the last (as metadata.yaml's `duration`).
    pub duration_ns: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub topics: Vec<TopicSummary>,
    /// Counts come from reading every message (true) or from the files' summaries.
    pub verified: bool,
    pub interrupted: bool,
    pub problems: Vec<String>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct TopicSummary {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub count: u64,
    pub metadata_count: Option<u64>,
    pub qos: Vec<String>,
    pub type_hash: String,
}

impl Bag {
    /// Counts, times and topics. Uses each file's summary (statistics) where the file has a
    /// whole one, else reads all its messages; `verify` reads every message of every file.
    pub fn summarize(&self, verify: bool) -> BagSummary {
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let mut start = u64::MAX;
        let mut end = 0u64;
        let mut problems = self.problems.clone();
        let mut all_verified = true;
        for f in &self.files {
            let Ok(mut r) = McapFileReader::open(f) else {
                continue;
            };
            let stats = r
                .summary
                .as_ref()
                .and_then(|s| s.statistics.clone().map(|st| (st, s.channels.clone())));
            match stats {
                Some((st, channels)) if !verify => {
                    all_verified = false;
                    for (cid, n) in &st.channel_message_counts {
                        let name = channels
                            .get(cid)
                            .map(|c| c.topic.clone())
                            .unwrap_or_else(|| format!("<channel {cid}>"));
                        *counts.entry(name).or_default() += n;
                    }
                    if st.message_count > 0 {
                        start = start.min(st.message_start_time);
                        end = end.max(st.message_end_time);
                    }
                }
                _ => {
                    while let Some((_, batch)) = r.next_batch() {
                        for m in batch {
                            let name = r
                                .channels
                                .get(&m.channel_id)
                                .map(|c| c.topic.clone())
                                .unwrap_or_else(|| format!("<channel {}>", m.channel_id));
                            *counts.entry(name).or_default() += 1;
                            start = start.min(m.log_time);
                            end = end.max(m.log_time);
                        }
                    }
                    problems.extend(r.problems.iter().map(|p| p.to_string()));
                }
            }
        }
        let message_count: u64 = counts.values().sum();
        if message_count == 0 {
            start = 0;
            end = 0;
        }
        let mut topics: Vec<TopicSummary> = self
            .topics
            .iter()
            .map(|t| TopicSummary {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                serialization_format: t.serialization_format.clone(),
                count: counts.get(&t.name).copied().unwrap_or(0),
                metadata_count: t.metadata_count,
                qos: t
                    .offered_qos
                    .iter()
                    .map(|q| {
                        format!(
                            "{}/{}/{}",
                            q.reliability.as_str(),
                            q.durability.as_str(),
                            q.history.as_str()
                        )
                    })
                    .collect(),
                type_hash: t.type_hash.clone(),
            })
            .collect();
        for (name, n) in &counts {
            if !topics.iter().any(|t| &t.name == name) {
                topics.push(TopicSummary {
                    name: name.clone(),
                    type_name: String::new(),
                    serialization_format: String::new(),
                    count: *n,
                    metadata_count: None,
                    qos: Vec::new(),
                    type_hash: String::new(),
                });
            }
        }
        // metadata.yaml against the files.
        if let Some(m) = &self.metadata {
            let note = if self.interrupted {
                " (the recording was interrupted)"
            } else {
                ""
            };
            for t in &topics {
                if let Some(mc) = t.metadata_count {
                    if mc != t.count && !self.interrupted {
                        problems.push(format!(
                            "topic {}: metadata.yaml counts {mc} messages, the files hold {}",
                            t.name, t.count
                        ));
                    }
                }
            }
            if m.message_count != message_count && !self.interrupted {
                problems.push(format!(
                    "metadata.yaml counts {} messages in all, the files hold {message_count}{note}",
                    m.message_count
                ));
            }
            if message_count > 0
                && !self.interrupted
                && (m.starting_time.nanoseconds_since_epoch != start
                    || m.duration.nanoseconds != end - start)
            {
                problems.push(format!(
                    "metadata.yaml gives start {} and duration {} ns, the files {} and {} ns",
                    m.starting_time.nanoseconds_since_epoch,
                    m.duration.nanoseconds,
                    start,
                    end - start
                ));
            }
        }
        if self.interrupted {
            // Truncation is what an interrupted recording looks like: not damage.
            problems.retain(|p| !p.contains(": truncated at byte"));
        }
        BagSummary {
            path: self.dir.display().to_string(),
            storage_identifier: self
                .metadata
                .as_ref()
                .map(|m| m.storage_identifier.clone())
                .unwrap_or_else(|| "mcap".into()),
            ros_distro: self
                .metadata
                .as_ref()
                .map(|m| m.ros_distro.clone())
                .unwrap_or_default(),
            files: self
                .files
                .iter()
                .map(|f| {
                    f.file_name()
                        .map(|n| n.to_string_lossy().to_string())
                        .unwrap_or_default()
                })
                .collect(),
            size_bytes: self.size(),
            message_count,
            duration_ns: end - start,
            start_ns: start,
            end_ns: end,
            topics,
            verified: all_verified,
            interrupted: self.interrupted,
            problems,
        }
    }
}

/// Problems that mean damage (not the expected end of an interrupted recording).
pub fn is_damage(p: &Problem, interrupted: bool) -> bool {
    !(interrupted && p.kind == ProblemKind::Truncated)
}

/// What [`repair`] did.
#[derive(Debug, Clone)]
pub struct RepairReport {
    pub messages: u64,
    pub problems: Vec<String>,
}

/// Copies every message that can be read from `src` into a new, whole bag at `dst` (summary,
/// indexes, metadata.yaml that matches its files), so that tools that need a closed bag
/// (rosbags, `ros2 bag play`) open what a killed recorder left.
pub fn repair(
    src: &Path,
    dst: &Path,
    options: crate::writer::WriterOptions,
) -> Result<RepairReport, anyhow::Error> {
    use anyhow::Context as _;
    let bag = Bag::open(src).with_context(|| format!("cannot open {}", src.display()))?;
    let mut options = options;
    if let Some(m) = &bag.metadata {
        if !m.ros_distro.is_empty() {
            options.ros_distro = m.ros_distro.clone();
        }
        if let Some(c) = &m.custom_data {
            options.custom_data.extend(
                c.iter()
                    .filter(|(k, _)| k.as_str() != metadata::RECORDING_KEY)
                    .map(|(k, v)| (k.clone(), v.clone())),
            );
        }
    }
    let mut w = crate::writer::BagWriter::create(dst, options)
        .with_context(|| format!("cannot create {}", dst.display()))?;
    let mut ids = HashMap::new();
    for t in &bag.topics {
        let id = w.add_topic(crate::writer::TopicSpec {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            offered_qos: t.offered_qos.clone(),
            type_hash: t.type_hash.clone(),
            definition: t.definition.clone(),
        })?;
        ids.insert(t.name.clone(), id);
    }
    let mut it = bag.messages(|_| true);
    let mut n = 0u64;
    for m in &mut it {
        if let Some(id) = ids.get(&m.topic.name) {
            w.write(*id, m.log_time, m.publish_time, &m.data)?;
            n += 1;
        }
    }
    w.close()?;
    let mut problems = bag.problems.clone();
    problems.extend(it.problems.iter().map(|p| p.to_string()));
    Ok(RepairReport {
        messages: n,
        problems,
    })
}
