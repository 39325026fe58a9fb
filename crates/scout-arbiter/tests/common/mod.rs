//! Shared test helpers: healthy inputs, TiM310-like scans, a tiny ray caster and a
//! kinematic check, so tests can drive the core in closed loop without the simulator.
#![allow(dead_code)]

use scout_arbiter::geometry::{Footprint, Point, Pose};
use scout_arbiter::{Arbiter, ArbiterInputs};
use scout_types::config::{Config, NavMode};
use scout_types::health::LinkState;
use scout_types::{
    Avoidance, DriveCommand, EStop, GoalDirection, GoalState, Meters, MetersPerSecond, Radians,
    Scan, ScanDeviceInfo, Sensors, Stamp, Turn, Ultrasonic, Volts,
};
use std::sync::Arc;
use std::time::Duration;

pub const BEAMS: usize = 271;

pub fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

pub fn config(mode: NavMode) -> Config {
    let mut c = Config::default();
    c.nav.mode = mode;
    c
}

/// A TiM310 scan (−135°..135°, 1° steps) with these ranges in metres (0 = no echo).
pub fn scan(ranges: Vec<f32>, stamp: Stamp) -> Arc<Scan> {
    Arc::new(Scan {
        stamp,
        angle_min: Radians::from_deg(-135.0),
        angle_step: Radians::from_deg(1.0),
        ranges_m: ranges,
        max_range: Meters(4.0),
        device: ScanDeviceInfo::default(),
    })
}

pub fn free_scan(stamp: Stamp) -> Arc<Scan> {
    scan(vec![0.0; BEAMS], stamp)
}

pub fn avoidance(gamma_deg: f64, speed: f64, rotate: Option<Turn>, stamp: Stamp) -> Avoidance {
    Avoidance {
        stamp,
        gamma: Radians::from_deg(gamma_deg),
        speed: MetersPerSecond(speed),
        rotate,
        dto: rotate.map(|_| Meters(0.4)),
        scan_counter: 0,
    }
}

pub fn sensors(stamp: Stamp) -> Sensors {
    Sensors {
        stamp,
        seq: 0,
        board_time_ms: 0,
        heading: None,
        ultrasonic: Ultrasonic::default(),
        currents: Default::default(),
        battery: Volts(12.0),
    }
}

pub fn seeking(relative_deg: f64, distance: f64, stamp: Stamp) -> GoalDirection {
    GoalDirection {
        stamp,
        state: GoalState::Seeking {
            waypoint: 0,
            relative: Radians::from_deg(relative_deg),
            bearing_deg: 0.0,
            distance: Meters(distance),
        },
    }
}

/// Everything healthy and fresh at `now`: free scan, free avoidance at 0.5 m/s, goal ahead.
pub fn healthy(now: Stamp) -> ArbiterInputs {
    ArbiterInputs {
        scan: Some(free_scan(now)),
        avoidance: Some(avoidance(0.0, 0.5, None, now)),
        goal: seeking(0.0, 10.0, now),
        sensors: Some(sensors(now)),
        link: LinkState::Connected,
        laser: LinkState::Connected,
        estop: EStop::default(),
    }
}

/// Refreshes the stamps of scan, avoidance, sensors and goal to `now`.
pub fn refresh(inputs: &mut ArbiterInputs, now: Stamp) {
    if let Some(s) = inputs.scan.as_mut() {
        let mut next = (**s).clone();
        next.stamp = now;
        *s = Arc::new(next);
    }
    if let Some(a) = inputs.avoidance.as_mut() {
        a.stamp = now;
    }
    if let Some(s) = inputs.sensors.as_mut() {
        s.stamp = now;
    }
    inputs.goal.stamp = now;
}

/// Steps `n` times at `period`, refreshing the inputs, and returns the last output.
pub fn run(
    arb: &mut Arbiter,
    inputs: &mut ArbiterInputs,
    t: &mut Stamp,
    n: usize,
    period: Duration,
) -> (DriveCommand, scout_types::DecisionTrace) {
    let mut out = None;
    for _ in 0..n {
        *t += period;
        refresh(inputs, *t);
        out = Some(arb.step(inputs, *t));
    }
    out.unwrap_or_else(|| arb.step(inputs, *t))
}

/// A round post in the world.
#[derive(Debug, Clone, Copy)]
pub struct Post {
    pub x: f64,
    pub y: f64,
    pub r: f64,
}

/// Ranges (m) a TiM310 at `laser` (robot frame) on a robot at `pose` sees of `posts`.
pub fn ray_cast(pose: Pose, laser: Point, posts: &[Post], max_range: f64) -> Vec<f32> {
    let origin = pose.apply(laser);
    (0..BEAMS)
        .map(|i| {
            let a = pose.theta + (-135.0 + i as f64).to_radians();
            let (dy, dx) = a.sin_cos();
            let mut best = f64::INFINITY;
            for p in posts {
                let (ox, oy) = (origin.x - p.x, origin.y - p.y);
                let b = ox * dx + oy * dy;
                let c = ox * ox + oy * oy - p.r * p.r;
                let disc = b * b - c;
                if disc < 0.0 {
                    continue;
                }
                let t = -b - disc.sqrt();
                let t = if t > 0.0 { t } else { -b + disc.sqrt() };
                if t > 0.0 && t < best {
                    best = t;
                }
            }
            if best <= max_range { best as f32 } else { 0.0 }
        })
        .collect()
}

/// Distance from a post to the footprint of a robot at `pose` (negative: overlapping).
pub fn clearance(fp: &Footprint, pose: Pose, post: &Post) -> f64 {
    let local = pose.inverse().apply(Point::new(post.x, post.y));
    fp.distance_sq(local).sqrt() - post.r
}

/// Exact unicycle step.
pub fn integrate(pose: Pose, v: f64, w: f64, dt: f64) -> Pose {
    pose.compose(Pose::arc(v * dt, w * dt))
}
