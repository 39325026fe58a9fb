//! Fabricated bus traffic for the telemetry tests: a TiM310-like 271-beam scan, sensor
//! frames, fixes.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use scout_telemetry::{TelemetryHandle, TelemetryOptions};
use scout_types::bus::{self, Bus, Controls, Senders};
use scout_types::config::Config;
use scout_types::plan::{MapImage, OdomPose, Plan, PlanState};
use scout_types::{
    Amperes, Currents, DeadReckoning, FixQuality, GeoPoint, GpsFix, Heading, Meters, Radians, Scan,
    ScanDeviceInfo, Sensors, Stamp, Ultrasonic, Volts,
};
use std::sync::Arc;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

pub fn scan(counter: u16) -> Arc<Scan> {
    Arc::new(Scan {
        stamp: Stamp::now(),
        angle_min: Radians::from_deg(-135.0),
        angle_step: Radians::from_deg(1.0),
        ranges_m: (0..271)
            .map(|i| {
                if i % 10 == 0 {
                    0.0
                } else {
                    1.0 + (i as f32) / 100.0
                }
            })
            .collect(),
        masked: Vec::new(),
        max_range: Meters(4.0),
        device: ScanDeviceInfo {
            scan_counter: counter,
            ..Default::default()
        },
    })
}

pub fn sensors(seq: u32) -> Sensors {
    Sensors {
        stamp: Stamp::now(),
        seq,
        board_time_ms: seq * 50,
        heading: Some(Heading { magnetic_deg: 45.0 }),
        ultrasonic: Ultrasonic {
            ranges: [Some(Meters(1.2)), None, Some(Meters(0.8))],
        },
        currents: Currents {
            electronics: Amperes(0.9),
            motors: Amperes(2.0 + f64::from(seq) * 0.01),
        },
        battery: Volts(12.3),
    }
}

pub fn fix(i: u32) -> GpsFix {
    GpsFix {
        stamp: Stamp::now(),
        utc_time_s: Some(f64::from(i)),
        position: GeoPoint::new(48.0 + f64::from(i) * 1e-5, 11.0),
        altitude: Some(Meters(500.0)),
        quality: FixQuality::Gps,
        satellites: Some(9),
        hdop: Some(0.9),
        course_deg: None,
        speed: None,
        true_heading_deg: None,
        magnetic_variation_deg: None,
        trusted: true,
        distrust: None,
    }
}

/// A pose estimate at fix `i`'s position, 0.5 m × 0.4 m (1 σ) uncertain, facing north.
pub fn pose(i: u32) -> scout_types::pose::PoseEstimate {
    use scout_types::pose::PoseEstimate;
    let p = GeoPoint {
        lat_deg: 48.0 + f64::from(i) * 1e-5,
        lon_deg: 11.0,
    };
    let cov = [[0.16, 0.0], [0.0, 0.25]];
    PoseEstimate {
        origin: GeoPoint {
            lat_deg: 48.0,
            lon_deg: 11.0,
        },
        east_north_m: [0.0, f64::from(i) * 1.11],
        velocity_mps: [0.0, 0.5],
        ..PoseEstimate::standing(Stamp::now(), p, 0.0, cov)
    }
}

/// The robot `i` × 5 cm along x, facing +x, with a goal 10 m ahead.
pub fn odometry(i: u32) -> DeadReckoning {
    let pose = OdomPose {
        x: f64::from(i) * 0.05,
        y: 0.0,
        theta: 0.0,
    };
    DeadReckoning {
        stamp: Stamp::now(),
        pose,
        at_scan: Some((Stamp::now(), pose)),
        goal: Some([10.0, 0.0]),
        stall: None,
        line: None,
    }
}

/// A plan from `x` toward +x with a bend, its carrot 0.5 m ahead.
pub fn plan(x: f64) -> Arc<Plan> {
    Arc::new(Plan {
        stamp: Stamp::now(),
        state: PlanState::Ok,
        path: (0..20)
            .map(|k| [x + f64::from(k) * 0.15, (f64::from(k) * 0.2).sin() * 0.3])
            .collect(),
        carrot: Some([x + 0.5, 0.2]),
        cost: 3.2,
    })
}

/// A planner-sized map (400 × 400 cells of 5 cm around the origin): unknown, a free disc
/// around the robot and a wall 2 m ahead.
pub fn map_image() -> Arc<MapImage> {
    let n = 400u32;
    let cell = 0.05;
    let origin = -10.0;
    let cells = (0..n * n)
        .map(|i| {
            let x = origin + (f64::from(i % n) + 0.5) * cell;
            let y = origin + (f64::from(i / n) + 0.5) * cell;
            if (2.0..2.05).contains(&x) && y.abs() < 1.5 {
                MapImage::OCCUPIED
            } else if x.hypot(y) < 3.0 {
                MapImage::FREE
            } else {
                MapImage::UNKNOWN
            }
        })
        .collect();
    Arc::new(MapImage {
        width: n,
        height: n,
        cell_m: cell,
        origin: [origin, origin],
        cells,
    })
}

pub struct Stack {
    pub bus: Bus,
    pub controls: Controls,
    pub senders: Senders,
    pub tracker: TaskTracker,
    pub token: CancellationToken,
    pub handle: TelemetryHandle,
}

impl Stack {
    /// A telemetry server on a fabricated bus; `opts` may set the token etc.
    pub fn start(opts: TelemetryOptions) -> Self {
        let (bus, controls, mut senders) = bus::channels(Config::default(), Stamp::now());
        let tracker = TaskTracker::new();
        let token = CancellationToken::new();
        // The health sender goes to the server; keep a dummy in `senders`.
        let health = std::mem::replace(
            &mut senders.telemetry_health,
            tokio::sync::watch::channel(Default::default()).0,
        );
        let handle = TelemetryHandle::spawn(
            &tracker,
            token.clone(),
            bus.clone(),
            controls.clone(),
            health,
            opts,
        )
        .unwrap();
        Self {
            bus,
            controls,
            senders,
            tracker,
            token,
            handle,
        }
    }

    pub fn ws_url(&self, query: &str) -> String {
        format!("ws://{}/ws{query}", self.handle.http_addr())
    }

    pub async fn stop(self) {
        self.token.cancel();
        self.tracker.close();
        tokio::time::timeout(std::time::Duration::from_secs(5), self.tracker.wait())
            .await
            .expect("telemetry tasks end within 5 s of cancellation");
    }
}
