//! A dashboard on fabricated data, for looking at the page and for the browser test before
//! (or without) `scout sim`: a robot among round obstacles that turns toward the goal you set
//! and drives to it. The "physics" here is a few lines of dead reckoning, not the simulator.
//!
//! `cargo run -p scout-telemetry --example demo -- [--http 127.0.0.1:8080] [--token T] [--record FILE]`

use scout_telemetry::{RecordTarget, TelemetryHandle, TelemetryOptions};
use scout_types::angle::{bearing_to_robot_rad, wrap_deg_360};
use scout_types::config::Config;
use scout_types::health::LinkState;
use scout_types::{
    Amperes, Avoidance, Behaviour, Currents, DecisionTrace, DriveCommand, DriveReport, FixQuality,
    GeoPoint, GoalDirection, GoalState, GpsFix, Heading, Meters, MetersPerSecond, Provenance,
    Radians, RadiansPerSecond, Scan, ScanDeviceInfo, Sensors, Stamp, Ultrasonic, Volts, bus,
};
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

const R_EARTH: f64 = 6_371_008.8;
const ORIGIN: (f64, f64) = (48.137_154, 11.575_382);

/// Obstacles: (east m, north m, radius m).
const OBSTACLES: &[(f64, f64, f64)] = &[
    (1.5, 2.5, 0.4),
    (-1.8, 1.2, 0.6),
    (0.4, -2.2, 0.5),
    (2.8, -0.6, 0.3),
    (-0.8, 3.4, 0.35),
    (-3.0, -2.0, 0.8),
];

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// Distance along a ray from (x, y) in direction `dir` (radians, CCW from east) to the first
/// obstacle, if within `max`.
fn cast(x: f64, y: f64, dir: f64, max: f64) -> Option<f64> {
    let (dx, dy) = (dir.cos(), dir.sin());
    OBSTACLES
        .iter()
        .filter_map(|&(ox, oy, r)| {
            let (fx, fy) = (x - ox, y - oy);
            let b = fx * dx + fy * dy;
            let c = fx * fx + fy * fy - r * r;
            let disc = b * b - c;
            (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0)
        })
        .fold(None, |best: Option<f64>, t| {
            Some(best.map_or(t, |b| b.min(t)))
        })
        .filter(|t| *t <= max)
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut opts = TelemetryOptions::local();
    opts.http_bind = arg("--http")
        .unwrap_or_else(|| "127.0.0.1:8080".into())
        .parse()?;
    opts.token = arg("--token");
    opts.record = arg("--record").map(|f| RecordTarget::File(f.into()));
    let mut config = Config::default();
    config.gps.declination_deg = 2.0;
    let now = Stamp::now();
    let (bus, controls, senders) = bus::channels(config, now);
    let tracker = TaskTracker::new();
    let token = CancellationToken::new();
    let handle = TelemetryHandle::spawn(
        &tracker,
        token.clone(),
        bus.clone(),
        controls,
        senders.telemetry_health,
        opts,
    )?;
    println!("dashboard: {}", handle.dashboard_url());

    senders.laser_health.send_modify(|h| {
        h.state = LinkState::Connected;
        h.device = Some("TiM310 (demo)".into());
    });
    senders.link_health.send_modify(|h| {
        h.state = LinkState::Connected;
        h.board = Some("demo board".into());
    });

    let (mut x, mut y, mut heading) = (0.0f64, 0.0f64, 20.0f64); // m east/north, true deg
    let mut tick = tokio::time::interval(Duration::from_millis(66));
    let mut n: u32 = 0;
    let stop = token.clone();
    tokio::spawn(async move {
        let _ = tokio::signal::ctrl_c().await;
        stop.cancel();
    });
    let decl = bus.config.borrow().gps.declination_deg;
    loop {
        tokio::select! {
            _ = token.cancelled() => break,
            _ = tick.tick() => {}
        }
        n = n.wrapping_add(1);
        let now = Stamp::now();
        let dt = 0.066;
        let t = f64::from(n) * dt;
        let estop = bus.estop.borrow().engaged;
        let lat = ORIGIN.0 + (y / R_EARTH).to_degrees();
        let lon = ORIGIN.1 + (x / (R_EARTH * ORIGIN.0.to_radians().cos())).to_degrees();
        let goal = bus.mission.borrow().waypoints.first().copied();

        // Goal direction and a simple steering law.
        let mut behaviour = Behaviour::Idle;
        let mut reason = "no goal set".to_string();
        let mut goal_state = GoalState::Idle;
        let (mut v, mut w_dps) = (0.0, 0.0);
        if let Some(g) = goal {
            let gx = (g.lon_deg - ORIGIN.1).to_radians() * R_EARTH * ORIGIN.0.to_radians().cos();
            let gy = (g.lat_deg - ORIGIN.0).to_radians() * R_EARTH;
            let (ex, ny) = (gx - x, gy - y);
            let dist = ex.hypot(ny);
            let bearing = wrap_deg_360(ex.atan2(ny).to_degrees());
            let rel = bearing_to_robot_rad(bearing, heading);
            if dist < 1.0 {
                goal_state = GoalState::Reached;
                behaviour = Behaviour::GoalReached;
                reason = "within 1.0 m of the goal".into();
            } else {
                goal_state = GoalState::Seeking {
                    waypoint: 0,
                    relative: Radians(rel),
                    bearing_deg: bearing,
                    distance: Meters(dist),
                    leg: Default::default(),
                };
                behaviour = Behaviour::GoalSeeking;
                reason = format!(
                    "goal {:.0}° {}",
                    rel.to_degrees().abs(),
                    if rel > 0.0 { "left" } else { "right" }
                );
                w_dps = (rel.to_degrees() * 1.5).clamp(-45.0, 45.0);
                v = if rel.abs() < 0.5 { 0.5 } else { 0.1 };
            }
        }
        if estop {
            behaviour = Behaviour::EmergencyStop;
            reason = "emergency stop from the GUI".into();
            v = 0.0;
            w_dps = 0.0;
        }
        heading = wrap_deg_360(heading - w_dps * dt); // CCW turn rate lowers a clockwise heading
        x += v * dt * heading.to_radians().sin();
        y += v * dt * heading.to_radians().cos();

        // Laser: robot angle a (CCW from ahead) -> world direction (CCW from east).
        let max_range = 4.0;
        let ranges: Vec<f32> = (0..271)
            .map(|i| {
                let a = (-135.0 + f64::from(i)).to_radians();
                let world = (90.0 - heading).to_radians() + a;
                let noise = 0.01 * ((f64::from(i) * 12.9898 + t * 78.233).sin());
                cast(x, y, world, max_range).map_or(0.0, |r| (r + noise) as f32)
            })
            .collect();
        let us = Ultrasonic::AXES_DEG.map(|axis| {
            let world = (90.0 - heading + axis).to_radians();
            cast(x, y, world, 2.5).map(Meters)
        });
        // Avoidance: the freest direction within ±90°, biased to ahead.
        let (mut best, mut best_score) = (0.0, f64::MIN);
        for (i, r) in ranges.iter().enumerate().take(226).skip(45) {
            let a = -135.0 + i as f64;
            let free = if *r == 0.0 { max_range } else { f64::from(*r) };
            let score = free - a.abs() / 60.0;
            if score > best_score {
                best_score = score;
                best = a;
            }
        }
        let magnetic = wrap_deg_360(heading - decl + 1.5 * (t * 0.7).sin());
        senders.scan.send_replace(Some(Arc::new(Scan {
            stamp: now,
            angle_min: Radians::from_deg(-135.0),
            angle_step: Radians::from_deg(1.0),
            ranges_m: ranges,
            masked: Vec::new(),
            max_range: Meters(max_range),
            device: ScanDeviceInfo {
                scan_counter: n as u16,
                telegram_counter: n as u16,
                scan_frequency_hz: 15.0,
                ..Default::default()
            },
        })));
        senders.laser_health.send_modify(|h| h.scans += 1);
        senders.avoidance.send_replace(Some(Avoidance {
            stamp: now,
            gamma: Radians::from_deg(best),
            speed: MetersPerSecond(0.6),
            rotate: None,
            dto: None,
            scan_counter: n as u16,
            computed: now,
        }));
        senders.sensors.send_replace(Some(Sensors {
            stamp: now,
            seq: n,
            board_time_ms: n * 66,
            heading: Some(Heading {
                magnetic_deg: magnetic,
            }),
            ultrasonic: Ultrasonic { ranges: us },
            currents: Currents {
                electronics: Amperes(0.85 + 0.05 * (t * 1.3).sin()),
                motors: Amperes(
                    0.1 + 4.0 * v + 0.8 * w_dps.abs() / 45.0 + 0.15 * (t * 3.1).sin().abs(),
                ),
            },
            battery: Volts(12.6 - t * 0.0005),
        }));
        senders.link_health.send_modify(|h| h.frames_good += 1);
        if n.is_multiple_of(3) {
            senders.fix.send_replace(Some(GpsFix {
                stamp: now,
                utc_time_s: Some(t),
                position: GeoPoint::new(lat, lon),
                altitude: Some(Meters(520.0)),
                quality: FixQuality::Dgps,
                satellites: Some(11),
                hdop: Some(0.8),
                course_deg: Some(heading),
                speed: Some(MetersPerSecond(v)),
                true_heading_deg: None,
                magnetic_variation_deg: None,
                trusted: true,
                distrust: None,
            }));
            senders.gps_health.send_modify(|h| {
                h.sentences += 2;
                h.fixes += 1;
                h.trusted_fixes += 1;
                h.trusted = true;
            });
            let _ = senders.nmea.send(Arc::from(format!(
                "$GPGGA,{:06.0},{:02.0}{:07.4},N,{:03.0}{:07.4},E,2,11,0.8,520.0,M,47.0,M,,*00",
                t,
                lat.trunc(),
                lat.fract() * 60.0,
                lon.trunc(),
                lon.fract() * 60.0
            )));
        }
        senders.goal.send_replace(GoalDirection {
            stamp: now,
            state: goal_state,
        });
        let w = RadiansPerSecond(w_dps.to_radians());
        senders.drive.send_replace(DriveCommand {
            stamp: now,
            linear: MetersPerSecond(v),
            angular: w,
            left: MetersPerSecond(v - w.0 * 0.2),
            right: MetersPerSecond(v + w.0 * 0.2),
            behaviour,
            provenance: Provenance::default(),
        });
        let _ = senders.drive_reports.send(DriveReport {
            provenance: Provenance::default(),
            handled: now,
            frame: None,
        });
        senders.trace.send_replace(DecisionTrace {
            stamp: now,
            behaviour,
            reason,
        });
    }
    tracker.close();
    tracker.wait().await;
    Ok(())
}
