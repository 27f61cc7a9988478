//! Pound (hammer): from above the target, strikes that bring the head's striking face (the side
//! that lay on the table, facing down in a top grasp) just below the target's top, rest there a
//! moment so that the head arrives, and raise it again.

use super::{Plan, PrimitiveParams};
use crate::stages::RefusedGoal;
use crate::status::Stage;

pub(crate) fn plan(plan: &mut Plan<'_>, params: &PrimitiveParams) -> Result<(), RefusedGoal> {
    // The functional point is the head's visible top: the face is its depth below.
    let strike = plan.tool.functional_depth() - params.strike_press;
    for _ in 0..params.strikes {
        plan.line_settled(Stage::Strike, strike, 0.0, params.strike_settle)?;
        plan.line(Stage::Raise, params.hover, 0.0)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use std::f64::consts::PI;

    /// Whichever of the two grasp variants the pick carried out, the strikes bring the head over
    /// the target and its striking face (the side that lay on the table) just below the top.
    #[test]
    fn strikes_put_the_striking_face_on_the_target_whichever_variant_was_picked() {
        let p = planner();
        let g = top_grasp(0.42, 0.13, 0.019, 0.0);
        let tool = hammer(g);
        let params = PrimitiveParams::default();
        for variant in [
            g,
            g * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI),
        ] {
            // the pick of exactly this variant (plan_pick chooses between the two itself)
            let lifted = Translation3::new(0.0, 0.0, p.config.lift_height) * variant;
            let q_lifted = p.ik.solve(&lifted, &HOME).unwrap();
            let steps =
                super::super::plan_primitive(&p, &q_lifted, Motion::Pound, &tool, &params).unwrap();
            let strike = steps.iter().find(|s| s.stage() == Stage::Strike).unwrap();
            let Step::Move { trajectory, .. } = strike else {
                panic!("{strike:?}")
            };
            // it ends resting at its goal
            let n = trajectory.points.len();
            let (a, b) = (&trajectory.points[n - 2], &trajectory.points[n - 1]);
            assert_eq!(a.positions, b.positions);
            assert!((b.time - a.time - params.strike_settle).abs() < 1e-9);
            let tcp = p.ik.chain.forward(&last_q(std::slice::from_ref(strike)));
            let head = tcp * (variant.inverse() * tool.functional_point);
            assert!(
                (head.x - 0.55).abs() < 2e-3 && (head.y + 0.08).abs() < 2e-3,
                "{head:?}"
            );
            // the head's top 27 mm above its face, the face 3 mm below the nail's top
            let face = head.z - 0.027;
            assert!(
                (face - (0.047 - params.strike_press)).abs() < 1e-3,
                "face at {face}"
            );
        }
    }
}
