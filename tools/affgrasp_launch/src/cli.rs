//! The launcher's command line.

use std::path::PathBuf;

use crate::launch_file::parse_cli_argument;

pub const USAGE: &str = "usage: affgrasp_launch [--check] [--print] FILE.yaml [NAME:=VALUE ...]
  --check   resolve and validate the launch file and its programs, print \"FILE: ok, N nodes\"
  --print   print each node's resolved command line and parameters, start nothing
environment: AFFGRASP_BIN_DIR (Rust node binaries; default: the launcher's directory),
             AFFGRASP_PYTHON (default: python3), ROS_DOMAIN_ID, RUST_LOG";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Run,
    Check,
    Print,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Cli {
    pub mode: Mode,
    pub file: PathBuf,
    pub arguments: Vec<(String, String)>,
}

impl Cli {
    /// Parses the arguments after the program name; `Ok(None)` for `--help`.
    pub fn parse<I, S>(args: I) -> Result<Option<Cli>, String>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut check = false;
        let mut print = false;
        let mut file = None;
        let mut arguments = Vec::new();
        for a in args.into_iter().map(Into::into) {
            match a.as_str() {
                "-h" | "--help" => return Ok(None),
                "--check" => check = true,
                "--print" => print = true,
                s if s.starts_with('-') => return Err(format!("unknown option `{s}`")),
                s if s.contains(":=") => match parse_cli_argument(s) {
                    Some(kv) => arguments.push(kv),
                    None => return Err(format!("`{s}` is not of the form NAME:=VALUE")),
                },
                s if file.is_none() => file = Some(PathBuf::from(s)),
                s => {
                    return Err(format!(
                        "unexpected `{s}`: one launch file only, arguments as NAME:=VALUE"
                    ))
                }
            }
        }
        let file = file.ok_or("no launch file given")?;
        let mode = match (check, print) {
            (true, true) => return Err("give --check or --print, not both".into()),
            (true, false) => Mode::Check,
            (false, true) => Mode::Print,
            (false, false) => Mode::Run,
        };
        Ok(Some(Cli {
            mode,
            file,
            arguments,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_modes_file_and_arguments() {
        let c = Cli::parse(["--check", "a.yaml", "rate:=30", "x:=a:=b"])
            .unwrap()
            .unwrap();
        assert_eq!(c.mode, Mode::Check);
        assert_eq!(c.file, PathBuf::from("a.yaml"));
        assert_eq!(
            c.arguments,
            vec![("rate".into(), "30".into()), ("x".into(), "a:=b".into())]
        );
        assert_eq!(Cli::parse(["a.yaml"]).unwrap().unwrap().mode, Mode::Run);
        assert_eq!(
            Cli::parse(["--print", "a.yaml"]).unwrap().unwrap().mode,
            Mode::Print
        );
        assert_eq!(Cli::parse(["--help"]).unwrap(), None);
    }

    #[test]
    fn rejects_bad_command_lines() {
        assert!(Cli::parse(Vec::<String>::new())
            .unwrap_err()
            .contains("no launch file"));
        assert!(Cli::parse(["--frob", "a.yaml"])
            .unwrap_err()
            .contains("--frob"));
        assert!(Cli::parse(["a.yaml", "b.yaml"])
            .unwrap_err()
            .contains("b.yaml"));
        assert!(Cli::parse(["a.yaml", ":=3"]).is_err());
        assert!(Cli::parse(["--check", "--print", "a.yaml"]).is_err());
    }
}
