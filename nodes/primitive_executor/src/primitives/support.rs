//! Support (spatula, shovel, trowel): the blade goes under a flat target (a pancake, a cookie)
//! and lifts it. The held tool is pitched front-down by `support_pitch` about the horizontal
//! across its axis, carried to beside the target on the handle's side with the blade's front
//! `support_margin` short of the target's edge ("move beside target"), lowered until the tool's
//! lowest point, the blade's front, is on the surface the target rests on (`support_press`
//! below it; "lower beside target"), slid along its axis until the front is `support_past`
//! beyond the target's far edge ("slide under"), then raised by `support_lift` while turned
//! level again, and held still there ("lift on blade").
//!
//! To flip the target ("flip the pancake"), the lifted blade is then set down level just above
//! the surface ("lower to surface"), turned about the line along the tool's axis through the
//! target's edge ("turn over"), which stands the target on that edge against the blade, pushed on
//! across the axis so that the target tips past upright onto its top ("push over"), and raised.
//!
//! Pitched, the blade meets the target's rim with its top face, a ramp the target rides up,
//! rather than with its front edge, which would push the target along the table. The front and
//! the lowest point are the furthest and lowest of the held tool's points: the corners of the box
//! perception fitted to the tool, and the blade's front where perception's outline of the tool
//! ends. The box holds the points over a centimetre above the table (a handle), and it is what
//! the motion limits check against the table (kept 1 mm above it); a blade 3 mm thin is only in
//! the outline, and its front is meant to touch the table, as a spatula's does.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{Plan, PrimitiveParams, ToolUse};
use crate::stages::RefusedGoal;
use crate::status::Stage;
use crate::trajectory::Turn;

/// Without an outline of the tool, the blade's front is taken this far past the functional point
/// (the centroid of the functional part's visible surface) along the tool's axis, at the part's
/// underside (m): the spatulas of the object library reach 44 to 55 mm past it. Pitched, a front
/// that reaches further than taken is lower than planned (it presses on the table), one that
/// reaches less is higher (and may pass over the target's rim), by the difference times the
/// pitch's sine.
const FRONT_PAST_FUNCTIONAL: f64 = 0.045;

/// Plans the support primitive; with `flip`, turning the lifted target over after it.
pub(crate) fn plan(
    plan: &mut Plan<'_>,
    params: &PrimitiveParams,
    flip: bool,
) -> Result<(), RefusedGoal> {
    let tool = plan.tool;
    let points = held_points(
        tool,
        plan.planner()
            .limits
            .held
            .as_ref()
            .map(|h| &h.points_in_tcp[..]),
    );
    let axis = tool.tool_axis();
    // how far the target's box reaches from its centre along the axis
    let target_reach = half_extent_along(&tool.target_size, &axis);
    let blade = Blade {
        tool,
        points: &points,
        rotation: pitched(&tool.grasp.rotation, &axis, params.support_pitch),
        low: tool.support_height() - params.support_press,
    };
    let start = -(target_reach + params.support_margin);
    plan.line_pose(Stage::MoveBesideTarget, &blade.pose(start, params.hover))?;
    plan.line_pose(Stage::LowerBesideTarget, &blade.pose(start, 0.0))?;
    let under = blade.pose(target_reach + params.support_past, 0.0);
    plan.line_pose(Stage::SlideUnder, &under)?;
    let lifted = Isometry3::from_parts(
        Translation3::from(under.translation.vector + Vector3::z() * params.support_lift),
        tool.grasp.rotation,
    );
    plan.line_pose_settled(Stage::LiftOnBlade, &lifted, params.support_hold_s)?;
    if !flip {
        return Ok(());
    }
    let level = Blade {
        rotation: tool.grasp.rotation,
        low: tool.support_height() + params.flip_low,
        ..blade
    };
    let set_down = level.at_height(&lifted);
    plan.line_pose(Stage::LowerToSurface, &set_down)?;
    // Turned about the target's edge on one side of the blade, then the other.
    let start = plan.checkpoint();
    let mut first_refusal = None;
    for side in [1.0, -1.0] {
        match turn_over(plan, params, &set_down, side) {
            Ok(()) => return Ok(()),
            Err(e) => {
                first_refusal.get_or_insert(e);
                plan.rewind(&start);
            }
        }
    }
    Err(first_refusal.unwrap_or(RefusedGoal::BadPose))
}

/// The flip from the blade set down level at `set_down` with the target on it: turned by
/// `flip_turn` about the line along the tool's axis through the target's edge on the `side`
/// (+1: +z × axis) at the blade's height ("turn over"), which stands the target on that edge
/// against the blade; pushed `flip_push` on across the axis ("push over"), which tips the
/// target past upright onto its top; raised by `hover` ("raise").
fn turn_over(
    plan: &mut Plan<'_>,
    params: &PrimitiveParams,
    set_down: &Isometry3<f64>,
    side: f64,
) -> Result<(), RefusedGoal> {
    let tool = plan.tool;
    let axis = tool.tool_axis();
    let across = Vector3::z().cross(&axis) * side;
    let c = tool.target_centre;
    let edge = half_extent_along(&tool.target_size, &across);
    let turn = Turn {
        pivot: Point3::new(c.x, c.y, tool.support_height() + params.flip_low) + across * edge,
        axis: Unit::new_normalize(-axis * side),
        angle: params.flip_turn,
    };
    plan.arc(Stage::TurnOver, &turn)?;
    let turned = turn.apply(set_down, 1.0);
    let pushed = Translation3::from(across * params.flip_push) * turned;
    plan.line_pose(Stage::PushOver, &pushed)?;
    let raised = Translation3::new(0.0, 0.0, params.hover) * pushed;
    plan.line_pose(Stage::Raise, &raised)
}

/// The held tool's points in the tcp frame: the corners of its box (if any), and the blade's
/// front at the functional part's underside, as far past the functional point as perception's
/// outline of the tool reaches (without one, [`FRONT_PAST_FUNCTIONAL`]).
fn held_points(tool: &ToolUse, box_corners: Option<&[Vector3<f64>]>) -> Vec<Vector3<f64>> {
    let past = tool.reach.unwrap_or(FRONT_PAST_FUNCTIONAL);
    let front =
        tool.functional_point + tool.tool_axis() * past - Vector3::z() * tool.functional_depth();
    let mut points = box_corners.unwrap_or_default().to_vec();
    points.push((tool.grasp.inverse() * front).coords);
    points
}

/// `rotation` turned about the horizontal across the horizontal unit vector `axis` so that
/// `axis` points `pitch` (rad) below the horizontal.
fn pitched(rotation: &UnitQuaternion<f64>, axis: &Vector3<f64>, pitch: f64) -> UnitQuaternion<f64> {
    let across = Unit::new_normalize(Vector3::z().cross(axis));
    UnitQuaternion::from_axis_angle(&across, pitch) * rotation
}

/// The held tool at one orientation, placed by its front and its lowest point.
#[derive(Clone, Copy)]
struct Blade<'a> {
    tool: &'a ToolUse,
    points: &'a [Vector3<f64>],
    rotation: UnitQuaternion<f64>,
    /// where the lowest point goes (m, base frame)
    low: f64,
}

impl Blade<'_> {
    /// The tcp pose with the tool's front `along` the tool's axis from the target's centre, its
    /// functional point on the line through the centre along the axis, and its lowest point
    /// `up` above [`Blade::low`].
    fn pose(&self, along: f64, up: f64) -> Isometry3<f64> {
        let axis = self.tool.tool_axis();
        let across = Vector3::z().cross(&axis);
        let rel: Vec<Vector3<f64>> = self.points.iter().map(|p| self.rotation * p).collect();
        let front = rel
            .iter()
            .map(|r| r.dot(&axis))
            .fold(f64::NEG_INFINITY, f64::max);
        let lowest = rel.iter().map(|r| r.z).fold(f64::INFINITY, f64::min);
        let functional =
            self.rotation * (self.tool.grasp.inverse() * self.tool.functional_point).coords;
        let c = self.tool.target_centre;
        let h =
            Vector3::new(c.x, c.y, 0.0) + axis * (along - front) - across * functional.dot(&across);
        Isometry3::from_parts(
            Translation3::new(h.x, h.y, self.low + up - lowest),
            self.rotation,
        )
    }

    /// `pose`'s position moved up or down so that the tool's lowest point is at [`Blade::low`],
    /// at this blade's orientation.
    fn at_height(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        let lowest = self
            .points
            .iter()
            .map(|p| (self.rotation * p).z)
            .fold(f64::INFINITY, f64::min);
        let t = pose.translation.vector;
        Isometry3::from_parts(
            Translation3::new(t.x, t.y, self.low - lowest),
            self.rotation,
        )
    }
}

/// Half the extent along the horizontal unit vector `axis` of an axis-aligned box of edge
/// lengths `size`.
fn half_extent_along(size: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    (axis.x.abs() * size.x + axis.y.abs() * size.y) / 2.0
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use super::*;
    use crate::body::HeldTool;
    use crate::stages::Step;

    /// A point of the held tool at `pose`, given in the tcp frame.
    fn at(pose: &Isometry3<f64>, p: &Vector3<f64>) -> Point3<f64> {
        pose * Point3::from(*p)
    }

    /// A spatula lying along +x: the handle (x = 0.30 to 0.42, 25 mm high) grasped at its front
    /// end (the tcp 2 cm up), the blade's visible top centred 13 cm further at 3 mm; the tool's box
    /// as perception fits it, the handle alone (the blade is below its 1 cm); a pancake 9 cm
    /// across and 1 cm thick.
    fn spatula(grasp: Isometry3<f64>) -> (ToolUse, HeldTool) {
        let tool = ToolUse {
            grasp,
            functional_point: Point3::new(0.55, 0.14, 0.003),
            graspable_point: Point3::new(0.40, 0.14, 0.0125),
            target_centre: Point3::new(0.55, -0.08, 0.005),
            target_size: Vector3::new(0.09, 0.09, 0.010),
            reach: None,
        };
        let held = HeldTool::from_box(
            &grasp,
            &Point3::new(0.36, 0.14, 0.0125),
            &Vector3::new(0.12, 0.022, 0.025),
        )
        .unwrap();
        (tool, held)
    }

    /// The planner holding the spatula grasped at its handle's front end, the tool, its box as
    /// held, and the arm's joints lifted with it.
    fn lifted_spatula() -> (Planner, ToolUse, HeldTool, Vec<f64>) {
        let mut p = planner();
        let g = top_grasp(0.42, 0.14, 0.02, 0.0);
        let (tool, held) = spatula(g);
        p.limits.held = Some(held.clone());
        let lifted = Translation3::new(0.0, 0.0, p.config.lift_height) * g;
        let q_lifted = p.ik.solve(&lifted, &HOME).unwrap();
        (p, tool, held, q_lifted)
    }

    fn move_ends(steps: &[Step], p: &Planner) -> Vec<(Stage, Isometry3<f64>)> {
        steps
            .iter()
            .filter_map(|s| match s {
                Step::Move { trajectory, .. } => trajectory
                    .last_positions()
                    .map(|q| (s.stage(), p.ik.chain.forward(q))),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn the_pitched_blade_goes_down_beside_the_target_slides_under_it_and_lifts_it_level() {
        let (p, tool, held, q_lifted) = lifted_spatula();
        let params = PrimitiveParams::default();
        let steps = plan_primitive(&p, &q_lifted, Motion::Support, &tool, &params).unwrap();
        let ends = move_ends(&steps, &p);
        let stages: Vec<Stage> = ends.iter().map(|(s, _)| *s).collect();
        assert_eq!(
            stages,
            [
                Stage::MoveAboveTarget,
                Stage::MoveBesideTarget,
                Stage::LowerBesideTarget,
                Stage::SlideUnder,
                Stage::LiftOnBlade
            ]
        );
        // The tool as the arm holds it (the pick may have turned the grasp half a turn), and
        // turned about the target if the first way did not plan: its axis is where the tcp says.
        let held_grasp = tool.as_held(&p.ik.chain.forward(&q_lifted)).grasp;
        let to_tcp = held_grasp.inverse();
        let corners = held_points(
            &tool.as_held(&p.ik.chain.forward(&q_lifted)),
            Some(&held.points_in_tcp),
        );
        assert_eq!(corners.len(), 9);
        let (_, beside) = ends[2];
        let (_, under) = ends[3];
        let (_, top) = ends[4];
        let axis = {
            let a = under.translation.vector - beside.translation.vector;
            Vector3::new(a.x, a.y, 0.0).normalize()
        };
        let front = |pose: &Isometry3<f64>| {
            corners
                .iter()
                .map(|c| at(pose, c))
                .max_by(|a, b| a.coords.dot(&axis).total_cmp(&b.coords.dot(&axis)))
                .unwrap()
        };
        let lowest = |pose: &Isometry3<f64>| {
            corners
                .iter()
                .map(|c| at(pose, c).z)
                .fold(f64::INFINITY, f64::min)
        };
        // the tool's axis in the tcp frame: the same however the tool was turned for the plan
        let axis_in_tcp = to_tcp.rotation * tool.tool_axis();
        let centre = Vector3::new(0.55, -0.08, 0.0);
        // the pancake's box reaches this far along the axis (its radius along x or y)
        let reach = (axis.x.abs() + axis.y.abs()) * 0.045;
        for (pose, along) in [
            (&beside, -(reach + params.support_margin)),
            (&under, reach + params.support_past),
        ] {
            // the tool's lowest point (the blade's front) pressed on the table, its front where it
            // should be
            assert!(
                (lowest(pose) + params.support_press).abs() < 1e-3,
                "{}",
                lowest(pose)
            );
            let f = front(pose).coords - centre;
            assert!(
                (f.dot(&axis) - along).abs() < 2e-3,
                "front at {} along, want {along}",
                f.dot(&axis)
            );
            // pitched front-down, the same as at the grasp otherwise
            let pitch = (pose.rotation * axis_in_tcp).z.asin();
            assert!((pitch + params.support_pitch).abs() < 0.02, "pitch {pitch}");
        }
        // the functional point passes the target's centre on the slide (the blade under it)
        let f_in_tcp = to_tcp * tool.functional_point;
        let (fb, fu) = (beside * f_in_tcp, under * f_in_tcp);
        let across = Vector3::z().cross(&axis);
        assert!(((fb.coords - centre).dot(&across)).abs() < 2e-3);
        assert!((fb.coords - centre).dot(&axis) < 0.0 && (fu.coords - centre).dot(&axis) > 0.0);
        // the lift ends level, `support_lift` up, and holds there
        let level = (top.rotation * axis_in_tcp).z;
        assert!(level.abs() < 0.02, "the lifted blade's axis at {level} rad");
        assert!((top.translation.z - under.translation.z - params.support_lift).abs() < 1e-3);
        let Some(Step::Move { trajectory, .. }) = steps.last() else {
            panic!()
        };
        let n = trajectory.points.len();
        let (a, b) = (&trajectory.points[n - 2], &trajectory.points[n - 1]);
        assert_eq!(a.positions, b.positions);
        assert!((b.time - a.time - params.support_hold_s).abs() < 1e-9);
    }

    #[test]
    fn a_flip_sets_the_lifted_blade_down_turns_it_about_the_targets_edge_and_pushes_on() {
        let (p, tool, held, q_lifted) = lifted_spatula();
        let params = PrimitiveParams::default();
        let support = plan_primitive(&p, &q_lifted, Motion::Support, &tool, &params).unwrap();
        let flip = plan_primitive(&p, &q_lifted, Motion::Flip, &tool, &params).unwrap();
        // the support's stages, then the flip's own
        let names = |steps: &[Step]| steps.iter().map(Step::stage).collect::<Vec<_>>();
        assert_eq!(names(&flip)[..support.len()], names(&support)[..]);
        let ends = move_ends(&flip, &p);
        let stages: Vec<Stage> = ends[ends.len() - 4..].iter().map(|(s, _)| *s).collect();
        assert_eq!(
            stages,
            [
                Stage::LowerToSurface,
                Stage::TurnOver,
                Stage::PushOver,
                Stage::Raise
            ]
        );
        let [(_, top), (_, down), (_, turned), (_, pushed), (_, raised)] =
            ends[ends.len() - 5..].try_into().unwrap();
        let held_tool = tool.as_held(&p.ik.chain.forward(&q_lifted));
        let points = held_points(&held_tool, Some(&held.points_in_tcp));
        let lowest = |pose: &Isometry3<f64>| {
            points
                .iter()
                .map(|c| at(pose, c).z)
                .fold(f64::INFINITY, f64::min)
        };
        // set down level, straight below the lift, the tool's underside `flip_low` up
        assert!(down.rotation.angle_to(&top.rotation) < 1e-3);
        let d = top.translation.vector - down.translation.vector;
        assert!(d.x.hypot(d.y) < 1e-3, "{d:?}");
        assert!(
            (lowest(&down) - params.flip_low).abs() < 1e-3,
            "{}",
            lowest(&down)
        );
        // turned by `flip_turn` about the axis of the tool (horizontal, kept where it was)
        let axis_in_tcp = held_tool.grasp.inverse().rotation * held_tool.tool_axis();
        let (a0, a1) = (down.rotation * axis_in_tcp, turned.rotation * axis_in_tcp);
        assert!(
            (a0 - a1).norm() < 1e-3 && a1.z.abs() < 1e-3,
            "{a0:?} {a1:?}"
        );
        let roll = (turned.rotation * down.rotation.inverse()).angle();
        assert!((roll - params.flip_turn).abs() < 1e-3, "turned {roll} rad");
        // about a line at the target's edge across the axis, the blade's height: the tcp kept
        // its distance from it
        let across = Vector3::z().cross(&a1);
        let c = tool.target_centre;
        let r = half_extent_along(&tool.target_size, &across);
        let dist = |pose: &Isometry3<f64>| {
            [1.0, -1.0].map(|side| {
                let pivot = Vector3::new(c.x, c.y, params.flip_low) + across * side * r;
                (pose.translation.vector - pivot).cross(&a1).norm()
            })
        };
        // on the arc about it all the way, not on the chord
        let Some(Step::Move { trajectory, .. }) =
            flip.iter().find(|s| s.stage() == Stage::TurnOver)
        else {
            panic!("no turn over")
        };
        let before = dist(&down);
        let side = (0..2)
            .find(|k| (before[*k] - dist(&turned)[*k]).abs() < 2e-3)
            .expect("the tcp kept its distance from neither edge's line");
        for point in &trajectory.points {
            let d = dist(&p.ik.chain.forward(&point.positions))[side];
            assert!(
                (d - before[side]).abs() < 2e-3,
                "{d} m from the line, {} at the start",
                before[side]
            );
        }
        // pushed on horizontally across the axis, then raised straight up
        let push = pushed.translation.vector - turned.translation.vector;
        assert!((push.norm() - params.flip_push).abs() < 1e-3 && push.z.abs() < 1e-3);
        assert!(push.dot(&a1).abs() < 1e-3);
        let up = raised.translation.vector - pushed.translation.vector;
        assert!((up - Vector3::z() * params.hover).norm() < 1e-3, "{up:?}");
    }

    #[test]
    fn the_blades_front_is_guessed_past_the_functional_point_beside_the_boxs_corners() {
        let g = top_grasp(0.42, 0.14, 0.02, 0.0);
        let (tool, held) = spatula(g);
        let guessed = held_points(&tool, None);
        assert_eq!(guessed.len(), 1);
        let front = g * Point3::from(guessed[0]);
        let want = Point3::new(0.55 + FRONT_PAST_FUNCTIONAL, 0.14, 0.0);
        assert!((front - want).norm() < 1e-9, "{front:?}");
        let all = held_points(&tool, Some(&held.points_in_tcp));
        assert_eq!(all[..8], held.points_in_tcp[..]);
        assert_eq!(all[8], guessed[0]);
        // with perception's outline of the tool, its front is where the outline ends
        let outlined = ToolUse {
            reach: Some(0.07),
            ..tool
        };
        let front = g * Point3::from(held_points(&outlined, None)[0]);
        assert!(
            (front - Point3::new(0.62, 0.14, 0.0)).norm() < 1e-9,
            "{front:?}"
        );
    }

    #[test]
    fn a_round_target_reaches_its_radius_along_any_axis_and_a_long_one_further_along_it() {
        let round = Vector3::new(0.09, 0.09, 0.01);
        let long = Vector3::new(0.20, 0.06, 0.01);
        assert!((half_extent_along(&round, &Vector3::x()) - 0.045).abs() < 1e-12);
        assert!((half_extent_along(&round, &-Vector3::y()) - 0.045).abs() < 1e-12);
        assert!((half_extent_along(&long, &Vector3::x()) - 0.10).abs() < 1e-12);
        assert!((half_extent_along(&long, &Vector3::y()) - 0.03).abs() < 1e-12);
    }

    #[test]
    fn pitching_turns_the_axis_below_the_horizontal_about_the_line_across_it() {
        let r = UnitQuaternion::identity();
        let axis = Vector3::new(0.6, 0.8, 0.0);
        let q = pitched(&r, &axis, 0.3);
        let a = q * axis;
        assert!((a.z + 0.3f64.sin()).abs() < 1e-12, "{a:?}");
        let across = Vector3::z().cross(&axis);
        assert!((q * across - across).norm() < 1e-12);
    }
}
