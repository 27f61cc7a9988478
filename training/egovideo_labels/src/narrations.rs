//! Narrations in the EPIC-KITCHENS-100 CSV layout (`EPIC_100_train.csv`): one row per action with
//! `narration_id, participant_id, video_id, narration_timestamp, start_timestamp,
//! stop_timestamp, start_frame, stop_frame, narration, verb, verb_class, noun, noun_class,
//! all_nouns, all_noun_classes`. The pipeline needs `narration_id, video_id, start_frame,
//! stop_frame, verb, noun` (and reads `all_nouns` when present); any other column is ignored.

use std::path::{Path, PathBuf};

/// The columns the pipeline reads; a file without one of them is refused.
pub const REQUIRED_COLUMNS: [&str; 6] = [
    "narration_id",
    "video_id",
    "start_frame",
    "stop_frame",
    "verb",
    "noun",
];

#[derive(Debug, Clone, PartialEq)]
pub struct Narration {
    pub narration_id: String,
    pub video_id: String,
    pub start_frame: u32,
    pub stop_frame: u32,
    pub verb: String,
    pub noun: String,
    pub all_nouns: Vec<String>,
    /// line in the file (1-based, the header is line 1)
    pub line: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum NarrationError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: missing column(s) {missing:?} (EPIC-KITCHENS-100 layout needs {REQUIRED_COLUMNS:?})")]
    MissingColumns {
        path: PathBuf,
        line: usize,
        missing: Vec<String>,
    },
    #[error("{path}:{line}: {reason}")]
    BadRow {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// `['knife', 'board:chopping']` (Python list syntax, as EPIC writes it) -> words.
pub fn parse_noun_list(s: &str) -> Vec<String> {
    s.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(',')
        .map(|w| {
            w.trim()
                .trim_matches(|c| c == '\'' || c == '"')
                .trim()
                .to_string()
        })
        .filter(|w| !w.is_empty())
        .collect()
}

pub fn read_narrations(path: &Path) -> Result<Vec<Narration>, NarrationError> {
    let file = std::fs::File::open(path).map_err(|source| NarrationError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_narrations(file, path)
}

pub fn parse_narrations<R: std::io::Read>(
    reader: R,
    path: &Path,
) -> Result<Vec<Narration>, NarrationError> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(false)
        .from_reader(reader);
    let bad = |line: usize, reason: String| NarrationError::BadRow {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let headers = rdr.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    let col = |name: &str| headers.iter().position(|h| h.trim() == name);
    let missing: Vec<String> = REQUIRED_COLUMNS
        .iter()
        .filter(|c| col(c).is_none())
        .map(|c| c.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(NarrationError::MissingColumns {
            path: path.to_path_buf(),
            line: 1,
            missing,
        });
    }
    let idx: Vec<usize> = REQUIRED_COLUMNS.iter().filter_map(|c| col(c)).collect();
    let all_nouns = col("all_nouns");
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| bad(line, e.to_string()))?;
        let field = |k: usize| rec.get(idx[k]).unwrap_or("").trim().to_string();
        let frame = |k: usize| {
            let v = field(k);
            v.parse::<u32>().map_err(|_| {
                bad(
                    line,
                    format!("{} is not a frame number: {v:?}", REQUIRED_COLUMNS[k]),
                )
            })
        };
        let (start, stop) = (frame(2)?, frame(3)?);
        if stop < start {
            return Err(bad(
                line,
                format!("stop_frame {stop} is before start_frame {start}"),
            ));
        }
        let noun = field(5);
        let nouns = all_nouns
            .and_then(|c| rec.get(c))
            .map(parse_noun_list)
            .filter(|v| !v.is_empty())
            .unwrap_or_else(|| vec![noun.clone()]);
        out.push(Narration {
            narration_id: field(0),
            video_id: field(1),
            start_frame: start,
            stop_frame: stop,
            verb: field(4),
            noun,
            all_nouns: nouns,
            line,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,start_frame,stop_frame,narration,verb,verb_class,noun,noun_class,all_nouns,all_noun_classes\n";

    #[test]
    fn reads_the_epic_layout() {
        let csv = format!(
            "{HEADER}P01_01_0,P01,P01_01,00:00:01.00,00:00:01.00,00:00:02.00,50,100,take knife,take,0,knife,4,['knife'],[4]\n\
             P01_01_1,P01,P01_01,00:00:03.00,00:00:03.00,00:00:04.00,150,200,cut onion,cut,7,onion,9,\"['onion', 'knife']\",\"[9, 4]\"\n"
        );
        let n = parse_narrations(csv.as_bytes(), Path::new("n.csv")).unwrap();
        assert_eq!(n.len(), 2);
        assert_eq!(n[0].start_frame, 50);
        assert_eq!(n[1].all_nouns, vec!["onion", "knife"]);
        assert_eq!(n[1].line, 3);
    }

    #[test]
    fn missing_columns_name_the_file_and_line() {
        let csv = "narration_id,video_id,start_frame,verb,noun\nx,v,1,take,knife\n";
        let e = parse_narrations(csv.as_bytes(), Path::new("/data/bad.csv")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("/data/bad.csv:1:"), "{msg}");
        assert!(msg.contains("stop_frame"), "{msg}");
    }

    #[test]
    fn a_malformed_row_names_its_line() {
        let csv = format!("{HEADER}a,P01,P01_01,t,t,t,50,100,take knife,take,0,knife,4,['knife'],[4]\nb,P01,P01_01,t,t,t,fifty,100,take knife,take,0,knife,4,['knife'],[4]\n");
        let msg = parse_narrations(csv.as_bytes(), Path::new("n.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("n.csv:3:") && msg.contains("start_frame"),
            "{msg}"
        );
        let short = format!("{HEADER}a,P01,P01_01\n");
        let msg = parse_narrations(short.as_bytes(), Path::new("n.csv"))
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("n.csv:2:"), "{msg}");
    }
}
