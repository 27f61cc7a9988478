//! Planning around the scene: a joint move that the scene blocks goes over it instead, by
//! via-points above the clutter. The tool-centre point rises straight up to a height clear of
//! everything the camera saw between the start and the goal, moves across at that height (a
//! joint move to the goal's orientation), and comes straight down onto the goal. The heights tried
//! are [`CLEARANCES`] above the highest obstacle in the corridor, within the workspace. The whole
//! path is one trajectory, checked as every other one is; when none of them clears, the move is
//! refused with why the straight one could not be done.

use nalgebra::{Isometry3, Translation3};

use crate::stages::{Planner, RefusedGoal};
use crate::status::Stage;
use crate::trajectory::{cartesian_move, check, joint_move, MotionLimits, PlanError, Trajectory};

/// Heights above the corridor's highest obstacle the detour tries, m (of the tcp).
pub const CLEARANCES: [f64; 3] = [0.12, 0.2, 0.3];
/// How far beside the straight line between start and goal the corridor reaches, m.
pub const CORRIDOR: f64 = 0.15;

/// `a` then `b` as one trajectory (`b` starts where and when `a` ends, at rest).
fn then(mut a: Trajectory, b: Trajectory) -> Trajectory {
    let t0 = a.duration();
    a.points
        .extend(b.points.into_iter().filter(|p| p.time > 0.0).map(|mut p| {
            p.time += t0;
            p
        }));
    a
}

impl Planner {
    /// The joint move from `q0` to `q1` within `limits`, checked; over the scene when the scene
    /// blocks the straight one. `goal` is `q1`'s tcp pose. Returns the trajectory and where it
    /// ends (`q1`, or the detour's own solution at the goal pose).
    pub(crate) fn joint_move_clear(
        &self,
        stage: Stage,
        q0: &[f64],
        q1: &[f64],
        goal: &Isometry3<f64>,
        limits: &MotionLimits,
    ) -> Result<(Trajectory, Vec<f64>), RefusedGoal> {
        let chain = &self.ik.chain;
        let straight = joint_move(q0, q1, limits, self.config.sample_period_s);
        let blocked = match check(&straight, q0, chain, limits) {
            Ok(()) => return Ok((straight, q1.to_vec())),
            Err(e @ PlanError::HitsScene { .. }) => e,
            Err(source) => return Err(RefusedGoal::Plan { stage, source }),
        };
        let refused = |source| RefusedGoal::Plan { stage, source };
        let Some(scene) = &limits.scene else {
            return Err(refused(blocked));
        };
        let start = chain.forward(q0);
        let (a, b) = (start.translation.vector, goal.translation.vector);
        let lo = [a.x.min(b.x) - CORRIDOR, a.y.min(b.y) - CORRIDOR];
        let hi = [a.x.max(b.x) + CORRIDOR, a.y.max(b.y) + CORRIDOR];
        let top = scene.map.highest_in(lo, hi).map_or(0.0, |p| p.z);
        let ceiling = limits.workspace.max.z - 0.01;
        for clearance in CLEARANCES {
            let z = (top + clearance).max(a.z).max(b.z).min(ceiling);
            let over = |pose: &Isometry3<f64>| {
                let p = pose.translation.vector;
                Translation3::new(p.x, p.y, z)
                    * Isometry3::from_parts(Default::default(), pose.rotation)
            };
            let path = (|| {
                let up = cartesian_move(
                    &self.ik,
                    q0,
                    &over(&start),
                    self.config.cartesian_speed,
                    0.005,
                    limits,
                )?;
                let q_up = up.last_positions().unwrap_or(q0).to_vec();
                let q_over = self.ik.solve(&over(goal), &q_up)?;
                let across = joint_move(&q_up, &q_over, limits, self.config.sample_period_s);
                let down = cartesian_move(
                    &self.ik,
                    &q_over,
                    goal,
                    self.config.cartesian_speed,
                    0.005,
                    limits,
                )?;
                let end = down.last_positions().unwrap_or(&q_over).to_vec();
                let path = then(then(up, across), down);
                check(&path, q0, chain, limits)?;
                Ok::<_, PlanError>((path, end))
            })();
            match path {
                Ok(done) => {
                    tracing::debug!("{stage}: blocked straight, over the scene at z = {z:.3} m");
                    return Ok(done);
                }
                Err(e) => tracing::debug!("{stage}: no detour at z = {z:.3} m: {e}"),
            }
        }
        Err(refused(blocked))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use affgrasp_core::height_map::{GridSpec, HeightMap};
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    use super::*;
    use crate::primitives::test_support::{planner, HOME};
    use crate::scene::Scene;
    use crate::stages::Step;

    fn empty_map() -> HeightMap {
        HeightMap::new(GridSpec {
            min: [-0.3, -0.6],
            max: [0.9, 0.6],
            resolution: 0.01,
        })
        .unwrap()
    }

    fn among(map: HeightMap) -> Planner {
        planner().among(Some(Scene {
            map: Arc::new(map),
            margin: 0.015,
        }))
    }

    /// Top-down, 12 cm above the table at (0.45, 0.4): a pre-grasp pose.
    fn goal() -> Isometry3<f64> {
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        Isometry3::from_parts(Translation3::new(0.45, 0.4, 0.12), down)
    }

    fn trajectory(step: &Step) -> &Trajectory {
        match step {
            Step::Move { trajectory, .. } => trajectory,
            other => panic!("{other:?}"),
        }
    }

    fn tcp_path(p: &Planner, t: &Trajectory) -> Vec<Point3<f64>> {
        t.points
            .iter()
            .map(|q| Point3::from(p.ik.chain.forward(&q.positions).translation.vector))
            .collect()
    }

    /// Where the straight joint move's tcp crosses the vertical plane halfway between its start
    /// and its goal, and the direction (x, y) from start to goal.
    fn straight_crossing() -> (Point3<f64>, Vector3<f64>) {
        let p = planner();
        let (step, _) = p.joint_to(Stage::MoveToPreGrasp, &HOME, &goal()).unwrap();
        let path = tcp_path(&p, trajectory(&step));
        let (a, b) = (
            p.ik.chain.forward(&HOME).translation.vector,
            goal().translation.vector,
        );
        let d = Vector3::new(b.x - a.x, b.y - a.y, 0.0).normalize();
        let mid = Point3::from((a + b) / 2.0);
        let crossing = path
            .iter()
            .min_by(|p, q| ((*p - mid).dot(&d).abs()).total_cmp(&(*q - mid).dot(&d).abs()))
            .unwrap();
        (*crossing, d)
    }

    /// A 4 cm thick wall of `height` across the straight path at its middle, `half_width` to each
    /// side, with a gap of `gap` (m, each side) where the path crosses it.
    fn wall(height: f64, half_width: f64, gap: f64) -> HeightMap {
        let (m, d) = straight_crossing();
        let across = Vector3::new(-d.y, d.x, 0.0);
        let mut map = empty_map();
        let mut s = -half_width;
        while s <= half_width {
            if s.abs() > gap {
                for t in [-0.02, -0.01, 0.0, 0.01, 0.02] {
                    let p = m + across * s + d * t;
                    map.add_box(
                        [p.x - 0.005, p.y - 0.005],
                        [p.x + 0.005, p.y + 0.005],
                        height,
                    );
                }
            }
            s += 0.005;
        }
        map
    }

    #[test]
    fn a_wall_across_the_straight_move_is_gone_over() {
        let p = among(wall(0.3, 0.4, 0.0));
        // the straight joint move would go through it
        let q1 = p.ik.solve(&goal(), &HOME).unwrap();
        let straight = joint_move(&HOME, &q1, &p.limits, p.config.sample_period_s);
        let e = check(&straight, &HOME, &p.ik.chain, &p.limits).unwrap_err();
        assert!(matches!(e, PlanError::HitsScene { .. }), "{e}");
        let (step, q_end) = p.joint_to(Stage::MoveToPreGrasp, &HOME, &goal()).unwrap();
        let t = trajectory(&step);
        check(t, &HOME, &p.ik.chain, &p.limits).unwrap();
        let path = tcp_path(&p, t);
        let highest = path.iter().map(|q| q.z).fold(f64::MIN, f64::max);
        assert!(highest > 0.3 + 0.1, "the detour peaks at {highest:.3} m");
        let end = p.ik.chain.forward(&q_end).translation.vector;
        assert!((end - goal().translation.vector).norm() < 1e-3, "{end}");
    }

    #[test]
    fn a_gap_in_the_wall_where_the_move_passes_keeps_the_straight_move() {
        let p = among(wall(0.2, 0.4, 0.12));
        let (step, _) = p.joint_to(Stage::MoveToPreGrasp, &HOME, &goal()).unwrap();
        let (straight, _) = planner()
            .joint_to(Stage::MoveToPreGrasp, &HOME, &goal())
            .unwrap();
        assert_eq!(trajectory(&step), trajectory(&straight));
    }

    #[test]
    fn a_goal_walled_in_higher_than_the_arm_reaches_is_refused_with_why() {
        let mut map = empty_map();
        let g = goal().translation.vector;
        for (lo, hi) in [
            ([-0.12, -0.12], [0.12, -0.08]),
            ([-0.12, 0.08], [0.12, 0.12]),
            ([-0.12, -0.12], [-0.08, 0.12]),
            ([0.08, -0.12], [0.12, 0.12]),
        ] {
            map.add_box([g.x + lo[0], g.y + lo[1]], [g.x + hi[0], g.y + hi[1]], 0.85);
        }
        let e = among(map)
            .joint_to(Stage::MoveToPreGrasp, &HOME, &goal())
            .unwrap_err();
        let why = e.to_string();
        assert!(
            why.starts_with("move to pre-grasp: ") && why.contains("obstacle the camera saw"),
            "{why}"
        );
    }

    /// A column 50 cm high beside the gripper at `goal()`, `gap` (m) past the tcp along x.
    fn column_beside(gap: f64) -> Planner {
        let g = goal().translation.vector;
        let mut map = empty_map();
        map.add_box([g.x + gap, g.y - 0.05], [g.x + gap + 0.05, g.y + 0.05], 0.5);
        among(map)
    }

    #[test]
    fn a_move_that_starts_within_the_margin_gets_out_and_comes_no_closer() {
        let q0 = planner().ik.solve(&goal(), &HOME).unwrap();
        let hits = |p: &Planner, margin: f64| {
            let scene = Scene {
                margin,
                ..p.limits.scene.clone().unwrap()
            };
            let poses = p.ik.chain.link_poses(&q0);
            (p.limits.body)
                .violation(&poses, None, &p.limits.body_limits, Some(&scene))
                .is_some()
        };
        // the nearest column the gripper keeps 5 to 10 mm from: within the 15 mm margin
        let gap = (0..200)
            .map(|mm| 0.2 - mm as f64 * 1e-3)
            .find(|&gap| hits(&column_beside(gap), 0.005))
            .unwrap()
            + 0.003;
        let p = column_beside(gap);
        assert!(hits(&p, 0.015) && !hits(&p, 0.004), "gap {gap:.3}");
        let moved = |dx: f64, dz: f64| {
            p.line_to(Stage::Lift, &q0, &(Translation3::new(dx, 0.0, dz) * goal()))
        };
        // straight up beside it, and away from it
        moved(0.0, 0.1).unwrap();
        moved(-0.05, 0.0).unwrap();
        // 5 mm toward it is closer than it started
        let e = moved(0.005, 0.0).unwrap_err().to_string();
        assert!(e.contains("obstacle the camera saw"), "{e}");
        // away, then back within the whole margin: once out, the whole margin holds again
        let (_, q_away) = moved(-0.05, 0.0).unwrap();
        let e = (p.line_to(Stage::Lift, &q_away, &goal()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("within 0.015 m"), "{e}");
        // a start that overlaps what the camera saw does not move at all
        let touching = column_beside(gap - 0.012);
        assert!(hits(&touching, 0.0));
        let up = Translation3::new(0.0, 0.0, 0.1) * goal();
        assert!(touching.line_to(Stage::Lift, &q0, &up).is_err());
    }
}
