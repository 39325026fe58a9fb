//! One wiring of the whole actor stack, the same for `scout run` (real devices), `scout sim`,
//! the benchmarks and the system tests (emulated devices behind in-memory pipes).
//!
//! ```text
//! laser ─Scan─► fuzzy ─Avoidance─► arbiter ─DriveCommand─► arm link ─► board
//!   arm link ─Sensors─► arbiter, gps;  arm link ─NMEA─► gps ─GoalDirection─► arbiter
//!   telemetry reads the whole bus and writes Controls (mission, e-stop, config)
//! ```
//!
//! Every channel comes from [`scout_types::bus::channels`]; each actor gets the receivers it
//! reads and the one sender it writes.

use scout_arbiter::{ArbiterChannels, ArbiterHandle};
use scout_arm::ArmHandle;
use scout_fuzzy::FuzzyHandle;
use scout_gps::GpsHandle;
use scout_laser::LaserHandle;
use scout_telemetry::{TelemetryError, TelemetryHandle, TelemetryOptions};
use scout_types::bus::{Bus, Controls, channels};
use scout_types::config::{Config, GpsSource};
use scout_types::io::Connector;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// The two device transports of a stack.
#[derive(Debug)]
pub struct Devices<L: Connector, A: Connector> {
    pub laser: L,
    pub arm: A,
}

/// NMEA chunks in flight between the board link and the GPS actor.
const NMEA_QUEUE: usize = 64;

/// A running stack.
#[derive(Debug)]
pub struct Stack {
    /// Every channel's receiving end.
    pub bus: Bus,
    /// What a user may change (mission, e-stop, config).
    pub controls: Controls,
    pub laser: LaserHandle,
    pub arm: ArmHandle,
    pub gps: GpsHandle,
    pub fuzzy: FuzzyHandle,
    pub arbiter: ArbiterHandle,
    /// `None` when started without a dashboard (headless simulation, benchmarks).
    pub telemetry: Option<TelemetryHandle>,
}

impl Stack {
    /// Starts every actor on `tracker`; they all stop when `token` is cancelled (the arbiter
    /// publishes a stop, the arm link sends it to the board, the laser stops streaming).
    /// `telemetry`: the dashboard/Foxglove/recording options, or `None` for none.
    pub fn start<L: Connector, A: Connector>(
        tracker: &TaskTracker,
        token: CancellationToken,
        config: Config,
        devices: Devices<L, A>,
        telemetry: Option<TelemetryOptions>,
    ) -> Result<Stack, TelemetryError> {
        let serial_gps = config.gps.source == GpsSource::Serial;
        let (gps_path, gps_baud) = (config.gps.serial_path.clone(), config.gps.serial_baud);
        let (bus, controls, tx) = channels(config, tokio::time::Instant::now());
        let (nmea_tx, nmea_rx) = mpsc::channel(NMEA_QUEUE);
        // Telemetry first: if its port is taken, nothing else has started yet.
        let telemetry = match telemetry {
            Some(opts) => Some(TelemetryHandle::spawn(
                tracker,
                token.clone(),
                bus.clone(),
                controls.clone(),
                tx.telemetry_health,
                opts,
            )?),
            None => None,
        };
        let laser = LaserHandle::spawn(
            tracker,
            token.clone(),
            devices.laser,
            bus.config.clone(),
            tx.scan,
            tx.laser_health,
        );
        if serial_gps {
            scout_gps::serial_source(tracker, token.clone(), gps_path, gps_baud, nmea_tx.clone());
        }
        let arm = ArmHandle::spawn(
            tracker,
            token.clone(),
            devices.arm,
            bus.config.clone(),
            bus.drive.clone(),
            tx.sensors,
            tx.link_health,
            nmea_tx,
        );
        let gps = GpsHandle::spawn(
            tracker,
            token.clone(),
            bus.config.clone(),
            nmea_rx,
            bus.sensors.clone(),
            bus.mission.clone(),
            tx.fix,
            tx.goal,
            tx.gps_health,
            tx.nmea,
        );
        let fuzzy = FuzzyHandle::spawn(
            tracker,
            token.clone(),
            bus.config.clone(),
            bus.scan.clone(),
            tx.avoidance,
        );
        let arbiter = ArbiterHandle::spawn(
            tracker,
            token,
            bus.config.clone(),
            ArbiterChannels::from_bus(&bus),
            tx.drive,
            tx.trace,
        );
        Ok(Stack {
            bus,
            controls,
            laser,
            arm,
            gps,
            fuzzy,
            arbiter,
            telemetry,
        })
    }
}

/// The dashboard, Foxglove and recording options of `scout run` and `scout sim`: the
/// `[telemetry]`/`[record]` config with the command line's `--http`, `--token` and `--record`.
pub fn telemetry_options(
    config: &Config,
    http: Option<&str>,
    token: Option<&str>,
    record: Option<&std::path::Path>,
) -> anyhow::Result<TelemetryOptions> {
    use anyhow::Context as _;
    let mut opts = TelemetryOptions::from_config(config)?;
    if let Some(a) = http {
        opts.http_bind = a
            .parse()
            .with_context(|| format!("--http {a:?} is not an address like 127.0.0.1:8080"))?;
    }
    if let Some(t) = token {
        opts.token = Some(t.to_owned());
    }
    if let Some(path) = record {
        opts.record = Some(scout_telemetry::RecordTarget::File(path.to_owned()));
    }
    Ok(opts)
}
