//! `scout nmea check FILE... [--json]`: replays NMEA logs through exactly the ingestion of the
//! GPS actor (`scout_gps::check_file`: framer, `nmea::parse_str`, epoch assembler, acceptance
//! with hysteresis). This module only parses arguments and prints.

use scout_types::config::Config;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tokio_util::sync::CancellationToken;

#[derive(Debug, clap::Subcommand)]
pub enum NmeaCmd {
    /// Replay NMEA logs through the GPS ingestion and summarise each.
    ///
    /// Per file: lines; sentences parsed (good checksum, read by the parser) and ignored
    /// (good checksum, unknown/proprietary type); errors by kind (checksum, non_ascii,
    /// too_long, truncated, no_checksum, parse, out_of_range); fixes (distinct UTC times of
    /// epochs with a valid position from a good-checksum sentence, each time counted once
    /// wherever it recurs); trusted fixes (also passing the acceptance
    /// rules and hysteresis of `[gps]`); the highest fix rate (most fixes in one UTC second);
    /// the first and last trusted fix. A last line without a newline is read; a line longer
    /// than 1 MiB (not a log, or a file that never ends) fails that file. Acceptance runs
    /// on the receiver's UTC time, so a log replays as it was recorded. With --json, one object per file and line:
    /// {"file","lines","sentences","errors":{kind:n},"ignored","fixes","trusted",
    /// "max_rate_hz","first_trusted","last_trusted","rejected":{reason:n}}.
    /// Exit codes: 0 when every file was read; 1 when a file could not be read (reported in
    /// place, as {"file","error"} with --json); 130 when interrupted.
    Check {
        /// NMEA log files (binary and comment lines are fine: they are counted, not fatal)
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
        /// One JSON summary object per file instead of text
        #[arg(long)]
        json: bool,
    },
}

pub async fn run(
    cmd: NmeaCmd,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    let NmeaCmd::Check { files, json } = cmd;
    let config = std::sync::Arc::new(config);
    let mut failed = false;
    for (i, file) in files.into_iter().enumerate() {
        if token.is_cancelled() {
            return Ok(ExitCode::from(130));
        }
        let cfg = config.clone();
        let path = file.clone();
        // A log of megabytes is tens of milliseconds of CPU: off the async threads.
        let result =
            tokio::task::spawn_blocking(move || scout_gps::check_file(&path, &cfg)).await?;
        let mut out = std::io::stdout().lock();
        match result {
            Ok(summary) if json => writeln!(out, "{}", serde_json::to_string(&summary)?)?,
            Ok(summary) => {
                if i > 0 {
                    writeln!(out)?;
                }
                writeln!(out, "{summary}")?;
            }
            Err(e) => {
                failed = true;
                if json {
                    let obj = serde_json::json!({ "file": file.display().to_string(), "error": e.to_string() });
                    writeln!(out, "{obj}")?;
                } else {
                    drop(out);
                    eprintln!("scout nmea check: {e}");
                }
            }
        }
    }
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
