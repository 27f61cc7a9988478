//! Numbers from the records the sides write: loss, receive rate, latency percentiles.

use std::collections::BTreeSet;

use serde_json::{json, Value};

/// One received image as the subscribers write it: [seq, stamp s, receive wall s, ok].
#[derive(Debug, Clone, Copy)]
pub struct Rec {
    pub seq: i64,
    pub stamp: f64,
    pub recv: f64,
    pub ok: bool,
}

pub fn records(v: &Value, kind: &str) -> Vec<Rec> {
    v["records"][kind]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|r| {
                    Some(Rec {
                        seq: r.get(0)?.as_i64()?,
                        stamp: r.get(1)?.as_f64()?,
                        recv: r.get(2)?.as_f64()?,
                        ok: r.get(3)?.as_bool()?,
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Nearest-rank percentile of an ascending slice.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

/// Frames per second between the first and the last receive.
pub fn recv_rate(recs: &[Rec]) -> Option<f64> {
    let first = recs.iter().map(|r| r.recv).reduce(f64::min)?;
    let last = recs.iter().map(|r| r.recv).reduce(f64::max)?;
    (recs.len() > 1 && last > first).then(|| (recs.len() - 1) as f64 / (last - first))
}

/// The longest silence between two frames, s.
pub fn max_gap(recs: &[Rec]) -> Option<f64> {
    let mut t: Vec<f64> = recs.iter().map(|r| r.recv).collect();
    t.sort_by(f64::total_cmp);
    t.windows(2).map(|w| w[1] - w[0]).reduce(f64::max)
}

/// Per topic of a transport measurement.
#[derive(Debug, Clone, Default)]
pub struct TopicStats {
    pub received: usize,
    pub bad: usize,
    pub duplicates: usize,
    pub rate_hz: Option<f64>,
    pub lat_ms: Vec<f64>,
    pub seqs: BTreeSet<i64>,
}

impl TopicStats {
    pub fn from(recs: &[Rec]) -> Self {
        let mut s = TopicStats::default();
        for r in recs {
            if !s.seqs.insert(r.seq) {
                s.duplicates += 1;
                continue;
            }
            s.received += 1;
            if !r.ok {
                s.bad += 1;
            }
            s.lat_ms.push((r.recv - r.stamp) * 1e3);
        }
        s.lat_ms.sort_by(f64::total_cmp);
        s.rate_hz = recv_rate(recs);
        s
    }
    pub fn p(&self, p: f64) -> Option<f64> {
        percentile(&self.lat_ms, p)
    }
    pub fn to_json(&self) -> Value {
        json!({
            "received": self.received, "corrupt": self.bad, "duplicates": self.duplicates,
            "recv_rate_hz": self.rate_hz,
            "latency_ms": {"p50": self.p(50.0), "p90": self.p(90.0), "p99": self.p(99.0),
                           "max": self.lat_ms.last()},
        })
    }
}

pub fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}
