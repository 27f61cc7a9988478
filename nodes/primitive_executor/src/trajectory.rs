//! Time-parameterised joint trajectories that respect every limit: joint-space moves with a
//! synchronised trapezoidal velocity profile, straight-line Cartesian moves through IK, and the
//! final check that every trajectory passes before it is sent.

use affgrasp_core::robot::{Chain, JointLimits};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::body::{Body, BodyLimits, HeldTool, ViolationKind};
use crate::kinematics::{IkError, IkSolver};
use crate::scene::Scene;

/// The gate samples the path between two points so that the tcp moves at most this far (m) ...
const SAMPLE_TRAVEL: f64 = 0.005;
/// ... and no joint more than this (rad) from one sample to the next.
const SAMPLE_TURN: f64 = 0.01;

/// Box the tool-centre point must stay in, in the base frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl Workspace {
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// The limits a motion is planned within.
#[derive(Debug, Clone)]
pub struct MotionLimits {
    pub joints: Vec<JointLimits>,
    /// Fraction of the URDF velocity limits that planning uses (0, 1].
    pub velocity_scale: f64,
    /// rad/s^2 for every joint: what joint-space moves are planned with
    pub acceleration: f64,
    /// rad/s^2 for every joint: what the gate lets through (the arm's hardware bound)
    pub max_acceleration: f64,
    pub workspace: Workspace,
    /// the arm's and gripper's collision shapes, checked against the table and the cell's box
    pub body: Body,
    pub body_limits: BodyLimits,
    /// the tool the gripper holds, checked with them
    pub held: Option<HeldTool>,
    /// what the depth camera saw around the arm, which every part keeps clear of
    pub scene: Option<Scene>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPoint {
    /// seconds from the start of the trajectory
    pub time: f64,
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub points: Vec<TrajectoryPoint>,
}

impl Trajectory {
    pub fn duration(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time)
    }
    pub fn last_positions(&self) -> Option<&[f64]> {
        self.points.last().map(|p| p.positions.as_slice())
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum PlanError {
    #[error("joint `{joint}` would go to {value:.4}, outside its limits [{lower:.4}, {upper:.4}]")]
    JointLimit {
        joint: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("joint `{joint}` would move at {speed:.3}, over its limit {limit:.3} (between t={t0:.3} s and t={t1:.3} s)")]
    VelocityLimit {
        joint: String,
        speed: f64,
        limit: f64,
        t0: f64,
        t1: f64,
    },
    #[error("joint `{joint}` would accelerate at {acceleration:.2} rad/s², over the limit {limit:.2} (at t={t:.3} s)")]
    AccelerationLimit {
        joint: String,
        acceleration: f64,
        limit: f64,
        t: f64,
    },
    #[error("the tool-centre point would leave the workspace at ({x:.3}, {y:.3}, {z:.3}) m")]
    Workspace { x: f64, y: f64, z: f64 },
    #[error("{part} would come down to z = {z:.3} m, below {floor:.3} m (the table top plus its clearance) (between t={t0:.3} s and t={t1:.3} s)")]
    BelowTable {
        part: String,
        z: f64,
        floor: f64,
        t0: f64,
        t1: f64,
    },
    #[error("{part} would leave the cell's box at ({x:.3}, {y:.3}, {z:.3}) m (between t={t0:.3} s and t={t1:.3} s)")]
    OutsideCell {
        part: String,
        x: f64,
        y: f64,
        z: f64,
        t0: f64,
        t1: f64,
    },
    #[error("{part} would come within {margin:.3} m of an obstacle the camera saw, its top at ({top_x:.3}, {top_y:.3}, {top_z:.3}) m, reaching down to z = {z:.3} m (between t={t0:.3} s and t={t1:.3} s)")]
    HitsScene {
        part: String,
        z: f64,
        top_x: f64,
        top_y: f64,
        top_z: f64,
        margin: f64,
        t0: f64,
        t1: f64,
    },
    #[error("inverse kinematics: {0}")]
    Ik(#[from] IkError),
    #[error("the straight-line path needs a joint jump of {jump:.3} rad at {fraction:.0}% of the way (a singularity or a wrist flip)")]
    Discontinuous { jump: f64, fraction: f64 },
    #[error("the trajectory is malformed: {0}")]
    Malformed(String),
}

/// Trapezoidal (or triangular) profile of one scalar move of length `d` with speed `v` and
/// acceleration `a`: (total time, position fraction at time t).
fn trapezoid_time(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    if d < v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

/// Position along [0, 1] and its rate at time t of a trapezoidal profile of duration `t_total`
/// with acceleration phases of `t_acc` each.
fn profile(t: f64, t_total: f64, t_acc: f64) -> (f64, f64) {
    if t_total <= 0.0 {
        return (1.0, 0.0);
    }
    let v = 1.0 / (t_total - t_acc); // peak rate of the unit move
    let a = v / t_acc;
    if t <= t_acc {
        (0.5 * a * t * t, a * t)
    } else if t <= t_total - t_acc {
        (0.5 * a * t_acc * t_acc + v * (t - t_acc), v)
    } else {
        let r = t_total - t;
        (1.0 - 0.5 * a * r * r, a * r)
    }
}

/// A point-to-point joint move, all joints starting and stopping together, sampled every `dt`.
pub fn joint_move(q0: &[f64], q1: &[f64], limits: &MotionLimits, dt: f64) -> Trajectory {
    let n = q0.len();
    // The slowest joint sets the time; the others are scaled into the same profile.
    let mut t_total: f64 = 0.0;
    for i in 0..n {
        let d = (q1[i] - q0[i]).abs();
        let v = limits.joints[i].velocity * limits.velocity_scale;
        t_total = t_total.max(trapezoid_time(d, v, limits.acceleration));
    }
    if t_total <= 0.0 {
        return Trajectory {
            points: vec![TrajectoryPoint {
                time: 0.0,
                positions: q1.to_vec(),
                velocities: vec![0.0; n],
            }],
        };
    }
    // Acceleration phase: the shortest that keeps every joint's acceleration within the limit
    // (ta (T - ta) >= d / a); the slowest joint then also peaks exactly at its speed limit.
    let mut t_acc: f64 = 0.0;
    for i in 0..n {
        let d = (q1[i] - q0[i]).abs();
        let disc = (t_total * t_total - 4.0 * d / limits.acceleration).max(0.0);
        t_acc = t_acc.max((t_total - disc.sqrt()) / 2.0);
    }
    let t_acc = t_acc.clamp(1e-3, t_total / 2.0);
    let steps = (t_total / dt).ceil().max(1.0) as usize;
    let points = (1..=steps)
        .map(|k| {
            let t = t_total * k as f64 / steps as f64;
            let (s, ds) = profile(t, t_total, t_acc);
            TrajectoryPoint {
                time: t,
                positions: (0..n).map(|i| q0[i] + (q1[i] - q0[i]) * s).collect(),
                velocities: (0..n).map(|i| (q1[i] - q0[i]) * ds).collect(),
            }
        })
        .collect();
    Trajectory { points }
}

/// A straight line of the tip from its pose at `q0` to `target` at Cartesian `speed` (m/s, with
/// the orientation slerped along), solved by IK every `step` metres, then slowed wherever a joint
/// would exceed its velocity limit.
pub fn cartesian_move(
    ik: &IkSolver,
    q0: &[f64],
    target: &Isometry3<f64>,
    speed: f64,
    step: f64,
    limits: &MotionLimits,
) -> Result<Trajectory, PlanError> {
    let start = ik.chain.forward(q0);
    let dist = (target.translation.vector - start.translation.vector).norm();
    let angle = (target.rotation * start.rotation.inverse()).angle();
    let pose_at = |s: f64| {
        let p = start.translation.vector.lerp(&target.translation.vector, s);
        Isometry3::from_parts(p.into(), start.rotation.slerp(&target.rotation, s))
    };
    path_move(ik, q0, pose_at, (dist, angle), speed, step, limits)
}

/// A turn by `angle` (rad, right-handed) about the line through `pivot` along `axis`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    pub pivot: Point3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub angle: f64,
}

impl Turn {
    /// `pose` turned by the fraction `s` of the turn.
    pub fn apply(&self, pose: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
        Translation3::from(self.pivot.coords)
            * UnitQuaternion::from_axis_angle(&self.axis, self.angle * s)
            * Translation3::from(-self.pivot.coords)
            * pose
    }
}

/// The tip's pose at `q0` carried through `turn`, the tip on the arc about its line, at
/// Cartesian `speed` as [`cartesian_move`]: a tool turned about an edge that rests on a surface.
pub fn arc_move(
    ik: &IkSolver,
    q0: &[f64],
    turn: &Turn,
    speed: f64,
    step: f64,
    limits: &MotionLimits,
) -> Result<Trajectory, PlanError> {
    let start = ik.chain.forward(q0);
    let radius = (start.translation.vector - turn.pivot.coords)
        .cross(&turn.axis)
        .norm();
    let angle = turn.angle.abs();
    let pose_at = |s: f64| turn.apply(&start, s);
    path_move(
        ik,
        q0,
        pose_at,
        (radius * angle, angle),
        speed,
        step,
        limits,
    )
}

/// The tip along `pose_at(s)`, s from 0 (its pose at `q0`) to 1, a path `length` m long that
/// turns it by `turn` rad: solved by IK every `step` metres and every ~3 degrees, timed at
/// Cartesian `speed` with a gentle ramp at both ends, and slowed wherever a joint would exceed
/// its velocity limit.
fn path_move(
    ik: &IkSolver,
    q0: &[f64],
    pose_at: impl Fn(f64) -> Isometry3<f64>,
    (length, turn): (f64, f64),
    speed: f64,
    step: f64,
    limits: &MotionLimits,
) -> Result<Trajectory, PlanError> {
    let n = ((length / step).ceil() as usize)
        .max((turn / 0.05).ceil() as usize)
        .max(1);
    let mut qs = vec![q0.to_vec()];
    for k in 1..=n {
        let s = k as f64 / n as f64;
        let prev = &qs[k - 1];
        let q = ik.solve(&pose_at(s), prev)?;
        let jump = q
            .iter()
            .zip(prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > 0.25 {
            return Err(PlanError::Discontinuous {
                jump,
                fraction: 100.0 * s,
            });
        }
        qs.push(q);
    }
    // Segment times from the Cartesian speed, stretched to the joint velocity limits, with a
    // gentle ramp at both ends (quarter speed on the first and last 10% of the path).
    let seg_len = (length / n as f64).max(turn / n as f64 * 0.1);
    let mut times = vec![0.0];
    for k in 1..=n {
        let s = (k as f64 - 0.5) / n as f64;
        let ramp = (s.min(1.0 - s) / 0.1).clamp(0.25, 1.0);
        let mut dt = seg_len / (speed * ramp);
        for (i, l) in limits.joints.iter().enumerate() {
            let dq = (qs[k][i] - qs[k - 1][i]).abs();
            dt = dt.max(dq / (l.velocity * limits.velocity_scale));
        }
        times.push(times[k - 1] + dt.max(1e-3));
    }
    let nj = q0.len();
    let points = (1..=n)
        .map(|k| {
            let velocities = if k == n {
                vec![0.0; nj]
            } else {
                (0..nj)
                    .map(|i| (qs[k + 1][i] - qs[k - 1][i]) / (times[k + 1] - times[k - 1]))
                    .collect()
            };
            TrajectoryPoint {
                time: times[k],
                positions: qs[k].clone(),
                velocities,
            }
        })
        .collect();
    Ok(Trajectory { points })
}

/// The start may be this much closer to an obstacle than the margin a move that starts within
/// it keeps, m: what inverse kinematics and sampling move a part sideways on a straight line.
pub const ESCAPE_TOLERANCE: f64 = 0.001;

/// For the arm at `start` (its link poses) within `scene`'s margin of an obstacle but clear of
/// it: the scene with the margin the start keeps, less [`ESCAPE_TOLERANCE`], that a move checks
/// against until it is clear by the whole margin. None when the start is clear by the whole
/// margin, or overlaps what the camera saw, or breaks another limit.
fn escape_scene(scene: &Scene, start: &[Isometry3<f64>], limits: &MotionLimits) -> Option<Scene> {
    let with_margin = |margin: f64| Scene {
        margin,
        ..scene.clone()
    };
    let hits = |margin: f64| {
        let held = limits.held.as_ref();
        limits
            .body
            .violation(start, held, &limits.body_limits, Some(&with_margin(margin)))
    };
    match hits(scene.margin)?.kind {
        ViolationKind::HitsScene { .. } if hits(0.0).is_none() => {}
        _ => return None,
    }
    // the largest margin the start keeps, by bisection to 1/1024 of the whole
    let (mut clear, mut hit) = (0.0, scene.margin);
    for _ in 0..10 {
        let mid = (clear + hit) / 2.0;
        if hits(mid).is_none() {
            clear = mid;
        } else {
            hit = mid;
        }
    }
    Some(with_margin((clear - ESCAPE_TOLERANCE).max(0.0)))
}

/// The gate every trajectory passes before it is sent: positions in the joint limits, speeds
/// between points within the URDF velocity limits, the change of speed from one segment to the
/// next within `max_acceleration` (the arm starts at rest), the tool-centre point inside the
/// workspace, and every collision shape of the arm and gripper, and the held tool, above the
/// table by its clearance and inside the cell's box (checked at every point and in between at
/// least every 5 mm of the tcp and 0.01 rad of every joint), and clear of the scene by its
/// margin. `q_start` is where the arm is now: a move that starts within the margin of an obstacle
/// keeps the margin it starts with ([`escape_scene`]) until it is clear by the whole margin.
pub fn check(
    traj: &Trajectory,
    q_start: &[f64],
    chain: &Chain,
    limits: &MotionLimits,
) -> Result<(), PlanError> {
    let names = chain.joint_names();
    let n = names.len();
    if q_start.len() != n {
        return Err(PlanError::Malformed(format!(
            "start has {} joint values, the arm has {n}",
            q_start.len()
        )));
    }
    // The arm is where it is: a move that starts within the scene's margin of an obstacle (a
    // lifted tool beside a tall bottle) may get out of it, coming no closer than it starts.
    let mut escape = limits
        .scene
        .as_ref()
        .and_then(|s| escape_scene(s, &chain.link_poses(q_start), limits));
    let mut prev_t = 0.0;
    let mut prev_q = q_start.to_vec();
    let mut prev_v = vec![0.0; n];
    for p in &traj.points {
        if p.positions.len() != n || !p.positions.iter().all(|v| v.is_finite()) {
            return Err(PlanError::Malformed(
                "a point has the wrong number of values or a non-finite one".into(),
            ));
        }
        if p.time <= prev_t && !(prev_t == 0.0 && p.time == 0.0 && prev_q == p.positions) {
            return Err(PlanError::Malformed(format!(
                "time does not increase at t={:.3} s",
                p.time
            )));
        }
        for i in 0..n {
            let l = &limits.joints[i];
            let v = p.positions[i];
            if v < l.lower || v > l.upper {
                return Err(PlanError::JointLimit {
                    joint: names[i].clone(),
                    value: v,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            let dt = p.time - prev_t;
            if dt > 0.0 {
                let velocity = (v - prev_q[i]) / dt;
                let speed = velocity.abs();
                if speed > l.velocity * (1.0 + 1e-9) {
                    return Err(PlanError::VelocityLimit {
                        joint: names[i].clone(),
                        speed,
                        limit: l.velocity,
                        t0: prev_t,
                        t1: p.time,
                    });
                }
                let acceleration = (velocity - prev_v[i]).abs() / dt;
                if acceleration > limits.max_acceleration * (1.0 + 1e-9) {
                    return Err(PlanError::AccelerationLimit {
                        joint: names[i].clone(),
                        acceleration,
                        limit: limits.max_acceleration,
                        t: p.time,
                    });
                }
                prev_v[i] = velocity;
            }
        }
        let a = chain.forward(&prev_q).translation.vector;
        let b = chain.forward(&p.positions).translation.vector;
        let turn = (0..n)
            .map(|i| (p.positions[i] - prev_q[i]).abs())
            .fold(0.0, f64::max);
        let samples = (((b - a).norm() / SAMPLE_TRAVEL).ceil() as usize)
            .max((turn / SAMPLE_TURN).ceil() as usize)
            .max(1);
        for k in 1..=samples {
            let s = k as f64 / samples as f64;
            let q: Vec<f64> = (0..n)
                .map(|i| prev_q[i] + (p.positions[i] - prev_q[i]) * s)
                .collect();
            let poses = chain.link_poses(&q);
            let tcp = poses
                .last()
                .map_or(Point3::origin(), |t| t.translation.vector.into());
            if !limits.workspace.contains(&tcp) {
                return Err(PlanError::Workspace {
                    x: tcp.x,
                    y: tcp.y,
                    z: tcp.z,
                });
            }
            let violation = |scene: Option<&Scene>| {
                let v =
                    limits
                        .body
                        .violation(&poses, limits.held.as_ref(), &limits.body_limits, scene);
                v.map(|v| (v, scene.map_or(0.0, |s| s.margin)))
            };
            let mut found = violation(limits.scene.as_ref());
            if found.is_none() {
                escape = None;
            } else if escape.is_some() {
                found = violation(escape.as_ref());
            }
            if let Some((v, margin)) = found {
                let (t0, t1) = (prev_t, p.time);
                return Err(match v.kind {
                    ViolationKind::BelowTable { z, floor } => PlanError::BelowTable {
                        part: v.part,
                        z,
                        floor,
                        t0,
                        t1,
                    },
                    ViolationKind::OutsideCell { at } => PlanError::OutsideCell {
                        part: v.part,
                        x: at.x,
                        y: at.y,
                        z: at.z,
                        t0,
                        t1,
                    },
                    ViolationKind::HitsScene { at, top } => PlanError::HitsScene {
                        part: v.part,
                        z: at.z,
                        top_x: top.x,
                        top_y: top.y,
                        top_z: top.z,
                        margin,
                        t0,
                        t1,
                    },
                });
            }
        }
        prev_t = p.time;
        prev_q = p.positions.clone();
    }
    Ok(())
}
