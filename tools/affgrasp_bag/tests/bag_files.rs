//! Bags on disk, no DDS: write and read back, split, crash safety (a writer that never closes,
//! files cut at every kind of place), corrupt chunks, metadata that does not match its files,
//! unknown storage formats, unknown types.

use std::path::{Path, PathBuf};

use affgrasp_bag::bag::{Bag, OpenError};
use affgrasp_bag::mcap_read::{McapFileReader, ProblemKind};
use affgrasp_bag::metadata::{Durability, MetadataFile, QosProfile, Reliability};
use affgrasp_bag::split::SplitPolicy;
use affgrasp_bag::writer::{BagWriter, TopicSpec, WriterOptions};

#[derive(Debug, Clone, PartialEq)]
struct Sent {
    topic: String,
    t: u64,
    data: Vec<u8>,
}

fn spec(name: &str, ty: &str, best_effort: bool) -> TopicSpec {
    TopicSpec {
        name: name.into(),
        type_name: ty.into(),
        offered_qos: vec![QosProfile::offered(
            if best_effort {
                Reliability::BestEffort
            } else {
                Reliability::Reliable
            },
            Durability::Volatile,
        )],
        type_hash: String::new(),
        definition: String::new(),
    }
}

/// A CDR-looking payload: the LE header, then bytes (that do not compress) that tell which
/// message it is.
fn payload(i: usize, len: usize) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    let mut x = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    v.extend((0..len).map(|_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x as u8
    }));
    v
}

/// Writes `n` messages over three topics (one large). Returns what was written, in order.
fn write_bag(dir: &Path, opts: WriterOptions, n: usize) -> (BagWriter, Vec<Sent>) {
    let mut w = BagWriter::create(dir, opts).unwrap();
    let cam = w
        .add_topic(spec("/camera/image", "sensor_msgs/msg/Image", true))
        .unwrap();
    let js = w
        .add_topic(spec("/joint_states", "sensor_msgs/msg/JointState", false))
        .unwrap();
    let clk = w
        .add_topic(spec("/clock", "rosgraph_msgs/msg/Clock", false))
        .unwrap();
    let mut sent = Vec::new();
    let t0 = 1_700_000_000_000_000_000u64;
    for i in 0..n {
        let (id, name, len) = match i % 4 {
            0 => (cam, "/camera/image", 20_000),
            1 | 3 => (js, "/joint_states", 120),
            _ => (clk, "/clock", 8),
        };
        let t = t0 + i as u64 * 10_000_000;
        let data = payload(i, len);
        w.write(id, t, t, &data).unwrap();
        sent.push(Sent {
            topic: name.into(),
            t,
            data,
        });
    }
    (w, sent)
}

fn read_bag(path: &Path) -> (Bag, Vec<Sent>, Vec<affgrasp_bag::mcap_read::Problem>) {
    let bag = Bag::open(path).unwrap();
    let mut it = bag.messages(|_| true);
    let got: Vec<Sent> = (&mut it)
        .map(|m| Sent {
            topic: m.topic.name.clone(),
            t: m.log_time,
            data: m.data,
        })
        .collect();
    let problems = it.problems.clone();
    (bag, got, problems)
}

fn small_chunks(zstd: bool) -> WriterOptions {
    WriterOptions {
        zstd,
        chunk_size: 64 * 1024,
        ..WriterOptions::default()
    }
}

fn only_mcap(dir: &Path) -> PathBuf {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    v.sort();
    assert_eq!(v.len(), 1, "{v:?}");
    v.remove(0)
}

#[test]
fn writes_and_reads_back_every_message_in_order() {
    for zstd in [false, true] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("bag");
        let (w, sent) = write_bag(&dir, small_chunks(zstd), 200);
        let meta = w.close().unwrap();
        assert_eq!(meta.message_count, 200);
        assert!(!meta.recording_in_progress());
        let (bag, got, problems) = read_bag(&dir);
        assert!(problems.is_empty(), "{problems:?}");
        assert!(bag.problems.is_empty(), "{:?}", bag.problems);
        assert_eq!(got, sent);
        let s = bag.summarize(false);
        assert!(s.problems.is_empty(), "{:?}", s.problems);
        assert_eq!(s.message_count, 200);
        assert_eq!(s.duration_ns, 199 * 10_000_000);
        assert_eq!(
            s.topics
                .iter()
                .find(|t| t.name == "/camera/image")
                .unwrap()
                .count,
            50
        );
        let verified = bag.summarize(true);
        assert!(verified.verified && verified.problems.is_empty());
        assert_eq!(verified.message_count, 200);
        let on_disk = MetadataFile::read(&dir)
            .unwrap()
            .rosbag2_bagfile_information;
        assert_eq!(on_disk, meta);
    }
}

#[test]
fn zstd_makes_compressible_data_smaller() {
    let tmp = tempfile::tempdir().unwrap();
    let size = |zstd: bool, name: &str| {
        let dir = tmp.path().join(name);
        let mut w = BagWriter::create(&dir, small_chunks(zstd)).unwrap();
        let id = w
            .add_topic(spec("/depth", "sensor_msgs/msg/Image", true))
            .unwrap();
        for i in 0..20u64 {
            let mut d = vec![0, 1, 0, 0];
            d.extend(std::iter::repeat_n((i % 3) as u8, 100_000));
            w.write(id, i, i, &d).unwrap();
        }
        w.close().unwrap();
        Bag::open(&dir).unwrap().size()
    };
    let plain = size(false, "plain");
    let packed = size(true, "zstd");
    assert!(packed * 10 < plain, "zstd {packed} B, plain {plain} B");
}

#[test]
fn splits_by_size_and_by_duration_and_reads_across_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("split");
    let opts = WriterOptions {
        split: SplitPolicy {
            max_bytes: Some(200_000),
            max_duration_ns: None,
        },
        ..small_chunks(true)
    };
    let (w, sent) = write_bag(&dir, opts, 200);
    let meta = w.close().unwrap();
    assert!(meta.files.len() >= 3, "{:?}", meta.relative_file_paths);
    assert_eq!(meta.files.iter().map(|f| f.message_count).sum::<u64>(), 200);
    assert_eq!(meta.relative_file_paths[1], "split_1.mcap");
    let (_bag, got, problems) = read_bag(&dir);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(got, sent);

    let dir = tmp.path().join("by_time");
    let opts = WriterOptions {
        split: SplitPolicy {
            max_bytes: None,
            max_duration_ns: Some(500_000_000),
        },
        ..small_chunks(false)
    };
    let (w, _) = write_bag(&dir, opts, 200); // 2 s of messages
    let meta = w.close().unwrap();
    assert_eq!(meta.files.len(), 4, "{:?}", meta.files);
    assert!(meta
        .files
        .iter()
        .all(|f| f.duration.nanoseconds < 500_000_000));
}

#[test]
fn a_writer_that_never_closes_leaves_a_bag_with_every_flushed_message() {
    for zstd in [false, true] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("killed");
        let (mut w, sent) = write_bag(&dir, small_chunks(zstd), 120);
        w.flush().unwrap();
        // As a SIGKILL would: no summary, no footer, no final metadata.yaml.
        std::mem::forget(w);
        let (bag, got, problems) = read_bag(&dir);
        assert!(bag.interrupted);
        assert_eq!(got, sent);
        assert!(
            problems.iter().all(|p| p.kind == ProblemKind::Truncated),
            "{problems:?}"
        );
        let s = bag.summarize(false);
        assert_eq!(s.message_count, 120);
        // An interrupted recording is not damage.
        assert!(s.problems.is_empty(), "{:?}", s.problems);
    }
}

/// Where each message record of an uncompressed, chunked file ends (its last byte + 1).
fn message_ends(file: &[u8]) -> Vec<u64> {
    let mut ends = Vec::new();
    let mut at = 8usize;
    while at + 9 <= file.len() {
        let op = file[at];
        let n = u64::from_le_bytes(file[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            let body = at + 9;
            let clen = u32::from_le_bytes(file[body + 28..body + 32].try_into().unwrap()) as usize;
            let data = body + 32 + clen + 8;
            let data_len = n - (32 + clen + 8);
            let mut k = 0;
            while k < data_len {
                let iop = file[data + k];
                let il = u64::from_le_bytes(file[data + k + 1..data + k + 9].try_into().unwrap())
                    as usize;
                if iop == 0x05 {
                    ends.push((data + k + 9 + il) as u64);
                }
                k += 9 + il;
            }
        } else if op == 0x05 {
            ends.push((at + 9 + n) as u64);
        } else if op == 0x0F {
            break;
        }
        at += 9 + n;
    }
    ends
}

#[test]
fn a_file_cut_anywhere_yields_every_complete_message() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("whole");
    let (w, sent) = write_bag(&dir, small_chunks(false), 80);
    w.close().unwrap();
    let file = only_mcap(&dir);
    let bytes = std::fs::read(&file).unwrap();
    let ends = message_ends(&bytes);
    assert_eq!(ends.len(), 80);
    // Cut at many places: inside headers, chunks, message records, the summary.
    let mut cuts: Vec<usize> = (0..60).map(|i| 8 + i * (bytes.len() - 8) / 60).collect();
    cuts.extend(ends.iter().take(10).map(|e| *e as usize));
    cuts.extend(ends.iter().take(10).map(|e| *e as usize - 1));
    for cut in cuts {
        let cdir = tmp.path().join(format!("cut_{cut}"));
        std::fs::create_dir_all(&cdir).unwrap();
        std::fs::copy(dir.join("metadata.yaml"), cdir.join("metadata.yaml")).unwrap();
        std::fs::write(cdir.join(file.file_name().unwrap()), &bytes[..cut]).unwrap();
        let bag = Bag::open(&cdir).unwrap();
        let mut it = bag.messages(|_| true);
        let got: Vec<Vec<u8>> = (&mut it).map(|m| m.data).collect();
        let complete = ends.iter().filter(|e| **e as usize <= cut).count();
        // Every complete message, in order, and nothing else (messages in the summary's
        // time order equal write order here).
        let want: Vec<Vec<u8>> = sent[..complete].iter().map(|s| s.data.clone()).collect();
        assert_eq!(got.len(), want.len(), "cut at {cut} of {}", bytes.len());
        assert_eq!(got, want, "cut at {cut}");
        if cut < bytes.len() {
            assert!(
                it.problems.iter().any(|p| p.kind == ProblemKind::Truncated),
                "cut at {cut}: {:?}",
                it.problems
            );
        }
        // info works on it and says it is damaged (the metadata was final).
        let s = bag.summarize(false);
        assert_eq!(s.message_count, complete as u64);
        assert!(!s.problems.is_empty());
    }
}

#[test]
fn a_compressed_file_cut_short_yields_whole_messages_only() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("whole");
    let (w, sent) = write_bag(&dir, small_chunks(true), 200);
    w.close().unwrap();
    let file = only_mcap(&dir);
    let bytes = std::fs::read(&file).unwrap();
    let mut last = 0;
    for i in 1..40 {
        let cut = 8 + i * (bytes.len() - 8) / 40;
        let cdir = tmp.path().join(format!("cut_{cut}"));
        std::fs::create_dir_all(&cdir).unwrap();
        std::fs::write(cdir.join("x.mcap"), &bytes[..cut]).unwrap();
        let bag = Bag::open(&cdir).unwrap();
        let got: Vec<Vec<u8>> = bag.messages(|_| true).map(|m| m.data).collect();
        // A prefix of what was written, growing with the cut.
        let want: Vec<Vec<u8>> = sent[..got.len()].iter().map(|s| s.data.clone()).collect();
        assert_eq!(got, want, "cut at {cut}");
        assert!(got.len() >= last, "cut at {cut}");
        last = got.len();
    }
    assert!(last > 150, "{last}");
}

#[test]
fn a_corrupt_chunk_is_reported_and_skipped_and_the_rest_is_read() {
    for zstd in [false, true] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("bag");
        let (w, sent) = write_bag(&dir, small_chunks(zstd), 200);
        w.close().unwrap();
        let file = only_mcap(&dir);
        let mut bytes = std::fs::read(&file).unwrap();
        // The second chunk: damage bytes in the middle of its data.
        let mut at = 8usize;
        let mut chunks = Vec::new();
        while at + 9 <= bytes.len() {
            let n = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            if bytes[at] == 0x06 {
                chunks.push((at, n));
            }
            if bytes[at] == 0x0F {
                break;
            }
            at += 9 + n;
        }
        assert!(chunks.len() > 3);
        let (c, n) = chunks[1];
        for k in 0..16 {
            bytes[c + 9 + n / 2 + k] ^= 0x5a;
        }
        std::fs::write(&file, &bytes).unwrap();

        let r = McapFileReader::open(&file).unwrap();
        assert!(r.summary.is_some());
        let (bag, got, problems) = read_bag(&dir);
        assert_eq!(
            problems
                .iter()
                .filter(|p| p.kind == ProblemKind::CorruptChunk)
                .count(),
            1,
            "{problems:?}"
        );
        assert!(problems[0].to_string().contains("corrupt chunk"));
        // Everything outside the damaged chunk, in order, and nothing damaged.
        assert!(
            got.len() < sent.len() && got.len() >= sent.len() - 20,
            "{}",
            got.len()
        );
        let mut it = sent.iter();
        for g in &got {
            assert!(it.any(|s| s == g), "a message that was not written");
        }
        let s = bag.summarize(true);
        assert!(
            s.problems.iter().any(|p| p.contains("corrupt chunk")),
            "{:?}",
            s.problems
        );
        assert!(
            s.problems
                .iter()
                .any(|p| p.contains("metadata.yaml counts")),
            "{:?}",
            s.problems
        );
    }
}

#[test]
fn a_chunk_whose_length_is_damaged_resyncs_on_the_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let (w, sent) = write_bag(&dir, small_chunks(false), 200);
    w.close().unwrap();
    let file = only_mcap(&dir);
    let mut bytes = std::fs::read(&file).unwrap();
    // Break the length of the first chunk record (just after the header record).
    let hlen = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
    let chunk = 8 + 9 + hlen;
    assert_eq!(bytes[chunk], 0x06);
    bytes[chunk + 1..chunk + 9].copy_from_slice(&7u64.to_le_bytes());
    std::fs::write(&file, &bytes).unwrap();
    let (_bag, got, problems) = read_bag(&dir);
    assert!(!problems.is_empty());
    assert!(got.len() > sent.len() / 2, "{}", got.len());
    assert_eq!(got.last(), sent.last());
}

#[test]
fn metadata_that_does_not_match_its_files_is_reported_and_the_files_are_read() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let opts = WriterOptions {
        split: SplitPolicy {
            max_bytes: Some(300_000),
            max_duration_ns: None,
        },
        ..small_chunks(false)
    };
    let (w, sent) = write_bag(&dir, opts, 200);
    w.close().unwrap();
    let mut m = MetadataFile::read(&dir).unwrap();
    let info = &mut m.rosbag2_bagfile_information;
    assert!(info.files.len() >= 2);
    // Wrong counts, a file that is not there, one real file not listed, a topic missing.
    info.topics_with_message_count[1].message_count += 5;
    info.message_count += 5;
    let unlisted = info.relative_file_paths.remove(1);
    info.relative_file_paths.push("gone_7.mcap".into());
    info.topics_with_message_count.remove(2);
    m.write(&dir).unwrap();

    let bag = Bag::open(&dir).unwrap();
    let joined = bag.problems.join("\n");
    assert!(joined.contains("gone_7.mcap"), "{joined}");
    assert!(joined.contains(&unlisted), "{joined}");
    assert!(
        joined.contains("/clock is not in metadata.yaml"),
        "{joined}"
    );
    let s = bag.summarize(false);
    let joined = s.problems.join("\n");
    assert!(
        joined.contains("topic /joint_states: metadata.yaml counts"),
        "{joined}"
    );
    // Every message is still read (the unlisted file too).
    let got = bag.messages(|_| true).count();
    assert_eq!(got, sent.len());
    assert_eq!(s.message_count, sent.len() as u64);
}

#[test]
fn unknown_storage_formats_are_refused_clearly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let (w, _) = write_bag(&dir, small_chunks(false), 10);
    w.close().unwrap();
    let mut m = MetadataFile::read(&dir).unwrap();
    m.rosbag2_bagfile_information.storage_identifier = "sqlite3".into();
    m.write(&dir).unwrap();
    let e = Bag::open(&dir).err().unwrap();
    assert!(matches!(e, OpenError::UnsupportedStorage { ref storage, .. } if storage == "sqlite3"));
    assert!(e
        .to_string()
        .contains("storage format \"sqlite3\" is not supported"));

    // A directory of .db3 files without metadata.
    let db = tmp.path().join("db3");
    std::fs::create_dir_all(&db).unwrap();
    std::fs::write(db.join("x_0.db3"), b"SQLite format 3\0").unwrap();
    assert!(matches!(
        Bag::open(&db),
        Err(OpenError::UnsupportedStorage { .. })
    ));

    // A .mcap file that is not MCAP: named as such, and no bag.
    let junk = tmp.path().join("junk");
    std::fs::create_dir_all(&junk).unwrap();
    std::fs::write(junk.join("a.mcap"), b"definitely not mcap at all").unwrap();
    let e = Bag::open(&junk).err().unwrap();
    assert!(matches!(e, OpenError::NoFiles(_)), "{e}");

    // Per-file compression (rosbag2 --compression-mode file) is not read.
    let mut m = MetadataFile::read(&dir).unwrap();
    m.rosbag2_bagfile_information.storage_identifier = "mcap".into();
    m.rosbag2_bagfile_information.compression_mode = "FILE".into();
    m.rosbag2_bagfile_information.compression_format = "zstd".into();
    m.write(&dir).unwrap();
    assert!(matches!(
        Bag::open(&dir),
        Err(OpenError::UnsupportedCompression { .. })
    ));
}

#[test]
fn info_works_on_types_it_does_not_know() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let id = w
        .add_topic(spec("/mystery", "nobody_msgs/msg/Unheard", false))
        .unwrap();
    for i in 0..5 {
        w.write(id, 100 + i, 100 + i, &payload(i as usize, 3))
            .unwrap();
    }
    w.close().unwrap();
    let bag = Bag::open(&dir).unwrap();
    let s = bag.summarize(true);
    assert!(s.problems.is_empty(), "{:?}", s.problems);
    assert_eq!(s.topics[0].type_name, "nobody_msgs/msg/Unheard");
    assert_eq!(s.topics[0].count, 5);
    assert_eq!(s.duration_ns, 4);
    let text = affgrasp_bag::info::render(&s);
    assert!(
        text.contains("Topic: /mystery | Type: nobody_msgs/msg/Unheard | Count: 5"),
        "{text}"
    );
}

#[test]
fn a_single_mcap_file_opens_without_its_directory_metadata() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let (w, sent) = write_bag(&dir, small_chunks(true), 40);
    w.close().unwrap();
    let file = only_mcap(&dir);
    let (bag, got, problems) = read_bag(&file);
    assert!(bag.metadata.is_none());
    assert!(problems.is_empty());
    assert_eq!(got, sent);
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let (bag, got, _) = read_bag(&dir);
    assert!(bag
        .problems
        .iter()
        .any(|p| p.contains("metadata.yaml is missing")));
    assert_eq!(got, sent);
}
