//! The README's parameter table names exactly the fields of `Config` (plus `use_sim_time`).

use gat_segmenter::config::Config;
use gat_segmenter::model::Precision;

#[test]
fn readme_parameter_table_matches_config() {
    affgrasp_fixtures::readme::assert_readme_documents::<Config>(
        concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"),
        |t| {
            t.trace_simple_type::<affgrasp_cell::camera_pose::CameraPoseSource>()
                .unwrap();
            t.trace_simple_type::<Precision>()
                .expect("Precision traces");
        },
    );
}
