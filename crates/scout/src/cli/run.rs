//! `scout run`: the stack on the real devices.
//!
//! Opens the TiM (USB or TCP) and the ARM board (serial or TCP) as the config says, starts the
//! same [`Stack`] as the simulator, and holds the emergency stop engaged until the pre-flight
//! checks pass and a goal is set (from `--goal` or the dashboard): scanner identified with a
//! usable firmware, board handshake done, GPS trusted, compass plausible. A missing device is
//! retried by its actor with backoff; this loop says what it is waiting for every few seconds.
//! On cancellation (SIGINT/SIGTERM, handled in `main.rs`) the actors stop in order: the
//! arbiter publishes a stop, the link sends it to the board, the laser stops streaming and
//! releases the USB interface; this function returns within one second.

use scout_arm::SerialConnector;
use scout_laser::UsbConnector;
use scout_stack::{Devices, Stack};
use scout_types::GeoPoint;
use scout_types::config::{ArmTransport, Config, LaserTransport};
use scout_types::health::LinkState;
use scout_types::io::{BoxDuplex, Connector, TcpConnector};
use std::io;
use std::process::ExitCode;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// How long the actors may take to stop: the process must end within a second of SIGTERM.
const SHUTDOWN_DEADLINE: Duration = Duration::from_millis(900);

/// `scout run` options.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// A goal (repeat for waypoints, visited in order): LAT,LON in degrees
    #[arg(long = "goal", value_name = "LAT,LON", value_parser = parse_geo)]
    pub goals: Vec<GeoPoint>,
    /// A mission file: GPX (route, waypoints or track), GeoJSON (LineString or Points) or a
    /// TOML list; see docs/operations.md, "Planning a mission"
    #[arg(long, value_name = "FILE", conflicts_with = "goals")]
    pub mission: Option<std::path::PathBuf>,
    /// Fly the --mission even when its first waypoint is farther than mission.max_leg_m
    /// from the robot (without it, such a mission is refused)
    #[arg(long)]
    pub yes: bool,
    /// Dashboard address [default: telemetry.http_bind]
    #[arg(long, value_name = "ADDR")]
    pub http: Option<String>,
    /// Dashboard bearer token [default: telemetry.token]
    #[arg(long)]
    pub token: Option<String>,
    /// Record this run to one MCAP file, for `scout replay` and Foxglove (also with
    /// --headless) [default: with the dashboard, a file per run in record.dir when
    /// record.enabled; headless, none]
    #[arg(long, value_name = "FILE")]
    pub record: Option<std::path::PathBuf>,
    /// No dashboard or Foxglove (and no recording unless --record)
    #[arg(long)]
    pub headless: bool,
}

fn parse_geo(s: &str) -> Result<GeoPoint, String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: expected LAT,LON, e.g. 51.0003,7.0001"))?;
    let lat: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("latitude {a:?} is not a number"))?;
    let lon: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("longitude {b:?} is not a number"))?;
    GeoPoint::new(lat, lon).ok_or_else(|| format!("{lat}, {lon} is not a WGS84 position"))
}

/// One of the real transports.
#[derive(Debug)]
pub enum DeviceConnector {
    Usb(UsbConnector),
    Tcp(TcpConnector),
    Serial(SerialConnector),
}

impl Connector for DeviceConnector {
    async fn connect(&self) -> io::Result<BoxDuplex> {
        match self {
            Self::Usb(c) => c.connect().await,
            Self::Tcp(c) => c.connect().await,
            Self::Serial(c) => c.connect().await,
        }
    }

    fn describe(&self) -> String {
        match self {
            Self::Usb(c) => c.describe(),
            Self::Tcp(c) => c.describe(),
            Self::Serial(c) => c.describe(),
        }
    }
}

/// The laser and board connectors the config describes.
pub fn connectors(config: &Config) -> Devices<DeviceConnector, DeviceConnector> {
    let laser = match config.laser.transport {
        LaserTransport::Usb => {
            DeviceConnector::Usb(UsbConnector::from_serial(&config.laser.usb_serial))
        }
        LaserTransport::Tcp => DeviceConnector::Tcp(TcpConnector {
            addr: config.laser.tcp_addr.clone(),
            timeout: Duration::from_secs_f64(config.laser.connect_timeout_s),
        }),
    };
    let arm = match config.arm.transport {
        ArmTransport::Serial => DeviceConnector::Serial(SerialConnector {
            path: config.arm.serial_path.clone(),
            baud: config.arm.serial_baud,
        }),
        ArmTransport::Tcp => DeviceConnector::Tcp(TcpConnector {
            addr: config.arm.tcp_addr.clone(),
            timeout: Duration::from_secs_f64(config.arm.connect_timeout_s),
        }),
    };
    Devices { laser, arm }
}

/// The pre-flight checks, each `Err(what is missing)` until it passes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Preflight {
    pub scanner: Result<String, String>,
    pub board: Result<String, String>,
    pub gps: Result<String, String>,
    pub compass: Result<String, String>,
    pub goal: Result<String, String>,
}

impl Preflight {
    /// The checks on the stack's present state.
    pub fn of(stack: &Stack, laser: &str, arm: &str) -> Self {
        let bus = &stack.bus;
        let lh = bus.laser_health.borrow().clone();
        let scanner = match (lh.state, &lh.device) {
            (LinkState::Connected, Some(d)) if lh.scans > 0 => {
                Ok(format!("{d}, {} scans", lh.scans))
            }
            (LinkState::Refused, d) => Err(format!(
                "{laser}: {} refused ({})",
                d.as_deref().unwrap_or("scanner"),
                lh.errors
                    .last_message
                    .as_deref()
                    .unwrap_or("unusable firmware")
            )),
            (LinkState::Connected, Some(d)) => Err(format!("{d}: no scan yet")),
            (state, _) => Err(format!(
                "waiting for the scanner on {laser} ({state:?}{})",
                lh.errors
                    .last_message
                    .as_deref()
                    .map(|m| format!(": {m}"))
                    .unwrap_or_default()
            )),
        };
        let kh = bus.link_health.borrow().clone();
        let board = match (kh.state, &kh.board) {
            (LinkState::Connected, Some(b)) => Ok(b.clone()),
            (state, _) => Err(format!(
                "waiting for the ARM board on {arm} ({state:?}{})",
                kh.errors
                    .last_message
                    .as_deref()
                    .map(|m| format!(": {m}"))
                    .unwrap_or_default()
            )),
        };
        let gh = bus.gps_health.borrow().clone();
        let fix = bus.fix.borrow().clone();
        let gps = match &fix {
            Some(f) if f.trusted => Ok(format!(
                "trusted, {} satellites, HDOP {}",
                f.satellites.map_or("?".into(), |s| s.to_string()),
                f.hdop.map_or("?".into(), |h| format!("{h:.1}"))
            )),
            Some(f) => Err(format!(
                "not trusted yet: {}",
                f.distrust.as_deref().unwrap_or("waiting for good epochs")
            )),
            None => Err(format!("no fix yet ({} sentences)", gh.sentences)),
        };
        let compass = match bus.sensors.borrow().as_ref() {
            Some(s) => match s.heading {
                Some(h) if h.magnetic_deg.is_finite() && (0.0..360.0).contains(&h.magnetic_deg) => {
                    Ok(format!("{:.1}° magnetic", h.magnetic_deg))
                }
                Some(h) => Err(format!("implausible heading {}", h.magnetic_deg)),
                None => Err("the board reports the compass as failed".into()),
            },
            None => Err("no sensor frame yet".into()),
        };
        let m = bus.mission.borrow().clone();
        let goal = if m.waypoints.is_empty() {
            Err(
                "no goal set (--goal LAT,LON, --mission FILE once the GPS is trusted, or the \
                 dashboard)"
                    .into(),
            )
        } else {
            Ok(format!("{} waypoint(s)", m.waypoints.len()))
        };
        Self {
            scanner,
            board,
            gps,
            compass,
            goal,
        }
    }

    pub fn passed(&self) -> bool {
        [
            &self.scanner,
            &self.board,
            &self.gps,
            &self.compass,
            &self.goal,
        ]
        .iter()
        .all(|r| r.is_ok())
    }

    fn lines(&self) -> Vec<String> {
        [
            ("scanner", &self.scanner),
            ("board", &self.board),
            ("gps", &self.gps),
            ("compass", &self.compass),
            ("goal", &self.goal),
        ]
        .iter()
        .map(|(name, r)| match r {
            Ok(m) => format!("  [ok]   {name:8} {m}"),
            Err(m) => format!("  [wait] {name:8} {m}"),
        })
        .collect()
    }
}

/// `scout run`.
pub async fn run(
    args: RunArgs,
    config: Config,
    token: CancellationToken,
) -> anyhow::Result<ExitCode> {
    // A bad file is refused before any device is opened.
    let plan = match &args.mission {
        Some(path) => {
            let plan = super::mission::load(path, &config)?;
            println!("{}", super::mission::describe(&plan, path));
            Some(plan)
        }
        None => None,
    };
    let devices = connectors(&config);
    let (laser_name, arm_name) = (devices.laser.describe(), devices.arm.describe());
    let telemetry = if args.headless {
        None
    } else {
        Some(scout_stack::telemetry_options(
            &config,
            args.http.as_deref(),
            args.token.as_deref(),
            args.record.as_deref(),
        )?)
    };
    // Headless, the stack records by itself, to --record: as before, a headless run records
    // nothing unless asked (tests and bench set-ups run it that way).
    let record = match (&telemetry, &args.record) {
        (None, Some(path)) => Some(scout_stack::Recording {
            target: scout_telemetry::RecordTarget::File(path.clone()),
            max_file_bytes: scout_telemetry::TelemetryOptions::from_config(&config)?.max_file_bytes,
        }),
        _ => None,
    };
    let stack = Stack::start_recording(&token, config, devices, telemetry, record)?;
    if let Some(t) = &stack.telemetry {
        println!("dashboard: {}", t.dashboard_url());
    }
    // Nothing moves until the checks pass and a goal is set.
    stack.controls.set_estop(true);
    if !args.goals.is_empty() {
        stack.controls.set_waypoints(args.goals.clone());
    }
    // The mission is set once its first leg is known to be within mission.max_leg_m of the
    // robot's first trusted fix (at once with --yes).
    let mut pending = plan;
    let mut refused = None;
    println!("pre-flight checks (laser {laser_name}, board {arm_name}):");
    let mut last: Option<Preflight> = None;
    let mut last_print = tokio::time::Instant::now();
    let mut released = false;
    let mut tick = tokio::time::interval(Duration::from_millis(200));
    loop {
        tokio::select! {
            _ = token.cancelled() => break,
            _ = stack.failed() => break,
            _ = tick.tick() => {}
        }
        if let Some(plan) = &pending {
            let fix = stack.bus.fix.borrow().clone();
            let position = fix.filter(|f| f.trusted).and_then(|f| f.position);
            let config = stack.bus.config.borrow().clone();
            let verdict = match position {
                _ if args.yes => Some(Ok(None)),
                Some(p) => Some(super::mission::check_first_leg(plan, p, &config).map(Some)),
                None => None,
            };
            match verdict {
                Some(Ok(d)) => {
                    if let Some(d) = d {
                        println!("mission: first waypoint {d:.0} m away");
                    }
                    let m = super::mission::mission(plan);
                    stack.controls.set_mission(m.waypoints, m.options);
                    pending = None;
                }
                Some(Err(why)) => {
                    refused = Some(why);
                    break;
                }
                None => {}
            }
        }
        let p = Preflight::of(&stack, &laser_name, &arm_name);
        let changed = last.as_ref() != Some(&p);
        if !released && (changed || last_print.elapsed() >= Duration::from_secs(5)) {
            for l in p.lines() {
                println!("{l}");
            }
            last_print = tokio::time::Instant::now();
        }
        if !released && p.passed() {
            println!("pre-flight passed: driving");
            stack.controls.set_estop(false);
            released = true;
        } else if released && p.goal.is_err() {
            // The mission was cleared: hold again until a new goal and passing checks.
            println!("goal cleared: holding");
            stack.controls.set_estop(true);
            released = false;
        }
        last = Some(p);
    }
    println!("stopping");
    stack.controls.set_estop(true);
    stack.shutdown(SHUTDOWN_DEADLINE).await;
    if let Some(why) = refused {
        anyhow::bail!("mission refused: {why}");
    }
    match stack.failure() {
        Some(failure) => Err(anyhow::anyhow!(failure)),
        None => Ok(ExitCode::SUCCESS),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_parse_with_clear_errors() {
        assert_eq!(
            parse_geo("51.5, 7.25").unwrap(),
            GeoPoint::new(51.5, 7.25).unwrap()
        );
        assert!(parse_geo("51.5").unwrap_err().contains("LAT,LON"));
        assert!(parse_geo("x,7").unwrap_err().contains("latitude"));
        assert!(parse_geo("95,7").unwrap_err().contains("WGS84"));
    }
}
