//! Property tests (proptest) on what the bag tool decodes: the CDR walker on random and
//! corrupted payloads of every schema in a kept scene bag, and the MCAP reader and bag opener on
//! damaged copies of that bag (bytes flipped, cut short, spans zeroed or repeated). Whatever the
//! bytes, decoding answers a length or None, a bag or a problem report; it never panics (cases per
//! target: `affgrasp_fuzz`).

use std::path::{Path, PathBuf};

use affgrasp_bag::bag::Bag;
use affgrasp_bag::cdr::{trim_padding, Layout};
use affgrasp_bag::mcap_read::McapFileReader;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;

fn kept_bag() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/scenes/pick_block")
}

fn kept_mcap() -> PathBuf {
    kept_bag().join("pick_block_0.mcap")
}

/// Every schema of the kept bag with a few of its real messages.
fn layouts_and_samples() -> Vec<(String, Layout, Vec<Vec<u8>>)> {
    let mut r =
        McapFileReader::open(&kept_mcap()).expect("the kept bag tests/data/scenes/pick_block");
    let messages = r.read_all();
    let mut out = Vec::new();
    for ch in r.channels.values() {
        let schema = &r.schemas[&ch.schema_id];
        let text = String::from_utf8_lossy(&schema.data);
        let layout = Layout::from_definition(&schema.name, &text)
            .unwrap_or_else(|e| panic!("{}: {e}", schema.name));
        let samples: Vec<Vec<u8>> = messages
            .iter()
            .filter(|m| m.channel_id == ch.id)
            .take(3)
            // camera frames are large: their first 4 kB make a corrupted frame all the same
            .map(|m| m.data.iter().copied().take(4096).collect())
            .collect();
        out.push((schema.name.clone(), layout, samples));
    }
    assert!(out.len() >= 5, "{} schemas in the kept bag", out.len());
    out
}

/// `data` with random edits: bytes replaced, spans deleted, zeroed or repeated, cut short.
fn damaged(data: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let edit = (
        0usize..5,
        any::<prop::sample::Index>(),
        0usize..64,
        any::<u8>(),
    );
    prop::collection::vec(edit, 1..8).prop_map(move |edits| {
        let mut d = data.clone();
        for (kind, at, len, byte) in edits {
            let i = at.index(d.len().max(1)).min(d.len());
            let j = (i + len).min(d.len());
            match kind {
                0 if i < d.len() => d[i] = byte,
                1 => {
                    d.drain(i..j);
                }
                2 => d[i..j].fill(0),
                3 => {
                    let dup = d[i..j].to_vec();
                    d.splice(j..j, dup);
                }
                _ => d.truncate(i),
            }
        }
        d
    })
}

#[test]
fn fuzz_cdr_walker_on_random_and_corrupted_payloads() {
    let all = layouts_and_samples();
    let inputs: Vec<(usize, Vec<u8>)> = all
        .iter()
        .enumerate()
        .flat_map(|(k, (_, _, samples))| samples.iter().map(move |s| (k, s.clone())))
        .collect();
    let n = all.len();
    let strategy = prop_oneof![
        (0..n, prop::collection::vec(any::<u8>(), 0..512)),
        prop::sample::select(inputs).prop_flat_map(|(k, s)| (Just(k), damaged(s))),
    ];
    fuzz("CDR walker", strategy, |(k, data)| {
        let (name, layout, _) = &all[k];
        let len = layout.serialized_len(&data);
        if let Some(len) = len {
            prop_assert!(
                len <= data.len(),
                "{name}: length {len} past the {} bytes",
                data.len()
            );
        }
        let trimmed = trim_padding(Some(layout), &data);
        prop_assert!(trimmed.len() <= data.len() && data.starts_with(trimmed));
        Ok(len.is_some())
    });
}

#[test]
fn fuzz_mcap_reader_and_bag_opener_on_damaged_bags() {
    let original = std::fs::read(kept_mcap()).unwrap();
    let metadata = std::fs::read(kept_bag().join("metadata.yaml")).unwrap();
    let dir = std::env::temp_dir().join(format!("affgrasp_fuzz_bag_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mcap = dir.join("pick_block_0.mcap");
    std::fs::write(dir.join("metadata.yaml"), &metadata).unwrap();
    let strategy = prop_oneof![
        damaged(original.clone()),
        // a damage near the end, where the summary and footer are
        (0usize..4096).prop_map({
            let o = original.clone();
            move |cut| o[..o.len() - cut.min(o.len())].to_vec()
        }),
        prop::collection::vec(any::<u8>(), 0..256),
    ];
    fuzz("MCAP reader and bag opener", strategy, |bytes| {
        std::fs::write(&mcap, &bytes).unwrap();
        let read = match McapFileReader::open(&mcap) {
            Ok(mut r) => {
                let messages = r.read_all();
                for p in &r.problems {
                    prop_assert!(!p.to_string().is_empty());
                }
                !messages.is_empty()
            }
            Err(problem) => {
                prop_assert!(
                    problem.to_string().contains("pick_block_0.mcap"),
                    "{problem}"
                );
                false
            }
        };
        match Bag::open(&dir) {
            Ok(bag) => {
                let _ = bag.summarize(true);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        Ok(read)
    });
    std::fs::remove_dir_all(&dir).ok();
}
