//! A node README's parameter table against the config it documents: the table names exactly the
//! config's fields and `use_sim_time`, so neither drifts from the other.

use serde::de::DeserializeOwned;
use serde_reflection::{ContainerFormat, Format, Registry, Samples, TracerConfig};

pub use serde_reflection::Tracer;

/// Whether a table row is the header of a parameter table: `| parameter | type | default ...`
/// (or `| name | type | default ...`).
fn is_header(line: &str) -> bool {
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    cells.len() > 4
        && matches!(cells[1], "parameter" | "name")
        && cells[2] == "type"
        && cells[3] == "default"
}

/// The names in a README's first parameter table: every backticked name in each row's first
/// cell (a row may document several, `` `workspace_min`, `workspace_max` ``).
pub fn documented_parameters(readme: &str) -> Vec<String> {
    let rows = readme
        .lines()
        .skip_while(|l| !is_header(l))
        .skip(2) // the header and its |---| line
        .take_while(|l| l.starts_with('|'));
    let mut names = vec![];
    for row in rows {
        let first = row.split('|').nth(1).unwrap_or("");
        names.extend(first.split('`').skip(1).step_by(2).map(str::to_string));
    }
    names
}

/// The fields of struct `name` in `registry`, a nested struct's as `outer.inner` (as ROS names
/// nested parameters).
fn struct_fields(registry: &Registry, name: &str, prefix: &str) -> Vec<String> {
    let Some(ContainerFormat::Struct(fields)) = registry.get(name) else {
        panic!("{name} is not a struct in the trace: {registry:?}")
    };
    let mut out = vec![];
    for f in fields {
        let full = format!("{prefix}{}", f.name);
        match &f.value {
            Format::TypeName(inner)
                if matches!(registry.get(inner), Some(ContainerFormat::Struct(_))) =>
            {
                out.extend(struct_fields(registry, inner, &format!("{full}.")));
            }
            _ => out.push(full),
        }
    }
    out
}

/// The field names of `T` as serde sees them, a nested struct's fields as `outer.inner`; `enums`
/// traces the enums its fields hold first (`|t| { t.trace_simple_type::<Mode>().unwrap(); }`), so
/// that the struct's trace can pick a variant.
pub fn config_fields<T: DeserializeOwned>(enums: impl FnOnce(&mut Tracer)) -> Vec<String> {
    let mut tracer = Tracer::new(TracerConfig::default());
    enums(&mut tracer);
    tracer
        .trace_type::<T>(&Samples::new())
        .expect("the config traces");
    let registry = tracer.registry().expect("a complete trace");
    let name = std::any::type_name::<T>()
        .rsplit("::")
        .next()
        .unwrap_or_default();
    struct_fields(&registry, name, "")
}

/// Panics unless the README at `readme_path` documents exactly `T`'s fields and `use_sim_time`.
pub fn assert_readme_documents<T: DeserializeOwned>(
    readme_path: &str,
    enums: impl FnOnce(&mut Tracer),
) {
    let readme = std::fs::read_to_string(readme_path)
        .unwrap_or_else(|e| panic!("cannot read {readme_path}: {e}"));
    let mut documented = documented_parameters(&readme);
    assert!(
        !documented.is_empty(),
        "{readme_path} has no parameter table"
    );
    documented.sort();
    let mut actual = config_fields::<T>(enums);
    actual.push("use_sim_time".into());
    actual.sort();
    assert_eq!(
        documented, actual,
        "{readme_path}: the parameter table and the config differ"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_parameter_table_is_read_with_every_name_of_a_row() {
        let readme = "# x\n\n| direction | topic | type |\n|---|---|---|\n| in | `/a` | t |\n\n\
                      | parameter | type | default | unit |\n|---|---|---|---|\n\
                      | `rate_hz` | float | 5.0 | Hz |\n| `lo`, `hi` | float[3] | | m |\n\ntext `not_a_param`\n";
        assert_eq!(documented_parameters(readme), ["rate_hz", "lo", "hi"]);
        assert!(documented_parameters("no table here").is_empty());
    }

    #[derive(serde::Deserialize)]
    #[allow(dead_code)]
    enum Mode {
        Fast,
        Slow,
    }

    #[derive(serde::Deserialize)]
    #[allow(dead_code)]
    struct Section {
        depth: u32,
        name: String,
    }

    #[derive(serde::Deserialize)]
    #[allow(dead_code)]
    struct Config {
        rate_hz: f64,
        mode: Mode,
        camera: Section,
    }

    #[test]
    fn config_fields_are_traced_with_their_enums_and_nested_sections() {
        let f = config_fields::<Config>(|t| {
            t.trace_simple_type::<Mode>().unwrap();
        });
        assert_eq!(f, ["rate_hz", "mode", "camera.depth", "camera.name"]);
    }
}
