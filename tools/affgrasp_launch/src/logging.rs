//! The launcher's own log lines go to stdout, among its nodes' lines, as `[launch] message`
//! (`[launch] warning: ...`, `[launch] error: ...`). Filtered by `RUST_LOG` (default `info`;
//! RustDDS, used here only to watch discovery, is silenced unless asked for).

use std::fmt;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::EnvFilter;

/// The prefix of the launcher's own lines.
pub const PREFIX: &str = "[launch]";

struct LaunchFormat;

impl<S, N> FormatEvent<S, N> for LaunchFormat
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        let meta = event.metadata();
        write!(writer, "{PREFIX} ")?;
        match *meta.level() {
            Level::ERROR => write!(writer, "error: ")?,
            Level::WARN => write!(writer, "warning: ")?,
            Level::INFO => {}
            other => write!(writer, "{other} ")?,
        }
        if !meta.target().starts_with("affgrasp_launch") {
            write!(writer, "{}: ", meta.target())?;
        }
        ctx.field_format().format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

pub fn init() {
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds=off,ros2_client=error"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stdout)
        .with_ansi(false)
        .event_format(LaunchFormat)
        .try_init();
}
