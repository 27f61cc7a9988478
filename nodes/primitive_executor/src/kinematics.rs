//! Inverse kinematics of the arm chain: damped least squares inside the joint limits, from the
//! current configuration first, then from a few fixed restarts; the solution nearest to the seed
//! wins.

use affgrasp_core::robot::{Chain, JointLimits};
use nalgebra::{DMatrix, DVector, Isometry3, Vector6};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum IkError {
    #[error("no joint configuration within the joint limits reaches the pose (best miss {position_m:.4} m, {angle_deg:.2} deg)")]
    Unreachable { position_m: f64, angle_deg: f64 },
    #[error("the seed has {got} joint values, the chain has {want}")]
    SeedSize { got: usize, want: usize },
}

#[derive(Debug, Clone)]
pub struct IkSolver {
    pub chain: Chain,
    pub limits: Vec<JointLimits>,
    /// metres
    pub position_tolerance: f64,
    /// radians
    pub angle_tolerance: f64,
    pub max_iterations: usize,
    /// Restart configurations tried when the seed does not converge.
    pub restarts: Vec<Vec<f64>>,
}

/// Position and orientation error of `current` against `target`, in the base frame.
pub fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

impl IkSolver {
    pub fn new(chain: Chain) -> Self {
        let limits = chain.limits();
        // Deterministic restarts spread over the joint ranges (fractions of each range).
        let fractions = [0.5, 0.3, 0.7, 0.15, 0.85, 0.4, 0.6];
        let restarts = (0..fractions.len())
            .map(|k| {
                limits
                    .iter()
                    .enumerate()
                    .map(|(i, l)| {
                        let f = fractions[(k + i) % fractions.len()];
                        let (lo, hi) = (
                            l.lower.max(-std::f64::consts::PI),
                            l.upper.min(std::f64::consts::PI),
                        );
                        lo + f * (hi - lo)
                    })
                    .collect()
            })
            .collect();
        IkSolver {
            chain,
            limits,
            position_tolerance: 1e-4,
            angle_tolerance: 1e-3,
            max_iterations: 300,
            restarts,
        }
    }

    fn clamp(&self, q: &mut [f64]) {
        for (v, l) in q.iter_mut().zip(&self.limits) {
            *v = v.clamp(l.lower, l.upper);
        }
    }

    /// One damped-least-squares descent from `seed`. Returns the configuration and its error.
    fn descend(&self, seed: &[f64], target: &Isometry3<f64>) -> (Vec<f64>, f64, f64) {
        let n = seed.len();
        let mut q = seed.to_vec();
        self.clamp(&mut q);
        let mut lambda = 0.05;
        let (mut pos_err, mut ang_err) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..self.max_iterations {
            let (pose, jac) = self.chain.forward_with_jacobian(&q);
            let e = pose_error(&pose, target);
            pos_err = e.fixed_rows::<3>(0).norm();
            ang_err = e.fixed_rows::<3>(3).norm();
            if pos_err < self.position_tolerance && ang_err < self.angle_tolerance {
                break;
            }
            let e = DVector::from_column_slice(e.as_slice());
            let jjt = &jac * jac.transpose() + DMatrix::identity(6, 6) * (lambda * lambda);
            let Some(step) = jjt.lu().solve(&e).map(|y| jac.transpose() * y) else {
                break;
            };
            // Limit the step so the linearisation holds.
            let max = step.amax();
            let scale = if max > 0.3 { 0.3 / max } else { 1.0 };
            let mut next = q.clone();
            for i in 0..n {
                next[i] += step[i] * scale;
            }
            self.clamp(&mut next);
            let (np, _) = self.chain.forward_with_jacobian(&next);
            let ne = pose_error(&np, target);
            if ne.fixed_rows::<3>(0).norm() + 0.2 * ne.fixed_rows::<3>(3).norm()
                < pos_err + 0.2 * ang_err
            {
                q = next;
                lambda = (lambda * 0.7).max(1e-3);
            } else {
                lambda = (lambda * 2.0).min(1.0);
            }
        }
        (q, pos_err, ang_err)
    }

    /// A configuration within the joint limits whose tip pose is `target`, as close to `seed`
    /// as the solutions found allow.
    pub fn solve(&self, target: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, IkError> {
        if seed.len() != self.limits.len() {
            return Err(IkError::SeedSize {
                got: seed.len(),
                want: self.limits.len(),
            });
        }
        let mut best_miss = (f64::INFINITY, f64::INFINITY);
        let mut best: Option<(f64, Vec<f64>)> = None;
        let seeds = std::iter::once(seed.to_vec()).chain(self.restarts.iter().cloned());
        for (k, s) in seeds.enumerate() {
            let (q, pe, ae) = self.descend(&s, target);
            if pe < self.position_tolerance && ae < self.angle_tolerance {
                let dist: f64 = q.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum();
                if best.as_ref().is_none_or(|(d, _)| dist < *d) {
                    best = Some((dist, q));
                }
                // The seed's own solution is the continuous one: take it.
                if k == 0 {
                    break;
                }
            } else if pe + ae < best_miss.0 + best_miss.1 {
                best_miss = (pe, ae);
            }
        }
        best.map(|(_, q)| q).ok_or(IkError::Unreachable {
            position_m: best_miss.0,
            angle_deg: best_miss.1.to_degrees(),
        })
    }
}
