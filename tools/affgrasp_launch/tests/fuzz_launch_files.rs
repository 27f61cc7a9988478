//! Property test (proptest) on launch files: whatever the text, the parser answers Ok or a typed
//! error that names the file, and never panics (cases per target: `affgrasp_fuzz`).

use std::path::Path;

use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_fuzz::{edited, fuzz};
use affgrasp_launch::launch_file::LaunchFile;

const FULL_CELL: &str = include_str!("../../../launch_configs/full_cell.yaml");

#[test]
fn fuzz_launch_file_parser() {
    let path = Path::new("fuzzed.yaml");
    let strategy = prop_oneof![edited(FULL_CELL), any::<String>()];
    fuzz(
        "launch file parser",
        strategy,
        |text| match LaunchFile::parse(&text, path) {
            Ok(_) => Ok(true),
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(
                    msg.contains("fuzzed.yaml"),
                    "the error names the file: {msg}"
                );
                Ok(false)
            }
        },
    );
}
