//! When the arm is still enough for the camera to be registered against it: every joint slower
//! than a threshold (by the joint states' velocities, or by their positions where a message gives
//! none) for a settling time.

use affgrasp_wire::standard::JointState;

/// Watches `/joint_states` for the arm at rest.
#[derive(Debug, Clone)]
pub struct Stillness {
    /// rad/s (m/s for prismatic joints)
    max_speed: f64,
    /// s the arm must have been still before a frame counts
    settle_s: f64,
    /// the newest joint state and the stamp since which every one has been still
    last: Option<JointState>,
    still_since: Option<f64>,
}

impl Stillness {
    pub fn new(max_speed: f64, settle_s: f64) -> Self {
        Stillness {
            max_speed,
            settle_s,
            last: None,
            still_since: None,
        }
    }

    pub fn push(&mut self, js: JointState) {
        let t = js.header.stamp.as_secs_f64();
        let finite = js.position.iter().all(|p| p.is_finite());
        let still = finite
            && if js.velocity.len() == js.position.len() && !js.velocity.is_empty() {
                js.velocity.iter().all(|v| v.abs() <= self.max_speed)
            } else {
                // no velocities: compare with the last positions, over the time between them
                self.last.as_ref().is_some_and(|prev| {
                    let dt = (t - prev.header.stamp.as_secs_f64()).max(1e-3);
                    prev.name == js.name
                        && prev
                            .position
                            .iter()
                            .zip(&js.position)
                            .all(|(a, b)| ((a - b) / dt).abs() <= self.max_speed)
                })
            };
        self.still_since = match (still, self.still_since) {
            (false, _) => None,
            (true, Some(s)) if s <= t => Some(s),
            (true, _) => Some(t),
        };
        self.last = Some(js);
    }

    /// The joint state to register a frame stamped `t` with: the newest, when the arm has been
    /// still from `settle_s` before `t` up to it, and that state is no more than `max_gap_s` from
    /// `t`.
    pub fn still_at(&self, t: f64, max_gap_s: f64) -> Option<&JointState> {
        let last = self.last.as_ref()?;
        let since = self.still_since?;
        let stamp = last.header.stamp.as_secs_f64();
        (since + self.settle_s <= t && (stamp - t).abs() <= max_gap_s).then_some(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_wire::standard::{Header, Time};

    fn js(t: f64, q: f64, v: Option<f64>) -> JointState {
        JointState {
            header: Header {
                stamp: Time::from_secs_f64(t),
                frame_id: String::new(),
            },
            name: vec!["a".into()],
            position: vec![q],
            velocity: v.into_iter().collect(),
            effort: vec![],
        }
    }

    #[test]
    fn a_frame_counts_once_the_arm_has_been_still_for_the_settling_time() {
        let mut s = Stillness::new(0.01, 0.5);
        s.push(js(0.0, 0.0, Some(0.5)));
        assert!(s.still_at(0.0, 0.1).is_none(), "moving");
        for i in 1..=10 {
            s.push(js(0.1 * i as f64, 0.1, Some(0.0)));
        }
        assert!(s.still_at(0.55, 0.6).is_none(), "still only since 0.1 s");
        assert!(s.still_at(1.0, 0.1).is_some());
        assert!(
            s.still_at(2.0, 0.1).is_none(),
            "the newest joint state is 1 s older than the frame"
        );
        s.push(js(1.1, 0.1, Some(0.02)));
        assert!(s.still_at(1.1, 0.1).is_none(), "moving again");
    }

    #[test]
    fn without_velocities_the_positions_tell_and_a_nan_is_never_still() {
        let mut s = Stillness::new(0.01, 0.2);
        s.push(js(0.0, 0.0, None));
        s.push(js(0.1, 0.0, None));
        s.push(js(0.4, 0.0005, None));
        assert!(s.still_at(0.4, 0.1).is_some());
        s.push(js(0.5, 0.1, None));
        assert!(s.still_at(0.5, 0.1).is_none());
        s.push(js(0.6, f64::NAN, Some(0.0)));
        s.push(js(0.9, 0.1, Some(0.0)));
        assert!(s.still_at(0.9, 0.1).is_none(), "still only since 0.9 s");
    }
}
