//! Reads one MCAP file record by record, as far as it can: a file cut short (a killed recorder),
//! a chunk whose data is damaged, or records that no longer frame are reported as problems and
//! reading goes on with everything that is still whole. Messages inside a damaged chunk are not
//! trusted (the CRC or the decompression failed) and are skipped; messages inside a chunk that
//! was never finished are recovered up to the last whole record.
//!
//! Messages come out in log-time order within each chunk; across chunks they keep file order.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{self, Record};

pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;
/// Footer record: opcode, length, summary start, summary offset start, summary CRC.
const FOOTER_LEN: u64 = 1 + 8 + 20;

/// Something wrong with a file, with where it is. Reading continues past each one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    pub file: String,
    pub offset: u64,
    pub kind: ProblemKind,
    pub detail: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// Not an MCAP file at all (or not readable): nothing read from it.
    NotMcap,
    /// The file ends before its footer: cut short.
    Truncated,
    /// A chunk whose data fails its CRC or does not decompress: its messages are skipped.
    CorruptChunk,
    /// Records that do not parse or do not frame.
    CorruptRecord,
    /// A valid file with something this tool does not read (an lz4 chunk, a non-ros2 profile).
    Unsupported,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match self.kind {
            ProblemKind::NotMcap => "not an MCAP file",
            ProblemKind::Truncated => "truncated",
            ProblemKind::CorruptChunk => "corrupt chunk",
            ProblemKind::CorruptRecord => "corrupt record",
            ProblemKind::Unsupported => "unsupported",
        };
        write!(
            f,
            "{}: {kind} at byte {}: {}",
            self.file, self.offset, self.detail
        )
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// One message as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// What a file's summary section says (present only in files that were closed properly).
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub statistics: Option<records::Statistics>,
    pub chunk_offsets: Vec<u64>,
    pub schemas: HashMap<u16, SchemaInfo>,
    pub channels: HashMap<u16, ChannelInfo>,
    pub metadata: Vec<records::Metadata>,
}

/// Streams the messages of one MCAP file.
pub struct McapFileReader {
    path: PathBuf,
    name: String,
    input: BufReader<File>,
    len: u64,
    pos: u64,
    pub profile: Option<String>,
    pub library: Option<String>,
    pub schemas: HashMap<u16, SchemaInfo>,
    pub channels: HashMap<u16, ChannelInfo>,
    pub summary: Option<Summary>,
    pub problems: Vec<Problem>,
    /// Messages of the last chunk read (sorted by log time), not yet handed out.
    pending: Vec<Message>,
    /// Log time from which the messages in `pending` start (the chunk's start time).
    pending_start: u64,
    done: bool,
    /// Whether the data section ended properly (Data End record, or the footer).
    pub complete: bool,
    pub chunks_read: u64,
    pub chunks_skipped: u64,
}

impl McapFileReader {
    /// Opens a file and reads its summary if it has one. A file that cannot be opened or is not
    /// MCAP is an error; everything else is a [`Problem`].
    pub fn open(path: &Path) -> Result<Self, Problem> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| path.display().to_string());
        let not_mcap = |detail: String| Problem {
            file: name.clone(),
            offset: 0,
            kind: ProblemKind::NotMcap,
            detail,
        };
        let file = File::open(path).map_err(|e| not_mcap(format!("cannot open: {e}")))?;
        let len = file
            .metadata()
            .map_err(|e| not_mcap(format!("cannot stat: {e}")))?
            .len();
        let mut input = BufReader::with_capacity(1 << 20, file);
        let mut magic = [0u8; 8];
        if len < 8 || input.read_exact(&mut magic).is_err() {
            return Err(not_mcap(format!(
                "{len} bytes, shorter than the MCAP magic"
            )));
        }
        if &magic != MAGIC {
            return Err(not_mcap(format!(
                "starts with {:02x?}, not the MCAP magic",
                magic
            )));
        }
        let mut r = McapFileReader {
            path: path.to_path_buf(),
            name,
            input,
            len,
            pos: 8,
            profile: None,
            library: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            summary: None,
            problems: Vec::new(),
            pending: Vec::new(),
            pending_start: 0,
            done: false,
            complete: false,
            chunks_read: 0,
            chunks_skipped: 0,
        };
        r.summary = r.read_summary();
        if r.seek(8).is_err() {
            r.done = true;
        }
        Ok(r)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn file_len(&self) -> u64 {
        self.len
    }

    fn problem(&mut self, offset: u64, kind: ProblemKind, detail: impl Into<String>) {
        let p = Problem {
            file: self.name.clone(),
            offset,
            kind,
            detail: detail.into(),
        };
        tracing::debug!("{p}");
        self.problems.push(p);
    }

    fn seek(&mut self, to: u64) -> std::io::Result<()> {
        self.input.seek(SeekFrom::Start(to))?;
        self.pos = to;
        Ok(())
    }

    fn read_exact_at_pos(&mut self, buf: &mut [u8]) -> std::io::Result<()> {
        self.input.read_exact(buf)?;
        self.pos += buf.len() as u64;
        Ok(())
    }

    /// The footer and summary section, when the file ends with them.
    fn read_summary(&mut self) -> Option<Summary> {
        if self.len < 8 + FOOTER_LEN + 8 {
            return None;
        }
        let mut tail = vec![0u8; (FOOTER_LEN + 8) as usize];
        self.seek(self.len - FOOTER_LEN - 8).ok()?;
        self.read_exact_at_pos(&mut tail).ok()?;
        if &tail[tail.len() - 8..] != MAGIC || tail[0] != OP_FOOTER {
            return None;
        }
        let footer = match mcap::read::parse_record(OP_FOOTER, &tail[9..29]) {
            Ok(Record::Footer(f)) => f,
            _ => return None,
        };
        let footer_start = self.len - FOOTER_LEN - 8;
        if footer.summary_start == 0 {
            return Some(Summary::default());
        }
        if footer.summary_start < 8 || footer.summary_start > footer_start {
            self.problem(
                footer_start,
                ProblemKind::CorruptRecord,
                format!(
                    "footer points to a summary at {}, outside the file",
                    footer.summary_start
                ),
            );
            return None;
        }
        let mut buf = vec![0u8; (footer_start - footer.summary_start) as usize];
        self.seek(footer.summary_start).ok()?;
        self.read_exact_at_pos(&mut buf).ok()?;
        let mut s = Summary::default();
        let mut at = 0usize;
        while at + 9 <= buf.len() {
            let op = buf[at];
            let n = u64::from_le_bytes(buf[at + 1..at + 9].try_into().ok()?) as usize;
            let Some(body) = buf.get(at + 9..at + 9 + n) else {
                self.problem(
                    footer.summary_start + at as u64,
                    ProblemKind::CorruptRecord,
                    "summary record runs past the footer",
                );
                return None;
            };
            match mcap::read::parse_record(op, body) {
                Ok(Record::Statistics(st)) => s.statistics = Some(st),
                Ok(Record::ChunkIndex(ci)) => s.chunk_offsets.push(ci.chunk_start_offset),
                Ok(Record::Schema { header, data }) => {
                    s.schemas.insert(header.id, schema_info(&header, &data));
                }
                Ok(Record::Channel(c)) => {
                    s.channels.insert(c.id, channel_info(&c));
                }
                Ok(_) => {}
                Err(e) => {
                    self.problem(
                        footer.summary_start + at as u64,
                        ProblemKind::CorruptRecord,
                        format!("summary record 0x{op:02x}: {e}"),
                    );
                    return None;
                }
            }
            at += 9 + n;
        }
        s.chunk_offsets.sort_unstable();
        // Metadata records sit in the data section; their index points there.
        Some(s)
    }

    /// The messages of the next chunk (or one message outside chunks), sorted by log time,
    /// with the chunk's start time; None at the end of what can be read.
    pub fn next_batch(&mut self) -> Option<(u64, Vec<Message>)> {
        loop {
            if !self.pending.is_empty() {
                return Some((self.pending_start, std::mem::take(&mut self.pending)));
            }
            if self.done {
                return None;
            }
            self.step();
        }
    }

    /// All messages that can be read, in file order (each chunk sorted by log time).
    pub fn read_all(&mut self) -> Vec<Message> {
        let mut out = Vec::new();
        while let Some((_, mut b)) = self.next_batch() {
            out.append(&mut b);
        }
        out
    }

    /// After a record that does not frame: go on at the next chunk the summary knows of.
    fn resync(&mut self, after: u64) {
        let next = self
            .summary
            .as_ref()
            .and_then(|s| s.chunk_offsets.iter().copied().find(|o| *o > after));
        match next {
            Some(o) if self.seek(o).is_ok() => {
                tracing::debug!("{}: going on at the chunk at byte {o}", self.name)
            }
            _ => self.done = true,
        }
    }

    /// Reads one top-level record.
    fn step(&mut self) {
        let start = self.pos;
        if start == self.len {
            self.problem(
                start,
                ProblemKind::Truncated,
                "the file ends without its summary and footer (the recording was cut short)",
            );
            self.done = true;
            return;
        }
        let mut head = [0u8; 9];
        if self.len - start < 9 || self.read_exact_at_pos(&mut head).is_err() {
            self.problem(
                start,
                ProblemKind::Truncated,
                "the file ends inside a record header",
            );
            self.done = true;
            return;
        }
        let op = head[0];
        let n = u64::from_le_bytes([
            head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
        ]);
        let available = self.len - start - 9;
        if n > available {
            if op == OP_CHUNK {
                self.recover_partial_chunk(start, n, available);
            } else {
                self.problem(
                    start,
                    ProblemKind::Truncated,
                    format!("record 0x{op:02x} of {n} bytes, only {available} left in the file"),
                );
            }
            self.resync(start);
            return;
        }
        if n > usize::MAX as u64 / 2 {
            self.problem(start, ProblemKind::CorruptRecord, "absurd record length");
            self.resync(start);
            return;
        }
        let mut body = vec![0u8; n as usize];
        if let Err(e) = self.read_exact_at_pos(&mut body) {
            self.problem(start, ProblemKind::Truncated, format!("read failed: {e}"));
            self.done = true;
            return;
        }
        match op {
            OP_DATA_END | OP_FOOTER => {
                self.complete = true;
                self.done = true;
            }
            OP_CHUNK => self.read_chunk(start, &body, false),
            _ => match mcap::read::parse_record(op, &body) {
                Ok(rec) => self.top_level(start, rec),
                Err(e) => {
                    self.problem(
                        start,
                        ProblemKind::CorruptRecord,
                        format!("record 0x{op:02x} of {n} bytes does not parse: {e}"),
                    );
                    if op == OP_HEADER || n == 0 {
                        self.resync(start);
                    }
                }
            },
        }
    }

    fn top_level(&mut self, start: u64, rec: Record<'_>) {
        match rec {
            Record::Header(h) => {
                if h.profile != "ros2" {
                    self.problem(
                        start,
                        ProblemKind::Unsupported,
                        format!("profile {:?}, not ros2: read anyway", h.profile),
                    );
                }
                self.profile = Some(h.profile);
                self.library = Some(h.library);
            }
            Record::Schema { header, data } => {
                self.schemas.insert(header.id, schema_info(&header, &data));
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, channel_info(&c));
            }
            Record::Message { header, data } => {
                self.pending_start = header.log_time;
                self.pending.push(Message {
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                })
            }
            _ => {}
        }
    }

    fn read_chunk(&mut self, start: u64, body: &[u8], partial: bool) {
        let (header, data) = match mcap::read::parse_record(OP_CHUNK, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => return,
            Err(e) => {
                self.chunks_skipped += 1;
                self.problem(
                    start,
                    ProblemKind::CorruptChunk,
                    format!("chunk header does not parse: {e}"),
                );
                return;
            }
        };
        let span = format!(
            "log times {}..{}",
            header.message_start_time, header.message_end_time
        );
        let raw: Vec<u8> = match header.compression.as_str() {
            "" => data.to_vec(),
            "zstd" if !partial && header.uncompressed_size > 1 << 33 => {
                self.chunks_skipped += 1;
                self.problem(
                    start,
                    ProblemKind::CorruptChunk,
                    format!(
                        "header claims {} bytes uncompressed; skipped, {span}",
                        header.uncompressed_size
                    ),
                );
                return;
            }
            "zstd" => {
                if partial {
                    decompress_prefix(&data)
                } else {
                    match zstd::bulk::decompress(&data, header.uncompressed_size as usize) {
                        Ok(v) => v,
                        Err(e) => {
                            self.chunks_skipped += 1;
                            self.problem(
                                start,
                                ProblemKind::CorruptChunk,
                                format!("zstd data does not decompress ({e}); skipped, {span}"),
                            );
                            return;
                        }
                    }
                }
            }
            other => {
                self.chunks_skipped += 1;
                self.problem(
                    start,
                    ProblemKind::Unsupported,
                    format!("chunk compression {other:?} is not supported (zstd or none); skipped, {span}"),
                );
                return;
            }
        };
        if !partial {
            if raw.len() as u64 != header.uncompressed_size {
                self.chunks_skipped += 1;
                self.problem(
                    start,
                    ProblemKind::CorruptChunk,
                    format!(
                        "{} bytes after decompression, header says {}; skipped, {span}",
                        raw.len(),
                        header.uncompressed_size
                    ),
                );
                return;
            }
            if header.uncompressed_crc != 0 {
                let crc = crc32fast::hash(&raw);
                if crc != header.uncompressed_crc {
                    self.chunks_skipped += 1;
                    self.problem(
                        start,
                        ProblemKind::CorruptChunk,
                        format!(
                            "CRC {crc:08x}, header says {:08x}; skipped, {span}",
                            header.uncompressed_crc
                        ),
                    );
                    return;
                }
            }
        }
        self.chunks_read += 1;
        let mut msgs = Vec::new();
        let mut at = 0usize;
        while at + 9 <= raw.len() {
            let op = raw[at];
            let mut len8 = [0u8; 8];
            len8.copy_from_slice(&raw[at + 1..at + 9]);
            let n = u64::from_le_bytes(len8) as usize;
            let Some(rec_body) = raw.get(at + 9..at.saturating_add(9).saturating_add(n)) else {
                if !partial {
                    self.problem(
                        start,
                        ProblemKind::CorruptRecord,
                        format!("a record inside the chunk runs past its end; rest of the chunk skipped, {span}"),
                    );
                }
                break;
            };
            match mcap::read::parse_record(op, rec_body) {
                Ok(Record::Message { header, data }) => msgs.push(Message {
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                }),
                Ok(Record::Schema { header, data }) => {
                    self.schemas.insert(header.id, schema_info(&header, &data));
                }
                Ok(Record::Channel(c)) => {
                    self.channels.insert(c.id, channel_info(&c));
                }
                Ok(_) => {}
                Err(e) => {
                    self.problem(
                        start,
                        ProblemKind::CorruptRecord,
                        format!("record 0x{op:02x} inside the chunk: {e}"),
                    );
                    if op == OP_SCHEMA || op == OP_CHANNEL || op == OP_MESSAGE {
                        // Framing is intact: go on with the next record.
                    }
                }
            }
            at += 9 + n;
        }
        // Stable sort: equal times keep file order.
        msgs.sort_by_key(|m| m.log_time);
        self.pending_start = msgs.first().map_or(header.message_start_time, |m| {
            m.log_time.min(header.message_start_time)
        });
        self.pending = msgs;
    }

    /// A chunk record longer than what is left: a chunk the recorder had not finished (its
    /// header still holds the placeholder lengths) or a file cut inside a chunk.
    fn recover_partial_chunk(&mut self, start: u64, declared: u64, available: u64) {
        let mut body = vec![0u8; available as usize];
        if self.read_exact_at_pos(&mut body).is_err() {
            self.done = true;
            return;
        }
        // The chunk header: times, sizes, crc, compression string, records length.
        let fixed = 8 + 8 + 8 + 4;
        let parsed = (|| {
            let clen = u32::from_le_bytes(body.get(fixed..fixed + 4)?.try_into().ok()?) as usize;
            let compression = std::str::from_utf8(body.get(fixed + 4..fixed + 4 + clen)?).ok()?;
            let data_at = fixed + 4 + clen + 8;
            body.get(data_at..)?;
            Some((compression.to_string(), data_at))
        })();
        let Some((compression, data_at)) = parsed else {
            self.problem(
                start,
                ProblemKind::Truncated,
                "the file ends inside a chunk header",
            );
            self.done = true;
            return;
        };
        let unfinished = declared == u64::MAX;
        // Rebuild a chunk body whose lengths fit the data that is there.
        let data_len = (body.len() - data_at) as u64;
        let mut fixed_body = Vec::with_capacity(body.len());
        fixed_body.extend_from_slice(&body[..fixed]);
        fixed_body.extend_from_slice(&(compression.len() as u32).to_le_bytes());
        fixed_body.extend_from_slice(compression.as_bytes());
        fixed_body.extend_from_slice(&data_len.to_le_bytes());
        fixed_body.extend_from_slice(&body[data_at..]);
        let before = self.problems.len();
        self.read_chunk(start, &fixed_body, true);
        let recovered = self.pending.len();
        self.problems.truncate(before);
        self.problem(
            start,
            ProblemKind::Truncated,
            format!(
                "{} chunk: {available} of {} bytes there; {recovered} whole messages recovered from it",
                if unfinished { "unfinished" } else { "cut" },
                if unfinished {
                    "?".to_string()
                } else {
                    declared.to_string()
                }
            ),
        );
        self.done = true;
    }
}

/// As much as decompresses from a zstd stream that may be cut short.
fn decompress_prefix(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    if let Ok(mut dec) = zstd::stream::read::Decoder::new(data) {
        let mut buf = vec![0u8; 1 << 16];
        loop {
            match dec.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => out.extend_from_slice(&buf[..n]),
                Err(_) => break,
            }
        }
    }
    out
}

fn schema_info(h: &records::SchemaHeader, data: &[u8]) -> SchemaInfo {
    SchemaInfo {
        id: h.id,
        name: h.name.clone(),
        encoding: h.encoding.clone(),
        data: data.to_vec(),
    }
}

fn channel_info(c: &records::Channel) -> ChannelInfo {
    ChannelInfo {
        id: c.id,
        schema_id: c.schema_id,
        topic: c.topic.clone(),
        message_encoding: c.message_encoding.clone(),
        metadata: c.metadata.clone(),
    }
}
