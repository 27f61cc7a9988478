//! Handover (robot to person): the tool, grasped by its functional part, is carried gently (a
//! long handle swung fast turns in the fingers: `carry_speed`) over the person's hand, with its
//! handle pointing at the hand (along the line from where the tool lay to the hand, which turns
//! the wrist least) and the handle's centre `handover_clearance` above the hand's top ("move to hand");
//! held still ("offer"); held until the person takes it, which the arm feels as a change of the
//! force on its tcp, read from its joint efforts, when the hand presses on the handle ("wait for
//! hand"); let go ("release"); and
//! the arm rises clear ("retreat").

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::{Plan, PrimitiveParams};
use crate::stages::{RefusedGoal, Step};
use crate::status::Stage;

/// Handle directions tried, turned this far (deg) from pointing straight at the hand, in order:
/// the wrist's joint limits may rule out the straight one. The 30 degrees a person takes as
/// "pointing at me" less what a long tool droops in the fingers; when none plans, the task runner
/// tries the next grasp.
const OFFER_TURNS_DEG: [f64; 3] = [0.0, 10.0, -10.0];

pub(crate) fn plan(plan: &mut Plan<'_>, params: &PrimitiveParams) -> Result<(), RefusedGoal> {
    let mut offer = None;
    let mut first_err = None;
    for turn in OFFER_TURNS_DEG {
        let pose = offer_pose(plan.tool, params, turn.to_radians());
        match plan.joint_pose_gently(Stage::MoveToHand, &pose, params.carry_speed) {
            Ok(()) => {
                offer = Some(pose);
                break;
            }
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    let Some(offer) = offer else {
        return Err(first_err.expect("at least one direction was tried"));
    };
    plan.step(Step::Hold {
        stage: Stage::Offer,
        seconds: params.offer_s,
        holding: true,
    });
    plan.step(Step::WaitForTouch {
        stage: Stage::WaitForHand,
        timeout: params.take_timeout_s,
        threshold: params.touch_force,
    });
    let open = plan.planner().config.gripper_open_width;
    let release = plan.planner().gripper(Stage::Release, open, false)?;
    plan.step(release);
    let clear = Translation3::new(0.0, 0.0, params.hover) * offer;
    plan.line_pose(Stage::Retreat, &clear)
}

/// The tcp pose that offers the tool: the grasp turned about the vertical so that the handle
/// (functional part to handle) points from where the tool lay toward the hand, with the handle's
/// centre over the hand's centre, `handover_clearance` above its top; `extra` (rad) turns the
/// handle that much further about the vertical.
pub(crate) fn offer_pose(
    tool: &super::ToolUse,
    params: &PrimitiveParams,
    extra: f64,
) -> Isometry3<f64> {
    let hand = tool.target_centre;
    let to_hand = hand - tool.functional_point;
    let handle_dir = -tool.tool_axis();
    let turn = wrap_angle(to_hand.y.atan2(to_hand.x) - handle_dir.y.atan2(handle_dir.x) + extra);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn) * tool.grasp.rotation;
    let handle_in_tcp = (tool.grasp.inverse() * tool.graspable_point).coords;
    let handle_goal = Point3::new(
        hand.x,
        hand.y,
        tool.target_top() + params.handover_clearance,
    );
    Isometry3::from_parts(
        Translation3::from(handle_goal.coords - rotation * handle_in_tcp),
        rotation,
    )
}

/// `a` in (-pi, pi].
fn wrap_angle(a: f64) -> f64 {
    let t = a.rem_euclid(2.0 * std::f64::consts::PI);
    if t > std::f64::consts::PI {
        t - 2.0 * std::f64::consts::PI
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use crate::stages::Step;
    use nalgebra::Vector2;

    /// A hammer grasped by its head, a hand at (0.50, -0.30): the handle ends over the hand,
    /// pointing at it from where the hammer lay, and the steps are the handover's.
    #[test]
    fn the_handle_is_offered_over_the_hand_pointing_at_it() {
        let p = planner();
        let g = top_grasp(0.53, 0.14, 0.03, 0.0);
        let mut tool = hammer(g);
        tool.target_centre = Point3::new(0.50, -0.30, 0.032);
        tool.target_size = Vector3::new(0.13, 0.30, 0.064);
        let params = PrimitiveParams::default();
        let lifted = Translation3::new(0.0, 0.0, p.config.lift_height) * g;
        let q_lifted = p.ik.solve(&lifted, &HOME).unwrap();
        let steps = plan_handover(&p, &q_lifted, &tool, &params)
            .map_err(|e| e.to_string())
            .unwrap();
        let names: Vec<_> = steps.iter().map(|s| s.stage().as_str()).collect();
        assert_eq!(
            names,
            [
                "move to hand",
                "offer",
                "wait for hand",
                "release",
                "retreat"
            ]
        );
        let held = tool.as_held(&p.ik.chain.forward(&q_lifted));
        let tcp = p.ik.chain.forward(&last_q(&steps[..1]));
        let handle = tcp * (held.grasp.inverse() * tool.graspable_point);
        let head = tcp * (held.grasp.inverse() * tool.functional_point);
        assert!(
            (handle.x - 0.50).abs() < 2e-3 && (handle.y + 0.30).abs() < 2e-3,
            "{handle:?}"
        );
        assert!((handle.z - (0.064 + params.handover_clearance)).abs() < 2e-3);
        // the handle points from the head toward the hand, along where the head lay -> the hand
        let along = (handle - head).xy().normalize();
        let lay_to_hand =
            (Vector2::new(0.50, -0.30) - tool.functional_point.coords.xy()).normalize();
        assert!(
            along.dot(&lay_to_hand) > 10.5f64.to_radians().cos(),
            "{along:?}"
        );
        let Step::WaitForTouch { threshold, .. } = steps[2] else {
            panic!("{:?}", steps[2])
        };
        assert_eq!(threshold, params.touch_force);
    }
}
