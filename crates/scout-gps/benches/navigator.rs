//! The GPS navigator step and the geodesy under it.
//! `cargo bench -p scout-gps --bench navigator`.

use divan::{Bencher, black_box};
use scout_gps::geodesy::{self, offset};
use scout_gps::{GoalNavigator, HeadingReading};
use scout_types::config::{Geodesy, GpsParams};
use scout_types::{FixQuality, GeoPoint, GpsFix, Heading, Mission, Stamp};

fn main() {
    divan::main();
}

const HOME: GeoPoint = GeoPoint {
    lat_deg: 51.0,
    lon_deg: 7.0,
};

fn fix(stamp: Stamp) -> GpsFix {
    GpsFix {
        stamp,
        utc_time_s: Some(0.0),
        position: Some(HOME),
        altitude: None,
        quality: FixQuality::RtkFixed,
        satellites: Some(20),
        hdop: Some(0.6),
        course_deg: None,
        speed: None,
        true_heading_deg: None,
        magnetic_variation_deg: None,
        trusted: true,
        distrust: None,
    }
}

/// One `GoalNavigator::step` toward the first of 10 waypoints.
#[divan::bench(args = [Geodesy::Ellipsoid, Geodesy::Plane])]
fn navigator_step(bencher: Bencher, geodesy: Geodesy) {
    let params = GpsParams {
        geodesy,
        ..GpsParams::default()
    };
    let mut nav = GoalNavigator::new(&params);
    let mission = Mission {
        waypoints: (1..=10)
            .map(|i| offset(HOME, 30.0 * f64::from(i), 40.0))
            .collect(),
        options: Vec::new(),
        revision: 1,
    };
    let now = Stamp::now();
    let fix = fix(now);
    let heading = Some(HeadingReading {
        heading: Heading { magnetic_deg: 17.0 },
        stamp: now,
    });
    bencher.bench_local(|| nav.step(black_box(Some(&fix)), heading, black_box(&mission), now));
}

/// Bearing and distance alone.
#[divan::bench(args = [Geodesy::Ellipsoid, Geodesy::Plane])]
fn inverse(bencher: Bencher, geodesy: Geodesy) {
    let to = offset(HOME, 250.0, -120.0);
    bencher.bench(|| geodesy::inverse(black_box(HOME), black_box(to), geodesy));
}
