//! Pour (cup, pan: the contain affordance): the container, carried level over the target with
//! its bottom `carry_clearance` above the target's top ("move above target"), is tipped about
//! the horizontal line from its handle to its functional part to the brink of spilling ("tip"),
//! on to `pour_angle` ("pour"), held there while its contents run out ("drain"), and turned
//! level again ("untip").
//!
//! The contents run out over the lowest point of the rim, which the tip moves sideways by up to
//! the container's radius: the tip and the pour also shift the container so that this point is
//! over the target's centre, at least `lip_clearance` above its top, at the brink and at the full
//! tip. The rim is taken from perception: a circle about the functional part's centroid (the
//! container's axis, seen from above) at the top of the detector's box of the tool, its radius
//! half the box's narrower side. Of the two ways to tip and the angles of [`LESS_DEG`], the first
//! that plans within the limits is taken.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{Plan, PrimitiveParams, ToolUse};
use crate::body::HeldTool;
use crate::stages::{RefusedGoal, Step};
use crate::status::Stage;

/// How much less than `pour_angle` (deg) a tip may turn, tried in order when the wrist's joint
/// limits rule out the full one: a held container also turns a little in the fingers, so the
/// full tip is what empties it for sure.
pub(crate) const LESS_DEG: [f64; 3] = [0.0, 15.0, 25.0];

/// The tip, tipped this far (rad), has the mouth at the brink of spilling: round items roll out
/// past 90 degrees. The lowest point of the rim is put over the target at this angle and again
/// at the full one.
const BRINK: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// Points on the rim, for the lowest one.
const RIM_POINTS: usize = 36;

pub(crate) fn plan(plan: &mut Plan<'_>, params: &PrimitiveParams) -> Result<(), RefusedGoal> {
    let level = plan.tcp();
    let axis = Unit::new_normalize(plan.tool.tool_axis());
    let rim = plan
        .planner()
        .limits
        .held
        .as_ref()
        .map(|held| rim_in_tcp(plan.tool, held))
        .unwrap_or_default();
    let tool = plan.tool;
    let at = |angle: f64| {
        over_target(
            &tipped(&level, &axis, angle),
            &rim,
            tool,
            params.lip_clearance,
        )
    };
    // Each way to tip, with each angle, until one plans: the tip to the brink, then the pour.
    let mut first_err = None;
    let start = plan.checkpoint();
    let poured = LESS_DEG.iter().find_map(|less| {
        [1.0, -1.0].into_iter().find_map(|sign| {
            plan.rewind(&start);
            let planned = plan
                .line_pose(Stage::Tip, &at(sign * BRINK))
                .and_then(|()| {
                    plan.line_pose(
                        Stage::Pour,
                        &at(sign * (params.pour_angle - less.to_radians())),
                    )
                });
            match planned {
                Ok(()) => Some(()),
                Err(e) => {
                    first_err.get_or_insert(e);
                    None
                }
            }
        })
    });
    if poured.is_none() {
        plan.rewind(&start);
        return Err(first_err.expect("at least one tip was tried"));
    }
    plan.step(Step::Hold {
        stage: Stage::Drain,
        seconds: params.pour_s,
        holding: true,
    });
    plan.line_pose(Stage::Untip, &level)
}

/// `level` turned by `angle` (rad) about the world line through its origin along `axis`.
fn tipped(level: &Isometry3<f64>, axis: &Unit<Vector3<f64>>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        level.translation,
        UnitQuaternion::from_axis_angle(axis, angle) * level.rotation,
    )
}

/// The container's rim in the tcp frame (see the module's description); empty when the box
/// says nothing.
pub(crate) fn rim_in_tcp(tool: &ToolUse, held: &HeldTool) -> Vec<Point3<f64>> {
    let corners: Vec<Point3<f64>> = held
        .points_in_tcp
        .iter()
        .map(|p| tool.grasp * Point3::from(*p))
        .collect();
    let (Some(lo), Some(hi)) = (
        corners.iter().copied().reduce(|a, b| a.inf(&b)),
        corners.iter().copied().reduce(|a, b| a.sup(&b)),
    ) else {
        return Vec::new();
    };
    let r = (hi.x - lo.x).min(hi.y - lo.y) / 2.0;
    let c = tool.functional_point;
    let to_tcp = tool.grasp.inverse();
    (0..RIM_POINTS)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / RIM_POINTS as f64;
            to_tcp * Point3::new(c.x + r * t.cos(), c.y + r * t.sin(), hi.z)
        })
        .collect()
}

/// `pose` moved so that the lowest point of `rim` (tcp frame) is over the target's centre, at
/// least `clearance` above its top: tipped past level, that point is the container's lowest.
fn over_target(
    pose: &Isometry3<f64>,
    rim: &[Point3<f64>],
    tool: &ToolUse,
    clearance: f64,
) -> Isometry3<f64> {
    let Some(lip) = rim
        .iter()
        .map(|p| pose * p)
        .min_by(|a, b| a.z.total_cmp(&b.z))
    else {
        return *pose;
    };
    let c = tool.target_centre;
    let up = (tool.target_top() + clearance - lip.z).max(0.0);
    Translation3::new(c.x - lip.x, c.y - lip.y, up) * pose
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use super::{rim_in_tcp, LESS_DEG};
    use crate::body::HeldTool;
    use crate::stages::Step;

    /// A mug standing with its handle toward +x: the loop's top bar grasped from above at
    /// 78 mm, the contain part's visible centroid 55 mm toward the mug's axis; a bowl 6 cm high.
    fn mug(grasp: Isometry3<f64>) -> ToolUse {
        ToolUse {
            grasp,
            functional_point: Point3::new(0.385, 0.16, 0.05),
            graspable_point: Point3::new(0.44, 0.16, 0.075),
            target_centre: Point3::new(0.56, -0.10, 0.03),
            target_size: Vector3::new(0.14, 0.14, 0.06),
            reach: None,
        }
    }

    fn tcp_at_end(p: &Planner, steps: &[Step], stage: Stage) -> Isometry3<f64> {
        let i = steps.iter().position(|s| s.stage() == stage).unwrap();
        p.ik.chain.forward(&last_q(&steps[..=i]))
    }

    #[test]
    fn the_mug_is_carried_over_the_bowl_tipped_about_its_handle_line_and_levelled_again() {
        let g = top_grasp(0.44, 0.16, 0.075, std::f64::consts::PI);
        let tool = mug(g);
        // the detector's box of the mug: 9 cm high, 8.3 cm across, its handle along +x
        let held = HeldTool::from_box(
            &g,
            &Point3::new(0.40, 0.16, 0.045),
            &Vector3::new(0.112, 0.083, 0.09),
        )
        .unwrap();
        let p = planner().holding(held.clone());
        let params = PrimitiveParams::default();
        let lifted = Translation3::new(0.0, 0.0, p.config.lift_height) * g;
        let q_lifted = p.ik.solve(&lifted, &HOME).unwrap();
        let steps = plan_primitive(&p, &q_lifted, Motion::Pour, &tool, &params).unwrap();
        let stages: Vec<Stage> = steps.iter().map(Step::stage).collect();
        assert_eq!(
            stages,
            [
                Stage::MoveAboveTarget,
                Stage::Tip,
                Stage::Pour,
                Stage::Drain,
                Stage::Untip
            ]
        );
        let carried = |tcp: &Isometry3<f64>, pt: Point3<f64>| tcp * (g.inverse() * pt);
        // over the bowl: the mug's axis above the bowl's centre, its underside (the table it
        // stood on) the carry clearance above the rim
        let above = tcp_at_end(&p, &steps, Stage::MoveAboveTarget);
        let f = carried(&above, tool.functional_point);
        assert!(
            (f.x - 0.56).abs() < 2e-3 && (f.y + 0.10).abs() < 2e-3,
            "{f:?}"
        );
        let underside = carried(&above, Point3::new(0.44, 0.16, 0.0)).z;
        assert!(
            (underside - (0.06 + params.carry_clearance)).abs() < 2e-3,
            "underside at {underside}"
        );
        // tipped by the pour angle about the horizontal handle-to-axis line, the tcp in place
        let tipped = tcp_at_end(&p, &steps, Stage::Pour);
        let turn = tipped.rotation * above.rotation.inverse();
        let full = params.pour_angle.to_degrees();
        let turned = turn.angle().to_degrees();
        assert!(
            LESS_DEG
                .iter()
                .any(|less| (turned - (full - less)).abs() < 0.1),
            "{turned}"
        );
        let axis = turn.axis().unwrap();
        assert!(axis.cross(&tool.tool_axis()).norm() < 1e-3, "{axis:?}");
        // the rim's lowest point, where the beans run out, over the bowl's centre, above its rim
        let rim = rim_in_tcp(&tool, &held);
        assert_eq!(rim.len(), 36);
        let lip = rim
            .iter()
            .map(|q| tipped * q)
            .min_by(|a, b| a.z.total_cmp(&b.z))
            .unwrap();
        assert!(
            (lip.x - 0.56).abs() < 1e-3 && (lip.y + 0.10).abs() < 1e-3,
            "{lip:?}"
        );
        assert!(lip.z >= 0.06 + params.lip_clearance - 1e-3, "{lip:?}");
        // the drain holds still, holding; then level again where it was
        assert!(matches!(
            steps[3],
            Step::Hold { holding: true, seconds, .. } if seconds == params.pour_s
        ));
        let level = tcp_at_end(&p, &steps, Stage::Untip);
        assert!(level.rotation.angle_to(&above.rotation) < 1e-3);
    }
}
