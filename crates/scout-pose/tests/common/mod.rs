//! A synthetic rover with known answers: a true pose driven by commanded wheel speeds with
//! slip, a compass biased by an offset and by the motor current, and noisy GPS fixes.

#![allow(dead_code)]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use scout_gps::geodesy::{east_north, offset};
use scout_pose::{Estimator, EstimatorParams};
use scout_types::angle::{wrap_deg_360, wrap_pi};
use scout_types::pose::PoseEstimate;
use scout_types::{
    Amperes, Behaviour, Currents, DriveCommand, FixQuality, GeoPoint, GpsFix, Heading,
    MetersPerSecond, RadiansPerSecond, Sensors, Stamp, Ultrasonic, Volts,
};
use std::time::Duration;

pub const HOME: GeoPoint = GeoPoint {
    lat_deg: 51.0,
    lon_deg: 7.0,
};

/// The truth and its sensors.
pub struct Rover {
    pub t0: Stamp,
    /// Seconds since `t0`.
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub speed_slip: f64,
    pub turn_slip: f64,
    pub bias_deg: f64,
    pub per_amp_deg: f64,
    pub compass_sd_deg: f64,
    pub gps_sd_m: f64,
    pub gps_on: bool,
    /// The fixes' wandering bias (multipath), a first-order Gauss–Markov process per axis:
    /// its standard deviation (0: white noise alone), m, its correlation time, s, and its
    /// value now.
    pub gps_bias_sd_m: f64,
    pub gps_bias_tau_s: f64,
    pub gps_bias: (f64, f64),
    /// The receiver's speed over ground in every fix (Doppler: the true speed plus this
    /// much noise, m/s); `None`: the fixes carry no speed.
    pub gps_speed_sd: Option<f64>,
    pub track_m: f64,
    rng: ChaCha8Rng,
}

/// Errors seen along a run (every GPS period).
#[derive(Debug, Default)]
pub struct Errors {
    pub position_m: Vec<f64>,
    pub heading_deg: Vec<f64>,
}

impl Errors {
    pub fn rms_position(&self) -> f64 {
        rms(&self.position_m)
    }
    pub fn p95_heading(&self) -> f64 {
        p95(&self.heading_deg)
    }
}

pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

pub fn p95(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().map(|e| e.abs()).collect();
    s.sort_by(f64::total_cmp);
    s.get(((s.len() as f64) * 0.95) as usize)
        .or(s.last())
        .copied()
        .unwrap_or(0.0)
}

impl Rover {
    pub fn new(seed: u64, yaw: f64) -> Self {
        Self {
            t0: Stamp::now(),
            t: 0.0,
            x: 0.0,
            y: 0.0,
            yaw,
            speed_slip: 1.0,
            turn_slip: 1.0,
            bias_deg: 0.0,
            per_amp_deg: 0.0,
            compass_sd_deg: 1.0,
            gps_sd_m: 0.5,
            gps_on: true,
            gps_bias_sd_m: 0.0,
            gps_bias_tau_s: 60.0,
            gps_bias: (0.0, 0.0),
            gps_speed_sd: None,
            track_m: EstimatorParams::default().track_m,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    pub fn stamp(&self) -> Stamp {
        self.t0 + Duration::from_secs_f64(self.t)
    }

    fn gauss(&mut self, sd: f64) -> f64 {
        Normal::new(0.0, sd).map_or(0.0, |n| n.sample(&mut self.rng))
    }

    /// The motor current of the simulator's load model: more when driving, most when turning.
    pub fn amps(v: f64, w: f64) -> f64 {
        if v == 0.0 && w == 0.0 {
            0.0
        } else {
            0.6 + 1.5 * v.abs() + 2.5 * w.abs()
        }
    }

    pub fn command(&self, v: f64, w: f64) -> DriveCommand {
        let half = w * self.track_m / 2.0;
        let stamp = self.stamp();
        DriveCommand {
            stamp,
            linear: MetersPerSecond(v),
            angular: RadiansPerSecond(w),
            left: MetersPerSecond(v - half),
            right: MetersPerSecond(v + half),
            ..DriveCommand::stop(stamp, Behaviour::GoalSeeking)
        }
    }

    pub fn sensors(&mut self, v: f64, w: f64) -> Sensors {
        let amps = Self::amps(v, w);
        let truth = 90.0 - self.yaw.to_degrees();
        let noise = self.gauss(self.compass_sd_deg);
        let reading = truth + self.bias_deg + self.per_amp_deg * amps + noise;
        Sensors {
            stamp: self.stamp(),
            seq: 0,
            board_time_ms: 0,
            heading: Some(Heading {
                magnetic_deg: wrap_deg_360(reading),
            }),
            ultrasonic: Ultrasonic::default(),
            currents: Currents {
                electronics: Amperes(0.5),
                motors: Amperes(amps),
            },
            battery: Volts(13.0),
        }
    }

    pub fn fix(&mut self) -> GpsFix {
        let (ex, ey) = (self.gauss(self.gps_sd_m), self.gauss(self.gps_sd_m));
        let (bx, by) = self.gps_bias;
        fix_at(
            offset(HOME, self.x + bx + ex, self.y + by + ey),
            self.stamp(),
        )
    }

    /// The true position in the estimate's frame (anchored at the first fix, which had noise).
    pub fn local(&self, e: &PoseEstimate) -> (f64, f64) {
        east_north(e.origin, offset(HOME, self.x, self.y))
    }

    /// Distance between the estimate and the truth, m.
    pub fn position_error(&self, e: &PoseEstimate) -> f64 {
        let (x, y) = self.local(e);
        (e.east_north_m[0] - x).hypot(e.east_north_m[1] - y)
    }

    /// Moves the truth `dt` on under the commanded `(v, w)` with the rover's slip.
    pub fn step(&mut self, v: f64, w: f64, dt: f64) {
        let (rv, rw) = (v * self.speed_slip, w * self.turn_slip);
        let mid = self.yaw + 0.5 * rw * dt;
        self.x += rv * dt * mid.cos();
        self.y += rv * dt * mid.sin();
        self.yaw = wrap_pi(self.yaw + rw * dt);
        if self.gps_bias_sd_m > 0.0 {
            let phi = (-dt / self.gps_bias_tau_s).exp();
            let sd = self.gps_bias_sd_m * (1.0 - phi * phi).sqrt();
            let (wx, wy) = (self.gauss(sd), self.gauss(sd));
            self.gps_bias = (phi * self.gps_bias.0 + wx, phi * self.gps_bias.1 + wy);
        }
        self.t += dt;
    }

    /// Drives for `seconds` under `plan(t) -> (v, w)`, feeding the estimator as the stack
    /// would: a command every 60 ms, a sensor frame every 50 ms, a fix every 200 ms (while
    /// `gps_on`). Records the errors at every fix period.
    pub fn drive(
        &mut self,
        est: &mut Estimator,
        seconds: f64,
        mut plan: impl FnMut(f64) -> (f64, f64),
        errors: &mut Errors,
    ) {
        let start = self.t;
        let mut tick = 0u64;
        let (mut v, mut w) = plan(self.t);
        while self.t < start + seconds - 1e-9 {
            if tick.is_multiple_of(6) {
                (v, w) = plan(self.t);
                let _ = est.drive(&self.command(v, w));
            }
            if tick.is_multiple_of(5) {
                let s = self.sensors(v, w);
                let _ = est.sensors(&s);
            }
            if tick.is_multiple_of(20) {
                if self.gps_on {
                    let mut f = self.fix();
                    if let Some(sd) = self.gps_speed_sd {
                        let sog = (v * self.speed_slip).abs() + self.gauss(sd);
                        f.speed = Some(scout_types::MetersPerSecond(sog.max(0.0)));
                    }
                    let _ = est.fix(&f);
                }
                if let Some(e) = est.estimate(self.stamp()) {
                    errors.position_m.push(self.position_error(&e));
                    errors
                        .heading_deg
                        .push(wrap_pi(e.yaw_rad - self.yaw).to_degrees());
                }
            }
            self.step(v, w, 0.01);
            tick += 1;
        }
    }
}

pub fn fix_at(p: GeoPoint, stamp: Stamp) -> GpsFix {
    GpsFix {
        stamp,
        utc_time_s: None,
        position: Some(p),
        altitude: None,
        quality: FixQuality::Gps,
        satellites: Some(10),
        hdop: Some(1.0),
        course_deg: None,
        speed: None,
        true_heading_deg: None,
        magnetic_variation_deg: None,
        trusted: true,
        distrust: None,
    }
}

/// Parameters whose GPS noise matches the rover's (`gps_sd_m` = 0.5 at HDOP 1, no wandering
/// bias: the fixes are white noise).
pub fn params() -> EstimatorParams {
    let mut p = with_bias();
    p.pose.gps_bias_sd_m = 0.0;
    p
}

/// The same with the fixes' wandering bias modelled as the defaults do (`pose.gps_bias_sd_m`,
/// `pose.gps_bias_tau_s`), for a rover whose fixes have one (`Rover::gps_bias_sd_m`).
pub fn with_bias() -> EstimatorParams {
    let mut p = EstimatorParams::default();
    p.pose.gps_noise_m = 0.5;
    p.pose.compass_noise_deg = 1.0;
    p
}
