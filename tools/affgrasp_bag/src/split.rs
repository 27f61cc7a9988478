//! When a recording starts a new storage file: by size, by duration, or both (as
//! `ros2 bag record --max-bag-size / --max-bag-duration`). A file is never split before it holds
//! one message, so a single message larger than the limit still gets written.

/// Limits for one storage file. `None` means no limit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplitPolicy {
    pub max_bytes: Option<u64>,
    pub max_duration_ns: Option<u64>,
}

/// What is known of the file being written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FileProgress {
    pub bytes: u64,
    pub messages: u64,
    /// Log time of the file's first message.
    pub first_time_ns: Option<u64>,
}

impl SplitPolicy {
    pub fn none() -> Self {
        Self::default()
    }

    /// Whether the message with log time `next_ns` goes into a new file.
    pub fn should_split(&self, file: &FileProgress, next_ns: u64) -> bool {
        if file.messages == 0 {
            return false;
        }
        if let Some(max) = self.max_bytes {
            if file.bytes >= max {
                return true;
            }
        }
        if let (Some(max), Some(first)) = (self.max_duration_ns, file.first_time_ns) {
            if next_ns.saturating_sub(first) >= max {
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(bytes: u64, messages: u64, first: u64) -> FileProgress {
        FileProgress {
            bytes,
            messages,
            first_time_ns: Some(first),
        }
    }

    #[test]
    fn no_limits_never_split() {
        let p = SplitPolicy::none();
        assert!(!p.should_split(&progress(u64::MAX, 1_000_000, 0), u64::MAX));
    }

    #[test]
    fn splits_by_size_once_the_limit_is_reached() {
        let p = SplitPolicy {
            max_bytes: Some(1000),
            max_duration_ns: None,
        };
        assert!(!p.should_split(&progress(999, 3, 0), 10));
        assert!(p.should_split(&progress(1000, 3, 0), 10));
    }

    #[test]
    fn splits_by_duration_from_the_first_message() {
        let p = SplitPolicy {
            max_bytes: None,
            max_duration_ns: Some(1_000),
        };
        assert!(!p.should_split(&progress(10, 1, 5_000), 5_999));
        assert!(p.should_split(&progress(10, 1, 5_000), 6_000));
        // A clock that went backwards does not split.
        assert!(!p.should_split(&progress(10, 1, 5_000), 4_000));
    }

    #[test]
    fn an_empty_file_is_never_split() {
        let p = SplitPolicy {
            max_bytes: Some(1),
            max_duration_ns: Some(1),
        };
        assert!(!p.should_split(&FileProgress::default(), 100));
    }
}
