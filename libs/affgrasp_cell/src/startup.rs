//! What a camera-fed node does at start-up: warm its model up, and hold the requests that come
//! before its first camera frames.
//!
//! Right after a launch, a node's camera subscription can match the camera some hundreds of
//! milliseconds after its service does (discovery, or a model warm-up that holds the cores), so a
//! task published at once could reach a node that has no frame yet. [`FirstFrameGate`] holds such
//! requests until the frames are there, or until the start-up wait is over (then they are answered
//! and fail with the node's own "no image" reason).

use std::time::{Duration, Instant};

/// Holds requests until the node's first frames arrive or `wait` after its start is over.
pub struct FirstFrameGate<T> {
    deadline: Instant,
    waiting: Vec<T>,
}

impl<T> FirstFrameGate<T> {
    pub fn new(wait: Duration) -> Self {
        Self::until(Instant::now() + wait)
    }

    fn until(deadline: Instant) -> Self {
        Self {
            deadline,
            waiting: Vec::new(),
        }
    }

    /// Takes the newly arrived `request` (if any) and gives back the requests to answer now, in
    /// their order of arrival: all of them once `frames_ready` or the wait is over, none before.
    pub fn admit(&mut self, request: Option<T>, frames_ready: bool) -> Vec<T> {
        self.admit_at(request, frames_ready, Instant::now())
    }

    fn admit_at(&mut self, request: Option<T>, frames_ready: bool, now: Instant) -> Vec<T> {
        self.waiting.extend(request);
        if frames_ready || now >= self.deadline {
            std::mem::take(&mut self.waiting)
        } else {
            Vec::new()
        }
    }

    /// Requests being held.
    pub fn held(&self) -> usize {
        self.waiting.len()
    }
}

/// Runs a model's warm-up (`crops`: the largest batch it runs; none when 0) and logs what it ran
/// (`what`, as "warmed up on {what}") and how long it took.
pub fn warm_up<E>(
    crops: usize,
    what: &str,
    run: impl FnOnce(usize) -> Result<(), E>,
) -> Result<(), E> {
    if crops == 0 {
        return Ok(());
    }
    let started = Instant::now();
    run(crops)?;
    tracing::info!(
        "warmed up on {what} in {:.0} ms",
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_wait_for_the_first_frames_in_their_order() {
        let t0 = Instant::now();
        let mut gate = FirstFrameGate::until(t0 + Duration::from_secs(10));
        assert!(gate.admit_at(Some(1), false, t0).is_empty());
        assert!(gate.admit_at(None, false, t0).is_empty());
        assert!(gate.admit_at(Some(2), false, t0).is_empty());
        assert_eq!(gate.held(), 2);
        assert_eq!(gate.admit_at(None, true, t0), vec![1, 2]);
        assert_eq!(gate.held(), 0);
        // once the frames are there, a request is answered at once
        assert_eq!(gate.admit_at(Some(3), true, t0), vec![3]);
    }

    #[test]
    fn after_the_wait_requests_are_answered_without_frames() {
        let t0 = Instant::now();
        let mut gate = FirstFrameGate::until(t0 + Duration::from_secs(1));
        assert!(gate.admit_at(Some("a"), false, t0).is_empty());
        let later = t0 + Duration::from_secs(2);
        assert_eq!(gate.admit_at(None, false, later), vec!["a"]);
        // a camera that goes silent later is the node's own error, not a reason to hold
        assert_eq!(gate.admit_at(Some("b"), false, later), vec!["b"]);
    }

    #[test]
    fn warm_up_runs_unless_zero_and_passes_errors_on() {
        let mut ran = None;
        warm_up::<()>(0, "nothing", |n| {
            ran = Some(n);
            Ok(())
        })
        .unwrap();
        assert_eq!(ran, None);
        warm_up::<()>(8, "eight", |n| {
            ran = Some(n);
            Ok(())
        })
        .unwrap();
        assert_eq!(ran, Some(8));
        assert_eq!(warm_up(3, "three", |_| Err("broken")), Err("broken"));
    }
}
