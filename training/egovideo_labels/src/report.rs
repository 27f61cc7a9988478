//! What each step kept and dropped, and why; the time spent in each step. Written as JSON and
//! printed as a table.

use std::collections::BTreeMap;
use std::time::Duration;

use serde::Serialize;

/// The steps, in pipeline order (names used in logs, the report and the benchmark).
pub const STEPS: [&str; 11] = [
    "select clip",
    "contact frame",
    "hand mask",
    "contact points",
    "pre-contact frame",
    "homography",
    "object mask",
    "functional point",
    "correspondence",
    "part masks",
    "write crop",
];

#[derive(Debug, Clone, Default, Serialize)]
pub struct StepCount {
    pub entered: usize,
    pub kept: usize,
    pub dropped: BTreeMap<String, usize>,
    pub seconds: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Report {
    pub narrations: usize,
    /// narrations that are not take/hold clips of a known object, by reason (not counted as drops)
    pub not_take_clips: BTreeMap<String, usize>,
    pub take_clips: usize,
    pub steps: BTreeMap<String, StepCount>,
    /// how the functional point of each written sample was found
    pub functional_source: BTreeMap<String, usize>,
    /// why a tool-use clip did not give the functional point (the sample fell back to the farthest point)
    pub tool_use_fallbacks: BTreeMap<String, usize>,
    pub written: usize,
    pub seconds: f64,
    pub segmenter: String,
}

impl Report {
    fn step(&mut self, step: &str) -> &mut StepCount {
        self.steps.entry(step.to_string()).or_default()
    }
    pub fn enter(&mut self, step: &str) {
        self.step(step).entered += 1;
    }
    pub fn keep(&mut self, step: &str) {
        self.step(step).kept += 1;
    }
    pub fn drop(&mut self, step: &str, reason: &str) {
        *self
            .step(step)
            .dropped
            .entry(reason.to_string())
            .or_default() += 1;
    }
    pub fn time(&mut self, step: &str, d: Duration) {
        self.step(step).seconds += d.as_secs_f64();
    }
    pub fn count(map: &mut BTreeMap<String, usize>, key: &str) {
        *map.entry(key.to_string()).or_default() += 1;
    }

    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{} narrations, {} take/hold clips of known objects, {} crops written ({}, {:.1} s)\n",
            self.narrations, self.take_clips, self.written, self.segmenter, self.seconds
        ));
        for (k, v) in &self.not_take_clips {
            s.push_str(&format!("  not used: {k}: {v}\n"));
        }
        s.push_str(&format!(
            "{:<18} {:>7} {:>6} {:>8} {:>9}  dropped because\n",
            "step", "entered", "kept", "dropped", "clips/s"
        ));
        for step in STEPS {
            let Some(c) = self.steps.get(step) else {
                continue;
            };
            let dropped: usize = c.dropped.values().sum();
            let rate = if c.seconds > 0.0 {
                format!("{:.1}", c.entered as f64 / c.seconds)
            } else {
                "-".into()
            };
            let why: Vec<String> = c.dropped.iter().map(|(k, v)| format!("{k}: {v}")).collect();
            s.push_str(&format!(
                "{:<18} {:>7} {:>6} {:>8} {:>9}  {}\n",
                step,
                c.entered,
                c.kept,
                dropped,
                rate,
                why.join("; ")
            ));
        }
        for (k, v) in &self.functional_source {
            s.push_str(&format!("  functional point from {k}: {v}\n"));
        }
        for (k, v) in &self.tool_use_fallbacks {
            s.push_str(&format!("  tool-use clip gave no point ({k}): {v}\n"));
        }
        s
    }
}
