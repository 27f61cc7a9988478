//! The executor's algorithm without DDS: IK, trajectories and the limit gate, on the cell URDF.

use std::f64::consts::PI;

use nalgebra::Isometry3;
use primitive_executor::kinematics::pose_error;
use primitive_executor::stages::{RefusedGoal, Step};
use primitive_executor::status::Stage;
use primitive_executor::trajectory::{check, joint_move, PlanError, Trajectory, TrajectoryPoint};
use rand::{Rng, SeedableRng};

mod common;
use common::{planner, top_grasp, HOME};

#[test]
fn ik_recovers_random_reachable_poses_within_limits() {
    let p = planner();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let limits = p.ik.limits.clone();
    let mut solved = 0;
    for _ in 0..100 {
        let q: Vec<f64> = limits
            .iter()
            .map(|l| rng.random_range(l.lower * 0.9..l.upper * 0.9))
            .collect();
        let target = p.ik.chain.forward(&q);
        // Seed near, not at, the answer.
        let seed: Vec<f64> = q.iter().map(|v| v + rng.random_range(-0.3..0.3)).collect();
        if let Ok(sol) = p.ik.solve(&target, &seed) {
            let e = pose_error(&p.ik.chain.forward(&sol), &target);
            assert!(e.fixed_rows::<3>(0).norm() < 2e-4 && e.fixed_rows::<3>(3).norm() < 2e-3);
            for (v, l) in sol.iter().zip(&limits) {
                assert!(*v >= l.lower && *v <= l.upper);
            }
            solved += 1;
        }
    }
    assert!(solved >= 95, "IK solved only {solved}/100 reachable poses");
}

#[test]
fn joint_moves_respect_velocity_and_acceleration_limits() {
    let p = planner();
    let q0 = HOME.to_vec();
    let q1 = vec![1.2, -0.3, 1.0, 0.5, 0.8, -1.0];
    let t = joint_move(&q0, &q1, &p.limits, 0.02);
    check(&t, &q0, &p.ik.chain, &p.limits).unwrap();
    let last = t.points.last().unwrap();
    assert_eq!(last.positions, q1);
    for pt in &t.points {
        for (i, v) in pt.velocities.iter().enumerate() {
            assert!(
                v.abs() <= p.limits.joints[i].velocity * p.limits.velocity_scale * 1.001,
                "joint {i} at {v}"
            );
        }
    }
    // the sampled profile's accelerations (finite differences) stay at the planned one
    let mut prev = (0.0, q0.clone(), vec![0.0; 6]);
    for pt in &t.points {
        let dt = pt.time - prev.0;
        let v: Vec<f64> = (0..6).map(|i| (pt.positions[i] - prev.1[i]) / dt).collect();
        #[allow(clippy::needless_range_loop)] // i indexes this point's and the last one's
        for i in 0..6 {
            let a = (v[i] - prev.2[i]).abs() / dt;
            assert!(
                a <= p.limits.acceleration * 1.05,
                "joint {i}: {a} rad/s² at t={}",
                pt.time
            );
        }
        prev = (pt.time, pt.positions.clone(), v);
    }
}

#[test]
fn the_gate_rejects_joint_velocity_and_workspace_violations() {
    let p = planner();
    let q0 = HOME.to_vec();
    let point = |time: f64, positions: Vec<f64>| TrajectoryPoint {
        time,
        velocities: vec![0.0; 6],
        positions,
    };
    let mut beyond = q0.clone();
    beyond[1] = 2.5; // shoulder_lift limit is 2.0
    let e = check(
        &Trajectory {
            points: vec![point(10.0, beyond)],
        },
        &q0,
        &p.ik.chain,
        &p.limits,
    )
    .unwrap_err();
    assert!(
        matches!(e, PlanError::JointLimit { ref joint, .. } if joint == "shoulder_lift_joint"),
        "{e}"
    );
    let mut fast = q0.clone();
    fast[0] += 1.0;
    let e = check(
        &Trajectory {
            points: vec![point(0.1, fast)],
        },
        &q0,
        &p.ik.chain,
        &p.limits,
    )
    .unwrap_err();
    assert!(matches!(e, PlanError::VelocityLimit { .. }), "{e}");
    // Straight down through the table.
    let pi = std::f64::consts::PI;
    let down = p.ik.solve(&top_grasp(0.45, 0.0, 0.05, pi), &q0).unwrap();
    // (IK knows no table: it reaches below the top, and the gate must refuse to go there)
    let through =
        p.ik.solve(&top_grasp(0.45, 0.0, -0.05, pi), &down)
            .expect("IK reaches 5 cm below the table top");
    let e = check(
        &Trajectory {
            points: vec![point(20.0, through)],
        },
        &down,
        &p.ik.chain,
        &p.limits,
    )
    .unwrap_err();
    assert!(matches!(e, PlanError::Workspace { .. }), "{e}");
}

#[test]
fn the_gate_rejects_a_jump_in_speed() {
    let p = planner();
    let q0 = HOME.to_vec();
    let at = |time: f64, dq: f64| {
        let mut q = q0.clone();
        q[0] += dq;
        TrajectoryPoint {
            time,
            velocities: vec![0.0; 6],
            positions: q,
        }
    };
    // 0.5 rad/s from rest within 0.1 s: 5 rad/s², inside the default bound of 8
    let gentle = Trajectory {
        points: vec![at(0.1, 0.05), at(0.2, 0.10)],
    };
    check(&gentle, &q0, &p.ik.chain, &p.limits).unwrap();
    // then 1.5 rad/s: 10 rad/s² at t = 0.3 s, each speed within the velocity limit
    let mut jerky = gentle.clone();
    jerky.points.push(at(0.3, 0.25));
    let e = check(&jerky, &q0, &p.ik.chain, &p.limits).unwrap_err();
    assert!(
        matches!(e, PlanError::AccelerationLimit { ref joint, t, .. }
            if joint == "shoulder_pan_joint" && (t - 0.3).abs() < 1e-9),
        "{e}"
    );
}

#[test]
fn a_pick_plans_in_named_stages_that_all_pass_the_gate() {
    let p = planner();
    let steps = p
        .plan_pick(&HOME, &top_grasp(0.45, 0.05, 0.03, 0.4))
        .unwrap();
    let names: Vec<_> = steps.iter().map(|s| s.stage().as_str()).collect();
    assert_eq!(
        names,
        [
            "open gripper",
            "move to pre-grasp",
            "approach",
            "close gripper",
            "lift",
            "hold"
        ]
    );
    let mut q = HOME.to_vec();
    for s in &steps {
        if let Step::Move { trajectory, .. } = s {
            check(trajectory, &q, &p.ik.chain, &p.limits).unwrap();
            q = trajectory.last_positions().unwrap().to_vec();
        }
    }
    // The lift ends 10 cm above the grasp.
    let tcp = p.ik.chain.forward(&q).translation.vector;
    assert!(
        (tcp.z - 0.13).abs() < 1e-3 && (tcp.x - 0.45).abs() < 1e-3,
        "{tcp:?}"
    );
}

#[test]
fn unreachable_goals_are_refused_not_clipped() {
    let p = planner();
    // Too far away.
    let e = p
        .plan_pick(&HOME, &top_grasp(1.5, 0.0, 0.05, 0.0))
        .unwrap_err();
    assert!(
        matches!(
            e,
            RefusedGoal::Plan {
                stage: Stage::MoveToPreGrasp,
                ..
            }
        ),
        "{e}"
    );
    // Below the table surface: outside the workspace.
    let e = p
        .plan_pick(&HOME, &top_grasp(0.45, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert!(e.to_string().contains("workspace"), "{e}");
    // A frame the URDF does not have.
    assert!(matches!(
        p.to_base("map", &Isometry3::identity()),
        Err(RefusedGoal::UnknownFrame(_))
    ));
    // Not a number.
    let nan = top_grasp(f64::NAN, 0.0, 0.1, 0.0);
    assert!(matches!(
        p.plan_pick(&HOME, &nan),
        Err(RefusedGoal::BadPose)
    ));
}

#[test]
fn goals_in_the_camera_frame_are_taken_through_the_urdf() {
    let p = planner();
    let cam = p
        .robot
        .fixed_transform("base_link", "camera_optical_frame")
        .unwrap();
    let in_base = top_grasp(0.45, 0.0, 0.05, 0.0);
    let in_cam = cam.inverse() * in_base;
    let back = p.to_base("camera_optical_frame", &in_cam).unwrap();
    assert!((back.translation.vector - in_base.translation.vector).norm() < 1e-9);
}

#[test]
fn cut_and_pound_primitives_plan_from_the_lifted_arm() {
    use affgrasp_core::task::Affordance;
    use nalgebra::{Point3, Vector3};
    use primitive_executor::primitives::{plan_primitive, Motion, PrimitiveParams, ToolUse};
    let p = planner();
    // A knife lying along x: handle grasped at x = 0.40, blade centre 12 cm further at x = 0.52.
    let grasp = top_grasp(0.40, -0.10, 0.02, std::f64::consts::FRAC_PI_2);
    let pick = p.plan_pick(&HOME, &grasp).unwrap();
    let q_lifted = pick
        .iter()
        .rev()
        .find_map(|s| match s {
            Step::Move { trajectory, .. } => trajectory.last_positions().map(<[f64]>::to_vec),
            _ => None,
        })
        .unwrap();
    let tool = ToolUse {
        grasp,
        functional_point: Point3::new(0.52, -0.10, 0.015),
        graspable_point: Point3::new(0.40, -0.10, 0.02),
        target_centre: Point3::new(0.45, 0.15, 0.035),
        target_size: Vector3::new(0.12, 0.12, 0.07),
        reach: None,
    };
    // The functional point stays where the tcp puts it.
    let want = Point3::new(0.45, 0.15, 0.2);
    let tcp = tool.tcp_for(want);
    assert!((tcp * (grasp.inverse() * tool.functional_point) - want).norm() < 1e-9);

    let cut = plan_primitive(
        &p,
        &q_lifted,
        Motion::Cut,
        &tool,
        &PrimitiveParams::default(),
    )
    .unwrap();
    let names: Vec<_> = cut.iter().map(|s| s.stage().as_str()).collect();
    assert_eq!(
        names,
        [
            "move above target",
            "lower onto target",
            "saw",
            "saw",
            "saw",
            "saw",
            "saw",
            "saw",
            "raise"
        ]
    );
    // The blade's underside (its visible top lay 15 mm above the table) goes just below the
    // cake's top, there and through every stroke.
    let press = PrimitiveParams::default().press;
    for step in &cut[1..8] {
        let Step::Move { trajectory, .. } = step else {
            panic!("{step:?}")
        };
        let tcp_low = p.ik.chain.forward(trajectory.last_positions().unwrap());
        let blade = tcp_low * (grasp.inverse() * tool.functional_point);
        let underside = blade.z - 0.015;
        assert!(
            (underside - (0.07 - press)).abs() < 1e-3,
            "blade at {blade:?}"
        );
    }

    let pound = plan_primitive(
        &p,
        &q_lifted,
        Motion::Pound,
        &tool,
        &PrimitiveParams::default(),
    )
    .unwrap();
    assert_eq!(
        pound.iter().filter(|s| s.stage() == Stage::Strike).count(),
        3
    );
    let e = Motion::of(Affordance::Scoop, "scoop").unwrap_err();
    assert!(e.to_string().contains("no `scoop` primitive"), "{e}");
}

#[test]
fn goal_poses_with_a_non_finite_value_are_refused_before_planning() {
    let p = planner();
    for axis in 0..3 {
        let mut pose = top_grasp(0.45, 0.0, 0.05, 0.0);
        pose.translation.vector[axis] = f64::NAN;
        assert!(
            matches!(p.plan_place(&HOME, &pose), Err(RefusedGoal::BadPose)),
            "{axis}"
        );
        assert!(
            matches!(p.plan_pick(&HOME, &pose), Err(RefusedGoal::BadPose)),
            "{axis}"
        );
    }
    let mut pose = top_grasp(0.45, 0.0, 0.05, 0.0);
    pose.translation.vector.z = f64::INFINITY;
    assert!(matches!(
        p.plan_place(&HOME, &pose),
        Err(RefusedGoal::BadPose)
    ));
}

/// A planner whose parameters are the defaults but `extra` (ROS parameter values as YAML).
fn planner_with(extra: &[(&str, &str)]) -> primitive_executor::stages::Planner {
    let mut params = vec![("urdf_path".to_string(), common::URDF.to_string())];
    params.extend(extra.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    let args = affgrasp_cell::ros_args::RosArgs {
        params,
        ..Default::default()
    };
    let cfg: primitive_executor::config::Config =
        affgrasp_cell::params::load_config(&args, "/primitive_executor")
            .unwrap()
            .0;
    primitive_executor::stages::Planner::new(
        affgrasp_core::robot::RobotModel::from_file(common::URDF).unwrap(),
        cfg,
    )
    .unwrap()
}

#[test]
fn the_gate_refuses_a_wrist_below_the_table_while_the_tcp_stays_in_the_workspace() {
    let p = planner();
    // from the sim's home to the wrist folded down under a gripper that points up
    let home = [0.0, -0.073, 1.9905, 0.0, 1.2241, 0.0];
    let folded = [0.2, 1.5, 2.2, -0.4, 2.0, 0.3];
    for k in 0..=200 {
        let s = k as f64 / 200.0;
        let q: Vec<f64> = (0..6)
            .map(|i| home[i] + (folded[i] - home[i]) * s)
            .collect();
        let tcp = p.ik.chain.forward(&q).translation.vector;
        assert!(
            p.limits.workspace.contains(&tcp.into()),
            "tcp {tcp:?} at {s}"
        );
    }
    let t = joint_move(&home, &folded, &p.limits, 0.02);
    let e = check(&t, &home, &p.ik.chain, &p.limits).unwrap_err();
    let PlanError::BelowTable {
        ref part, z, floor, ..
    } = e
    else {
        panic!("{e}")
    };
    assert!(
        ["forearm", "wrist_1", "wrist_2", "wrist_3"]
            .iter()
            .any(|l| part == &format!("link `{l}_link`")),
        "{e}"
    );
    assert!(z < floor && floor == 0.02, "{e}");
    assert!(e.to_string().contains("below 0.020 m"), "{e}");
    // only the body refuses it: with the table 1 m lower the same motion passes
    let lower = planner_with(&[("cell_min", "[-0.45, -0.75, -1.0]")]);
    check(&t, &home, &lower.ik.chain, &lower.limits).unwrap();
}

#[test]
fn the_gate_refuses_a_held_tool_that_would_go_into_the_table() {
    use nalgebra::{Point3, Vector3};
    use primitive_executor::body::HeldTool;
    let p = planner();
    // a bottle 15 cm tall grasped at its top (tcp 14 cm up), lifted 10 cm, then lowered until
    // the tcp is 10 cm above the table: the bottle's bottom would be 4 cm under the table
    let grasp = top_grasp(0.45, 0.0, 0.14, PI);
    let bottle = HeldTool::from_box(
        &grasp,
        &Point3::new(0.45, 0.0, 0.075),
        &Vector3::new(0.06, 0.06, 0.15),
    )
    .unwrap();
    let lifted = p.ik.solve(&top_grasp(0.45, 0.0, 0.24, PI), &HOME).unwrap();
    let low = top_grasp(0.45, 0.0, 0.10, PI);
    let holding = p.holding(bottle);
    let e = holding
        .line_to(Stage::Lower, &lifted, &low)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("lower: the held tool would come down to z = "),
        "{e}"
    );
    // the bottle's bottom crosses the table top (z = 0.001 with the clearance) when the tcp is at
    // 14.1 cm, 10 cm into the 14 cm lowering
    let z: f64 = e["lower: the held tool would come down to z = ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((-0.006..0.001).contains(&z), "{e}");
    // the same line without the bottle, and with it to 16 cm, pass
    p.line_to(Stage::Lower, &lifted, &low).unwrap();
    holding
        .line_to(Stage::Lower, &lifted, &top_grasp(0.45, 0.0, 0.16, PI))
        .unwrap();
}

#[test]
fn the_gate_keeps_the_gripper_inside_the_cells_box() {
    // the cell's box 1 cm beyond the workspace in +y: a tcp at the workspace's edge is allowed
    // (it is in the workspace) but the gripper and wrist around it reach past the cell
    let p = planner_with(&[("cell_max", "[0.95, 0.61, 1.2]")]);
    let q0 = p.ik.solve(&top_grasp(0.30, 0.45, 0.20, PI), &HOME).unwrap();
    let edge = top_grasp(0.30, 0.595, 0.20, PI);
    let e = p.line_to(Stage::Approach, &q0, &edge).unwrap_err();
    let RefusedGoal::Plan {
        source: PlanError::OutsideCell { ref part, y, .. },
        ..
    } = e
    else {
        panic!("{e}")
    };
    assert!(part.starts_with("link `") && y > 0.61, "{e}");
    assert!(e.to_string().contains("would leave the cell's box"), "{e}");
    // with the default box the same line passes
    planner().line_to(Stage::Approach, &q0, &edge).unwrap();
}
