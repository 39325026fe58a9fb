//! `scout config check [FILE]` and `scout config show`: validate a configuration, or print the
//! effective one (all layers merged) as TOML.

use scout_config::{FileChoice, Origin, Sources};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit code of an invalid configuration (every command uses it, `config check` included).
pub const EXIT_INVALID: u8 = 2;

#[derive(Debug, clap::Subcommand)]
pub enum ConfigCmd {
    /// Validate the configuration: FILE (or --config, or config/scout.toml if present) with the
    /// SCOUT_ environment variables and --set on top. Exit 0 when valid; otherwise every
    /// problem on stderr (key, value, valid range, file:line or variable) and exit 2.
    Check {
        /// The file to check (takes the place of --config).
        file: Option<PathBuf>,
    },
    /// Print the effective configuration (every layer merged) as TOML on stdout.
    Show {
        /// Explain every key: what it does, unit, default, valid range, and where its value
        /// came from when it is not the default.
        #[arg(long)]
        commented: bool,
        /// Ignore the file, the environment and --set: print the built-in defaults.
        /// `scout config show --commented --defaults > config/scout.toml` regenerates the file.
        #[arg(long)]
        defaults: bool,
    },
}

/// Overridden keys listed one by one in the `ok` line; more are counted.
const MAX_LISTED: usize = 10;

/// What `config check` found valid: the file (or the built-in defaults), and every key set
/// by the environment or `--set` with its source, so that "ok" never hides an override.
fn checked_sources(loaded: &scout_config::Loaded) -> String {
    let base = loaded
        .file
        .as_ref()
        .map_or("built-in defaults".to_owned(), |p| p.display().to_string());
    let over: Vec<String> = loaded
        .overrides()
        .into_iter()
        .filter(|(_, o)| !matches!(o, Origin::File { .. } | Origin::Default))
        .map(|(k, o)| format!("{k} from {o}"))
        .collect();
    match over.len() {
        0 => base,
        n if n <= MAX_LISTED => format!("{base}, with {}", over.join(", ")),
        n => format!(
            "{base}, with {} and {} more keys from the environment or --set",
            over[..MAX_LISTED].join(", "),
            n - MAX_LISTED
        ),
    }
}

/// Runs a `config` subcommand. `file` and `sets` are the global `--config` and `--set`.
pub fn run(cmd: ConfigCmd, file: Option<PathBuf>, sets: Vec<String>) -> ExitCode {
    match cmd {
        ConfigCmd::Check { file: checked } => {
            let sources = Sources::from_process(checked.or(file), sets);
            match scout_config::load(&sources) {
                Ok(loaded) => {
                    println!("ok: {}", checked_sources(&loaded));
                    ExitCode::SUCCESS
                }
                Err(errors) => {
                    for e in errors.iter() {
                        eprintln!("error: {e}");
                    }
                    eprintln!("{} problem(s) found", errors.len());
                    ExitCode::from(EXIT_INVALID)
                }
            }
        }
        ConfigCmd::Show {
            commented,
            defaults,
        } => {
            let sources = if defaults {
                Sources {
                    file: FileChoice::None,
                    ..Sources::defaults_only()
                }
            } else {
                Sources::from_process(file, sets)
            };
            let loaded = match scout_config::load(&sources) {
                Ok(l) => l,
                Err(errors) => {
                    for e in errors.iter() {
                        eprintln!("error: {e}");
                    }
                    return ExitCode::from(EXIT_INVALID);
                }
            };
            let text = match (commented, defaults) {
                (true, true) => scout_config::commented_toml(&loaded.config),
                (true, false) => scout_config::commented_toml_with_origins(&loaded),
                (false, _) => scout_config::to_toml(&loaded.config),
            };
            // A closed pipe (`| head`) is not an error worth a message.
            let _ = std::io::stdout().lock().write_all(text.as_bytes());
            ExitCode::SUCCESS
        }
    }
}
