use crate::StackError;
use scout_telemetry::{RecordTarget, TelemetryOptions};
use scout_types::config::Config;
use std::path::Path;

/// The dashboard, Foxglove and recording options of `scout run` and `scout sim`: the
/// `[telemetry]`/`[record]` config with the command line's `--http`, `--token` and `--record`.
pub fn telemetry_options(
    config: &Config,
    http: Option<&str>,
    token: Option<&str>,
    record: Option<&Path>,
) -> Result<TelemetryOptions, StackError> {
    let mut opts = TelemetryOptions::from_config(config).map_err(StackError::TelemetryConfig)?;
    if let Some(a) = http {
        opts.http_bind = a.parse().map_err(|source| StackError::HttpAddress {
            addr: a.to_owned(),
            source,
        })?;
    }
    if let Some(t) = token {
        opts.token = Some(t.to_owned());
    }
    if let Some(path) = record {
        opts.record = Some(RecordTarget::File(path.to_owned()));
    }
    Ok(opts)
}
