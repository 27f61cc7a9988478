//! `info`: what a bag holds, printed like `ros2 bag info` (or as JSON), from the bag's files
//! checked against its metadata.yaml. Needs no message definitions: types are names only.

use crate::bag::BagSummary;

/// Bytes in KiB/MiB/GiB, as `ros2 bag info` prints them.
pub fn human_size(bytes: u64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u < UNITS.len() - 1 {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// Nanoseconds since the epoch as `seconds.nanoseconds`.
pub fn stamp(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// The text report.
pub fn render(s: &BagSummary) -> String {
    let mut out = String::new();
    let files = s.files.join(", ");
    out.push_str(&format!("Files:             {files}\n"));
    out.push_str(&format!(
        "Bag size:          {}\n",
        human_size(s.size_bytes)
    ));
    out.push_str(&format!("Storage id:        {}\n", s.storage_identifier));
    if !s.ros_distro.is_empty() {
        out.push_str(&format!("ROS Distro:        {}\n", s.ros_distro));
    }
    out.push_str(&format!(
        "Duration:          {:.9}s\n",
        s.duration_ns as f64 / 1e9
    ));
    out.push_str(&format!("Start:             {}\n", stamp(s.start_ns)));
    out.push_str(&format!("End:               {}\n", stamp(s.end_ns)));
    out.push_str(&format!("Messages:          {}\n", s.message_count));
    let width = s.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
    for (i, t) in s.topics.iter().enumerate() {
        let lead = if i == 0 {
            "Topic information: "
        } else {
            "                   "
        };
        let ty = if t.type_name.is_empty() {
            "(unknown)"
        } else {
            t.type_name.as_str()
        };
        let qos = if t.qos.is_empty() {
            String::new()
        } else {
            format!(" | QoS: {}", t.qos.join(", "))
        };
        out.push_str(&format!(
            "{lead}Topic: {:width$} | Type: {ty} | Count: {} | Serialization Format: {}{qos}\n",
            t.name,
            t.count,
            if t.serialization_format.is_empty() {
                "cdr"
            } else {
                &t.serialization_format
            },
        ));
    }
    if s.interrupted {
        out.push_str("Note:              the recording was interrupted (the recorder did not close the bag); every whole message was recovered\n");
    }
    if !s.verified {
        out.push_str(
            "Counts:            from the files' summaries (--verify reads every message)\n",
        );
    }
    for p in &s.problems {
        out.push_str(&format!("Problem:           {p}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_stamps() {
        assert_eq!(human_size(10), "10 B");
        assert_eq!(human_size(1536), "1.5 KiB");
        assert_eq!(human_size(3 * 1024 * 1024), "3.0 MiB");
        assert_eq!(stamp(1_700_000_000_000_000_001), "1700000000.000000001");
    }
}
