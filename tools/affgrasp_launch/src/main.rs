//! affgrasp_launch: see the crate documentation (`src/lib.rs`).

use std::path::Path;
use std::process::ExitCode;

use affgrasp_launch::cli::{Cli, Mode, USAGE};
use affgrasp_launch::commands::{check_programs, command_lines, ProgramEnv};
use affgrasp_launch::exit_code;
use affgrasp_launch::launch_file::resolve;

fn main() -> ExitCode {
    affgrasp_launch::logging::init();
    let cli = match Cli::parse(std::env::args().skip(1)) {
        Ok(Some(c)) => c,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            tracing::error!("{e}\n{USAGE}");
            return ExitCode::from(exit_code::CONFIG);
        }
    };
    let checked = resolve(&cli.file, &cli.arguments)
        .map_err(|e| e.to_string())
        .and_then(|plan| Ok((plan, ProgramEnv::from_env()?)))
        .and_then(|(plan, env)| {
            check_programs(&command_lines(&plan, &env, Path::new("$PARAMS_DIR")))?;
            Ok((plan, env))
        });
    let (plan, env) = match checked {
        Ok(x) => x,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(exit_code::CONFIG);
        }
    };
    match cli.mode {
        Mode::Check => {
            println!("{}: ok, {} nodes", cli.file.display(), plan.nodes.len());
            ExitCode::SUCCESS
        }
        Mode::Print => {
            for c in command_lines(&plan, &env, Path::new("$PARAMS_DIR")) {
                println!("{}", c.display());
            }
            ExitCode::SUCCESS
        }
        Mode::Run => {
            let runtime = match tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
            {
                Ok(r) => r,
                Err(e) => {
                    tracing::error!("cannot start the async runtime: {e}");
                    return ExitCode::from(exit_code::CONFIG);
                }
            };
            ExitCode::from(runtime.block_on(affgrasp_launch::launch::run(plan, env)))
        }
    }
}
