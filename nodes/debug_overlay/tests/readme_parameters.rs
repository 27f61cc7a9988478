//! The README's parameter table names exactly the fields of `Config` (plus `use_sim_time`).

use debug_overlay::node::Config;
use serde_reflection::{ContainerFormat, Samples, Tracer, TracerConfig};

#[test]
fn readme_parameter_table_matches_config() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let section = readme
        .split("## Parameters")
        .nth(1)
        .expect("a Parameters section");
    let mut documented: Vec<String> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .map(str::to_string)
        .collect();
    documented.sort();
    let mut tracer = Tracer::new(TracerConfig::default());
    tracer.trace_type::<Config>(&Samples::new()).unwrap();
    let registry = tracer.registry().unwrap();
    let Some(ContainerFormat::Struct(fields)) = registry.get("Config") else {
        panic!("Config not traced")
    };
    let mut actual: Vec<String> = fields.iter().map(|f| f.name.clone()).collect();
    actual.push("use_sim_time".into());
    actual.sort();
    assert_eq!(documented, actual);
}
