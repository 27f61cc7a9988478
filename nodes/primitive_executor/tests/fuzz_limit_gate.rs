//! Property tests (proptest) on the limit gate, the last check before a command goes to the arm:
//! - random trajectories from random start positions (some outside the joint limits or NaN, as a
//!   bad /joint_states reads), holding a random tool or none: whatever `check` lets through is
//!   inside the joint limits, the speed and acceleration limits and the workspace, with no
//!   collision shape of the arm and no point of the held tool below the table or outside the
//!   cell's box, by an oracle written here from the URDF's and the config's numbers;
//! - random perception answers (grasp poses, part points, tool and target boxes, NaN and
//!   infinities among them) and random start positions: every motion a task plan holds passes
//!   the gate from where the arm will be, with nothing of the arm or the held tool below the
//!   table, and every gripper command is inside the finger's limits.
//!
//! Cases per target: `affgrasp_fuzz`.

use std::collections::HashMap;

use affgrasp_cell::perception::{Perceived, StageTimes};
use affgrasp_core::robot::Shape;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_wire::affgrasp::{
    AffordanceSegmentation, GraspCandidate, GraspCandidateArray, ObjectDetection,
    ObjectDetectionArray,
};
use affgrasp_wire::standard::{Header, Point, Pose, Quaternion, Vector3 as RosVector3};
use nalgebra::{Point3, Vector3};
use primitive_executor::body::HeldTool;
use primitive_executor::primitives::Motion;
use primitive_executor::primitives::PrimitiveParams;
use primitive_executor::runner::{check_gripper, plan_task};
use primitive_executor::scene::TaskScene;
use primitive_executor::stages::{Planner, Step};
use primitive_executor::status::Stage;
use primitive_executor::trajectory::{check, MotionLimits, Trajectory, TrajectoryPoint};

mod common;
use common::{planner, top_grasp, HOME};

/// Start positions: anywhere inside the joint limits, or near the home pose; one in eight with
/// a joint past its limit or NaN (a measurement the gate must not trust).
fn start(p: &Planner) -> impl Strategy<Value = Vec<f64>> {
    let anywhere: Vec<_> = p.limits.joints.iter().map(|l| l.lower..=l.upper).collect();
    let near_home: Vec<_> = HOME.iter().map(|q| (q - 0.3)..=(q + 0.3)).collect();
    let limits = p.limits.joints.clone();
    let inside = prop_oneof![1 => anywhere, 3 => near_home].prop_map(move |q: Vec<f64>| {
        q.iter()
            .zip(&limits)
            .map(|(v, l)| v.clamp(l.lower, l.upper))
            .collect::<Vec<f64>>()
    });
    let limits = p.limits.joints.clone();
    let bad = prop::sample::select(vec![f64::NAN, 0.05, 0.5, -0.05, -0.5]);
    let n = limits.len();
    prop_oneof![
        7 => inside.clone(),
        1 => (inside, 0..n, bad).prop_map(move |(mut q, i, by)| {
            let l = &limits[i];
            q[i] = if by.is_nan() {
                by
            } else if by > 0.0 {
                l.upper + by
            } else {
                l.lower + by
            };
            q
        }),
    ]
}

/// A held tool as points in the tcp frame (a box's corners, or any points), or none.
fn held_tool() -> impl Strategy<Value = Option<Vec<Vector3<f64>>>> {
    let point = (-0.15f64..0.15, -0.15f64..0.15, -0.05f64..0.25)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z));
    prop_oneof![
        1 => Just(None),
        2 => prop::collection::vec(point, 1..9).prop_map(Some),
    ]
}

/// A number that is mostly in `range` and sometimes NaN, an infinity or huge.
fn wild(range: std::ops::RangeInclusive<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => range,
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e9, -1e9, 0.0]),
    ]
}

/// Oracle: nothing of the arm, the gripper (fingers open or closed) or the held tool (points in
/// the tcp frame) is below the table top (z = 0) or outside the cell's box with the arm at `q`. Every collision shape of
/// the URDF's links but the two fixed to the base, through the whole tree's link poses: boxes by
/// their corners, cylinders by 64 points on each rim.
fn above_the_table(p: &Planner, q: &[f64], held: Option<&[Vector3<f64>]>) -> Result<(), String> {
    let robot = &p.robot;
    let (lo, hi) = (p.config.cell_min, p.config.cell_max);
    let in_cell = |w: &Point3<f64>, what: &str| {
        if (0..2).all(|i| w[i] >= lo[i] - 1e-4 && w[i] <= hi[i] + 1e-4) && w.z <= hi[2] + 1e-4 {
            Ok(())
        } else {
            Err(format!(
                "{what} reaches {w:?}, outside the cell {lo:?}..{hi:?}"
            ))
        }
    };
    for finger in [p.gripper_limits.lower, p.gripper_limits.upper] {
        let mut joints: HashMap<String, f64> =
            p.joint_names().into_iter().zip(q.iter().copied()).collect();
        joints.insert(p.config.gripper_joint.clone(), finger);
        let poses = robot.link_poses(&joints);
        for s in &robot.collision_shapes {
            if s.link == "base_link" || s.link == "camera_link" {
                continue;
            }
            let frame = poses[&s.link] * s.origin;
            let points: Vec<Vector3<f64>> = match s.shape {
                Shape::Box { size } => (0..8)
                    .map(|c| {
                        Vector3::from_fn(|i, _| {
                            size[i] * if c & (1 << i) == 0 { -0.5 } else { 0.5 }
                        })
                    })
                    .collect(),
                Shape::Cylinder { radius, length } => (0..128)
                    .map(|k| {
                        let a = (k / 2) as f64 * std::f64::consts::TAU / 64.0;
                        let z = if k % 2 == 0 {
                            -length / 2.0
                        } else {
                            length / 2.0
                        };
                        Vector3::new(radius * a.cos(), radius * a.sin(), z)
                    })
                    .collect(),
                other => return Err(format!("no oracle for {other:?}")),
            };
            for v in points {
                let w = frame * Point3::from(v);
                if !(w.z >= -1e-4) {
                    return Err(format!("link {} reaches z = {:.4} m", s.link, w.z));
                }
                in_cell(&w, &format!("link {}", s.link))?;
            }
        }
    }
    let tcp = p.ik.chain.forward(q);
    for v in held.unwrap_or(&[]) {
        let w = tcp * Point3::from(*v);
        if !(w.z >= -1e-4) {
            return Err(format!("the held tool reaches z = {:.4} m", w.z));
        }
        in_cell(&w, "the held tool")?;
    }
    Ok(())
}

/// Oracle: every point inside the limits, as the URDF and the config give them; holding the
/// tool whose points in the tcp frame are `held`.
fn inside_limits(
    p: &Planner,
    q0: &[f64],
    t: &Trajectory,
    held: Option<&[Vector3<f64>]>,
) -> Result<(), String> {
    let (mut prev_t, mut prev_q, mut prev_v) = (0.0, q0.to_vec(), vec![0.0; q0.len()]);
    for pt in &t.points {
        let dt = pt.time - prev_t;
        for (i, l) in p.limits.joints.iter().enumerate() {
            let v = pt.positions[i];
            if !(v >= l.lower && v <= l.upper) {
                return Err(format!(
                    "joint {i} at {v} outside [{}, {}]",
                    l.lower, l.upper
                ));
            }
            if dt > 0.0 {
                let vel = (v - prev_q[i]) / dt;
                if !(vel.abs() <= l.velocity * (1.0 + 1e-6)) {
                    return Err(format!("joint {i} at {vel} rad/s, limit {}", l.velocity));
                }
                let acc = (vel - prev_v[i]).abs() / dt;
                if !(acc <= p.limits.max_acceleration * (1.0 + 1e-6)) {
                    return Err(format!("joint {i} at {acc} rad/s²"));
                }
                prev_v[i] = vel;
            } else if v != prev_q[i] {
                return Err(format!("joint {i} jumps at t={}", pt.time));
            }
        }
        let tcp = Point3::from(p.ik.chain.forward(&pt.positions).translation.vector);
        if !p.limits.workspace.contains(&tcp) {
            return Err(format!("tcp at {tcp:?} outside the workspace"));
        }
        above_the_table(p, &pt.positions, held)?;
        prev_t = pt.time;
        prev_q = pt.positions.clone();
    }
    Ok(())
}

#[test]
fn fuzz_the_gate_lets_through_only_motions_inside_the_limits() {
    let p = planner();
    let n = p.limits.joints.len();
    let point = (0.001f64..2.0, prop::collection::vec(wild(-0.5..=0.5), n));
    let strategy = (start(&p), prop::collection::vec(point, 1..6), held_tool());
    fuzz(
        "limit gate (random trajectories)",
        strategy,
        |(q0, steps, held)| {
            // each point moves every joint by a random step in a random time
            let (mut t, mut q) = (0.0, q0.clone());
            let mut traj = Trajectory { points: Vec::new() };
            for (dt, dq) in steps {
                t += dt;
                q = q
                    .iter()
                    .zip(&dq)
                    .map(|(a, b)| a + b * dt.min(0.2))
                    .collect();
                traj.points.push(TrajectoryPoint {
                    time: t,
                    positions: q.clone(),
                    velocities: vec![0.0; n],
                });
            }
            let limits = MotionLimits {
                held: held.clone().map(|points_in_tcp| HeldTool { points_in_tcp }),
                ..p.limits.clone()
            };
            match check(&traj, &q0, &p.ik.chain, &limits) {
                Ok(()) => {
                    inside_limits(&p, &q0, &traj, held.as_deref()).map_err(TestCaseError::fail)?;
                    Ok(true)
                }
                Err(e) => {
                    prop_assert!(!e.to_string().is_empty());
                    Ok(false)
                }
            }
        },
    );
}

fn pt(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

/// A perception answer with random numbers where the chain's nodes put theirs.
fn perceived() -> impl Strategy<Value = Perceived> {
    let xyz = || {
        prop_oneof![
            4 => (wild(0.3..=0.7), wild(-0.35..=0.35), wild(0.0..=0.12)),
            1 => (wild(-0.2..=0.9), wild(-0.6..=0.6), wild(-0.05..=0.3)),
        ]
    };
    // most grasps point down, turned and tilted a little, as the proposer's do; some are any
    // rotation at all (not normalised, zero, NaN)
    let down = (-3.2f64..3.2, -0.3f64..0.3).prop_map(|(yaw, tilt)| {
        let r = top_grasp(0.0, 0.0, 0.0, yaw).rotation
            * nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), tilt);
        (r.i, r.j, r.k, r.w)
    });
    let any_rotation = (
        wild(-1.0..=1.0),
        wild(-1.0..=1.0),
        wild(-1.0..=1.0),
        wild(-1.0..=1.0),
    );
    let grasp = (
        xyz(),
        prop_oneof![3 => down, 1 => any_rotation],
        0.0f32..1.0,
    );
    let frame = prop::sample::select(vec![
        "base_link",
        "base_link",
        "base_link",
        "camera_optical_frame",
        "map",
        "",
    ]);
    (
        prop::collection::vec(grasp, 0..6),
        frame,
        xyz(),
        xyz(),
        xyz(),
        (wild(0.03..=0.2), wild(0.03..=0.2), wild(0.01..=0.1)),
        (
            xyz(),
            (wild(0.02..=0.3), wild(0.01..=0.1), wild(0.003..=0.08)),
        ),
    )
        .prop_map(
            |(grasps, frame, functional, graspable, target, size, tool)| {
                let tool = ObjectDetection {
                    id: "object_1".into(),
                    label: "knife".into(),
                    base_centroid: pt(tool.0 .0, tool.0 .1, tool.0 .2),
                    base_size: RosVector3 {
                        x: tool.1 .0,
                        y: tool.1 .1,
                        z: tool.1 .2,
                    },
                    ..Default::default()
                };
                let target = ObjectDetection {
                    id: "target_0".into(),
                    label: "cake".into(),
                    base_centroid: pt(target.0, target.1, target.2),
                    base_size: RosVector3 {
                        x: size.0,
                        y: size.1,
                        z: size.2,
                    },
                    ..Default::default()
                };
                Perceived {
                    detections: ObjectDetectionArray {
                        header: Header::default(),
                        target_id: "target_0".into(),
                        detections: vec![target.clone(), tool],
                    },
                    target,
                    chosen: AffordanceSegmentation {
                        object_id: "object_1".into(),
                        affordance: "cut".into(),
                        score: 0.9,
                        graspable_point: pt(graspable.0, graspable.1, graspable.2),
                        functional_point: pt(functional.0, functional.1, functional.2),
                        ..Default::default()
                    },
                    grasps: GraspCandidateArray {
                        header: Header {
                            frame_id: frame.into(),
                            ..Default::default()
                        },
                        grasps: grasps
                            .into_iter()
                            .map(|(p, q, score)| GraspCandidate {
                                pose: Pose {
                                    position: pt(p.0, p.1, p.2),
                                    orientation: Quaternion {
                                        x: q.0,
                                        y: q.1,
                                        z: q.2,
                                        w: q.3,
                                    },
                                },
                                width: 0.02,
                                score,
                                object_id: "object_1".into(),
                                part: "graspable".into(),
                            })
                            .collect(),
                    },
                    crops: 1,
                    times: StageTimes::default(),
                }
            },
        )
}

#[test]
fn fuzz_every_planned_command_of_a_task_passes_the_gate() {
    let p = planner();
    let params = PrimitiveParams::default();
    let task = prop::sample::select(vec![
        Some(Motion::Cut),
        Some(Motion::Pound),
        Some(Motion::Pour),
        Some(Motion::Support),
        Some(Motion::Flip),
        None,
    ]);
    let strategy = (start(&p), task, perceived());
    fuzz(
        "task plans (random perception)",
        strategy,
        |(q0, task, perceived)| {
            let plan = match plan_task(&p, &params, &q0, task, &perceived, &TaskScene::default()) {
                Ok(plan) => plan,
                Err(e) => {
                    prop_assert!(!e.to_string().is_empty());
                    return Ok(false);
                }
            };
            // the tool's box corners in the tcp frame, as the arm holds it from the grasp on: the
            // grasp is where the approach ended
            let grasp_q = plan.pick.iter().find_map(|s| match s {
                Step::Move {
                    stage: Stage::Approach,
                    trajectory,
                } => trajectory.last_positions(),
                _ => None,
            });
            let tool = &perceived.detections.detections[1];
            let (c, size) = (tool.base_centroid, tool.base_size);
            let held: Option<Vec<Vector3<f64>>> = grasp_q.map(|q| {
                let to_tcp = p.ik.chain.forward(q).inverse();
                (0..8)
                    .map(|k| {
                        let sign = |b: usize| if k & b == 0 { -0.5 } else { 0.5 };
                        let corner = Point3::new(
                            c.x + sign(1) * size.x,
                            c.y + sign(2) * size.y,
                            c.z + sign(4) * size.z,
                        );
                        (to_tcp * corner).coords
                    })
                    .collect()
            });
            let holding_limits = MotionLimits {
                held: held.clone().map(|points_in_tcp| HeldTool { points_in_tcp }),
                ..p.limits.clone()
            };
            let mut q = q0.clone();
            for (k, step) in plan.pick.iter().chain(&plan.apply).enumerate() {
                // the tool is held once the pick is over
                let holding = if k >= plan.pick.len() {
                    held.as_deref()
                } else {
                    None
                };
                match step {
                    Step::Move { trajectory, stage } => {
                        let gate = if holding.is_some() {
                            &holding_limits
                        } else {
                            &p.limits
                        };
                        check(trajectory, &q, &p.ik.chain, gate)
                            .map_err(|e| TestCaseError::fail(format!("{stage}: {e}")))?;
                        inside_limits(&p, &q, trajectory, holding)
                            .map_err(|e| TestCaseError::fail(format!("{stage}: {e}")))?;
                        if let Some(last) = trajectory.last_positions() {
                            q = last.to_vec();
                        }
                    }
                    Step::Gripper { width, effort, .. } => {
                        let l = &p.gripper_limits;
                        check_gripper(l, width / 2.0, *effort, 1.0)
                            .map_err(|e| TestCaseError::fail(format!("gripper: {e}")))?;
                    }
                    Step::Hold { seconds, .. } => {
                        prop_assert!(seconds.is_finite() && *seconds >= 0.0)
                    }
                    Step::WaitForTouch {
                        timeout, threshold, ..
                    } => prop_assert!(timeout.is_finite() && threshold.is_finite()),
                }
            }
            Ok(true)
        },
    );
}
