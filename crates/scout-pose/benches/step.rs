//! One estimator step: an input in, the estimate out.
//! `cargo bench -p scout-pose --bench step`.

use divan::{Bencher, black_box};
use scout_gps::geodesy::offset;
use scout_pose::{Estimator, EstimatorParams};
use scout_types::{
    Amperes, Behaviour, Currents, DriveCommand, FixQuality, GeoPoint, GpsFix, Heading,
    MetersPerSecond, RadiansPerSecond, Sensors, Stamp, Ultrasonic, Volts,
};
use std::time::Duration;

fn main() {
    divan::main();
}

const HOME: GeoPoint = GeoPoint {
    lat_deg: 51.0,
    lon_deg: 7.0,
};

fn sensors(stamp: Stamp, deg: f64) -> Sensors {
    Sensors {
        stamp,
        seq: 0,
        board_time_ms: 0,
        heading: Some(Heading { magnetic_deg: deg }),
        ultrasonic: Ultrasonic::default(),
        currents: Currents {
            electronics: Amperes(0.5),
            motors: Amperes(1.5),
        },
        battery: Volts(13.0),
    }
}

fn fix(stamp: Stamp, east: f64) -> GpsFix {
    GpsFix {
        stamp,
        utc_time_s: None,
        position: Some(offset(HOME, east, 0.0)),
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

fn drive(stamp: Stamp) -> DriveCommand {
    DriveCommand {
        stamp,
        linear: MetersPerSecond(0.5),
        angular: RadiansPerSecond(0.0),
        left: MetersPerSecond(0.5),
        right: MetersPerSecond(0.5),
        ..DriveCommand::stop(stamp, Behaviour::GoalSeeking)
    }
}

/// An estimator 20 s into a drive east at 0.5 m/s, its history full, and the stamp it
/// reached.
fn warmed_up() -> (Estimator, Stamp, f64) {
    let mut est = Estimator::new(EstimatorParams::default());
    let t0 = Stamp::now();
    let mut t = 0.0;
    while t < 20.0 {
        let s = t0 + Duration::from_secs_f64(t);
        let _ = est.drive(&drive(s));
        let _ = est.sensors(&sensors(s, 90.0));
        if (t * 5.0).fract() < 1e-6 {
            let _ = est.fix(&fix(s, 0.5 * t));
        }
        t += 0.05;
    }
    (est, t0, t)
}

/// A compass reading in time order and the estimate after it: the step the actor takes
/// 20 times a second.
#[divan::bench]
fn compass_step(bencher: Bencher) {
    let (mut est, t0, mut t) = warmed_up();
    bencher.bench_local(|| {
        t += 0.05;
        let s = t0 + Duration::from_secs_f64(t);
        let _ = est.sensors(black_box(&sensors(s, 90.0)));
        black_box(est.estimate(s))
    });
}

/// A fix in time order and the estimate after it.
#[divan::bench]
fn gps_step(bencher: Bencher) {
    let (mut est, t0, mut t) = warmed_up();
    bencher.bench_local(|| {
        t += 0.2;
        let s = t0 + Duration::from_secs_f64(t);
        let _ = est.fix(black_box(&fix(s, 0.5 * t)));
        black_box(est.estimate(s))
    });
}

/// A fix 150 ms late: inserted in the history and the three inputs after it applied anew.
#[divan::bench]
fn late_fix_step(bencher: Bencher) {
    let (mut est, t0, mut t) = warmed_up();
    bencher.bench_local(|| {
        t += 0.2;
        let now = t0 + Duration::from_secs_f64(t);
        let _ = est.sensors(&sensors(now - Duration::from_millis(100), 90.0));
        let _ = est.drive(&drive(now - Duration::from_millis(50)));
        let _ = est.sensors(&sensors(now, 90.0));
        let late = now - Duration::from_millis(150);
        let _ = est.fix(black_box(&fix(late, 0.5 * (t - 0.15))));
        black_box(est.estimate(now))
    });
}
