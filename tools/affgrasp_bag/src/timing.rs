//! Play timing: when (in wall time) each message of a bag goes out, at a rate factor, from a start
//! offset, and what time a /clock publisher announces in between. No DDS here: the player asks
//! this when to send, the tests ask it with made-up instants.

use std::time::{Duration, Instant};

/// Maps bag time (log time, ns) to wall time for one pass through the bag.
#[derive(Debug, Clone, Copy)]
pub struct PlayClock {
    /// Bag time that plays at `wall_start`.
    pub bag_start_ns: u64,
    pub wall_start: Instant,
    /// 1.0 = original speed, 2.0 = twice as fast.
    pub rate: f64,
}

impl PlayClock {
    pub fn new(bag_start_ns: u64, wall_start: Instant, rate: f64) -> Self {
        PlayClock {
            bag_start_ns,
            wall_start,
            rate: if rate.is_finite() && rate > 0.0 {
                rate
            } else {
                1.0
            },
        }
    }

    /// When the message logged at `bag_ns` goes out. Messages before the start go at once.
    pub fn wall_at(&self, bag_ns: u64) -> Instant {
        let dt = bag_ns.saturating_sub(self.bag_start_ns) as f64 / self.rate;
        self.wall_start + Duration::from_nanos(dt.min(u64::MAX as f64 / 2.0) as u64)
    }

    /// The bag time being played at `wall` (for /clock).
    pub fn bag_at(&self, wall: Instant) -> u64 {
        let elapsed = wall.saturating_duration_since(self.wall_start).as_nanos() as f64;
        self.bag_start_ns
            .saturating_add((elapsed * self.rate).min(u64::MAX as f64 / 2.0) as u64)
    }
}

/// What a play pass starts from and skips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayWindow {
    /// Seconds into the bag where playing starts.
    pub start_offset_s: f64,
}

impl PlayWindow {
    /// The first log time played, given the bag's first log time.
    pub fn first_played_ns(&self, bag_first_ns: u64) -> u64 {
        let off = (self.start_offset_s.max(0.0) * 1e9) as u64;
        bag_first_ns.saturating_add(off)
    }
}

/// Ticks of a /clock publisher, `hz` per second of wall time.
#[derive(Debug, Clone, Copy)]
pub struct ClockTicks {
    pub period: Duration,
    pub next: Instant,
}

impl ClockTicks {
    pub fn new(hz: f64, first: Instant) -> Option<Self> {
        if !(hz.is_finite() && hz > 0.0) {
            return None;
        }
        Some(ClockTicks {
            period: Duration::from_secs_f64(1.0 / hz),
            next: first,
        })
    }

    /// Advances past `now`; returns whether a tick was due.
    pub fn due(&mut self, now: Instant) -> bool {
        if now < self.next {
            return false;
        }
        while self.next <= now {
            self.next += self.period;
        }
        true
    }
}

/// `/from:=/to` remapping of topic names.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Remaps(pub Vec<(String, String)>);

impl Remaps {
    pub fn parse(rules: &[String]) -> Result<Self, String> {
        let mut out = Vec::new();
        for r in rules {
            let Some((from, to)) = r.split_once(":=") else {
                return Err(format!("remap {r:?} is not FROM:=TO"));
            };
            let (from, to) = (from.trim(), to.trim());
            if !from.starts_with('/') || !to.starts_with('/') || to.len() < 2 {
                return Err(format!(
                    "remap {r:?}: both names must be absolute topic names (/name)"
                ));
            }
            out.push((from.to_string(), to.to_string()));
        }
        Ok(Remaps(out))
    }

    pub fn apply<'a>(&'a self, topic: &'a str) -> &'a str {
        self.0
            .iter()
            .find(|(f, _)| f == topic)
            .map(|(_, t)| t.as_str())
            .unwrap_or(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn original_timing_keeps_gaps() {
        let t0 = Instant::now();
        let c = PlayClock::new(1_000_000_000, t0, 1.0);
        assert_eq!(c.wall_at(1_000_000_000), t0);
        assert_eq!(c.wall_at(1_500_000_000), t0 + Duration::from_millis(500));
        // Earlier than the start: at once.
        assert_eq!(c.wall_at(10), t0);
    }

    #[test]
    fn rate_scales_time() {
        let t0 = Instant::now();
        let fast = PlayClock::new(0, t0, 2.0);
        assert_eq!(fast.wall_at(1_000_000_000), t0 + Duration::from_millis(500));
        let slow = PlayClock::new(0, t0, 0.5);
        assert_eq!(slow.wall_at(1_000_000_000), t0 + Duration::from_secs(2));
        assert_eq!(slow.bag_at(t0 + Duration::from_secs(2)), 1_000_000_000);
        // Nonsense rates play at original speed.
        assert_eq!(PlayClock::new(0, t0, -3.0).rate, 1.0);
        assert_eq!(PlayClock::new(0, t0, f64::NAN).rate, 1.0);
    }

    #[test]
    fn bag_at_inverts_wall_at() {
        let t0 = Instant::now();
        let c = PlayClock::new(7_000, t0, 1.5);
        let w = c.wall_at(3_000_007_000);
        let b = c.bag_at(w);
        assert!((b as i64 - 3_000_007_000i64).abs() < 10, "{b}");
    }

    #[test]
    fn start_offset_skips_the_beginning() {
        let w = PlayWindow {
            start_offset_s: 1.25,
        };
        assert_eq!(w.first_played_ns(10), 1_250_000_010);
        let none = PlayWindow {
            start_offset_s: -1.0,
        };
        assert_eq!(none.first_played_ns(10), 10);
    }

    #[test]
    fn clock_ticks_at_their_rate_and_skip_missed_ones() {
        let t0 = Instant::now();
        let mut k = ClockTicks::new(10.0, t0).unwrap();
        assert!(k.due(t0));
        assert!(!k.due(t0 + Duration::from_millis(50)));
        assert!(k.due(t0 + Duration::from_millis(100)));
        // A long stall gives one tick, not a burst.
        assert!(k.due(t0 + Duration::from_millis(1000)));
        assert!(!k.due(t0 + Duration::from_millis(1000)));
        assert!(ClockTicks::new(0.0, t0).is_none());
    }

    #[test]
    fn remaps_parse_and_apply() {
        let r = Remaps::parse(&["/a:=/b".into(), "/camera/x:=/cam/x".into()]).unwrap();
        assert_eq!(r.apply("/a"), "/b");
        assert_eq!(r.apply("/camera/x"), "/cam/x");
        assert_eq!(r.apply("/c"), "/c");
        assert!(Remaps::parse(&["/a=/b".into()]).is_err());
        assert!(Remaps::parse(&["a:=/b".into()]).is_err());
    }
}
