//! When a wait for the next joint state gives up: the rule, with no DDS in it.
//!
//! On wall time, `/joint_states` is silent when no state came for `joint_states_timeout_s`. On
//! sim time, that silence is measured on the cell's clock (`/clock`), as every timer of a ROS node
//! on sim time is: a simulator that stalls (a loaded machine) pauses the arm with its clock, and
//! that is no fault. A clock that stops altogether (the simulator gone) is one: `/clock` silent
//! for `clock_timeout_s` of wall time stops the motion too.

/// Why no joint state came.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Silence {
    /// No joint state for this long, s of the cell's clock: the arm's driver is gone.
    #[error("arm driver lost: /joint_states silent for {0:.1} s")]
    JointStates(f64),
    /// On sim time, `/clock` did not move for this long, s of wall time: the simulator is gone.
    #[error("simulator lost: /clock and /joint_states silent for {0:.1} s of wall time")]
    Clock(f64),
}

/// What is known while waiting for a joint state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waiting {
    /// Wall time since the wait began, s.
    pub waited: f64,
    /// On sim time: how far `/clock` moved since the wait began (s), and the wall time since
    /// it last moved or the wait began, whichever is later (s). None on wall time.
    pub clock: Option<(f64, f64)>,
}

/// The silence that ends the wait, if any.
pub fn silence(w: Waiting, joint_states_timeout: f64, clock_timeout: f64) -> Option<Silence> {
    match w.clock {
        None => {
            (w.waited >= joint_states_timeout).then_some(Silence::JointStates(joint_states_timeout))
        }
        Some((advanced, _)) if advanced >= joint_states_timeout => {
            Some(Silence::JointStates(joint_states_timeout))
        }
        Some((_, quiet)) => (quiet >= clock_timeout).then_some(Silence::Clock(clock_timeout)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_wall_time_the_wait_itself_counts() {
        let w = |waited| Waiting {
            waited,
            clock: None,
        };
        assert_eq!(silence(w(0.9), 1.0, 3.0), None);
        assert_eq!(silence(w(1.0), 1.0, 3.0), Some(Silence::JointStates(1.0)));
    }

    #[test]
    fn on_sim_time_a_stalled_clock_pauses_the_watch_until_it_stops_for_good() {
        let w = |waited, advanced, quiet| Waiting {
            waited,
            clock: Some((advanced, quiet)),
        };
        // the sim ran slowly: 2.5 s of wall time, 0.6 s of sim time, ticking
        assert_eq!(silence(w(2.5, 0.6, 0.1), 1.0, 3.0), None);
        // the clock ran on and the joint states did not come
        assert_eq!(
            silence(w(1.2, 1.0, 0.0), 1.0, 3.0),
            Some(Silence::JointStates(1.0))
        );
        // the clock stopped: a stall, then gone
        assert_eq!(silence(w(2.9, 0.2, 2.9), 1.0, 3.0), None);
        assert_eq!(
            silence(w(3.2, 0.2, 3.0), 1.0, 3.0),
            Some(Silence::Clock(3.0))
        );
        assert_eq!(
            Silence::Clock(3.0).to_string(),
            "simulator lost: /clock and /joint_states silent for 3.0 s of wall time"
        );
    }
}
