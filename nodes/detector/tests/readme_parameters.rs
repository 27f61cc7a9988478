//! The README's parameter table names exactly the fields of `Config` (plus `use_sim_time`).

use detector::config::Config;
use detector::recognition::Precision;
use detector::recognizer::RecognizerKind;

#[test]
fn readme_parameter_table_matches_config() {
    affgrasp_fixtures::readme::assert_readme_documents::<Config>(
        concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"),
        |t| {
            t.trace_simple_type::<affgrasp_cell::camera_pose::CameraPoseSource>()
                .unwrap();
            t.trace_simple_type::<Precision>().unwrap();
            t.trace_simple_type::<RecognizerKind>().unwrap();
            t.trace_simple_type::<affgrasp_core::depth_filter::DepthProfile>()
                .unwrap();
        },
    );
}
