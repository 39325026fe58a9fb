use std::path::PathBuf;
use std::time::Duration;

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A file or folder could not be read.
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The SVG folder could not be created.
    #[error("creating {}", path.display())]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file of outside input could not be read within its limit (its own message says
    /// which file and why).
    #[error(transparent)]
    Input(#[from] scout_types::limited::InputError),
    /// The robot profile does not apply (its own message says where and why).
    #[error("{0}")]
    Profile(String),
    #[error(transparent)]
    World(#[from] scout_sim::WorldError),
    /// `--only NAME` matched none.
    #[error("no world named {0} (--only)")]
    NoSuchWorld(String),
    #[error(transparent)]
    Stack(#[from] scout_stack::StackError),
    #[error(transparent)]
    Telemetry(#[from] scout_telemetry::TelemetryError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error("building the emulators' runtime")]
    EmulatorsRuntime(#[source] std::io::Error),
    #[error("starting the emulators' thread")]
    EmulatorsThread(#[source] std::io::Error),
    #[error("the emulators' thread ended early")]
    EmulatorsEnded(#[source] tokio::sync::oneshot::error::RecvError),
    #[error("binding the emulators' loopback ports")]
    Bind(#[source] std::io::Error),
    #[error("cannot bind a loopback port")]
    NoLoopbackPort,
    #[error("waiting for the emulators' thread")]
    EmulatorsJoin(#[source] tokio::task::JoinError),
    #[error("the emulators' thread panicked")]
    EmulatorsPanicked,
    #[error("the emulators' thread ended without a result")]
    NoResult,
    #[error("the stack did not start")]
    StackNotStarted(#[source] tokio::sync::oneshot::error::RecvError),
    #[error(
        "the stack did not start driving within {0:?} (laser, board link or GPS trust missing)"
    )]
    NotDriving(Duration),
    #[error("the benchmark's goal is not a valid position")]
    GoalPosition,
    #[error("the emulated TiM ended")]
    TimEnded,
    #[error("the emulators' taps ended")]
    TapsEnded,
}
