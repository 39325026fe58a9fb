//! Bearing and distance between two WGS84 positions.
//!
//! - [`ellipsoid_inverse`]: the geodesic on the WGS84 ellipsoid (Vincenty's inverse formula,
//!   sub-millimetre for every pair that converges). Vincenty does not converge for nearly
//!   antipodal points; there it falls back to the great circle on the mean-radius sphere
//!   (error below 0.5 %, and no rover ever drives to its antipode).
//! - [`plane_inverse`]: a local east-north plane at the mean latitude, with the ellipsoid's
//!   meridian and prime-vertical radii. Fast, and within centimetres over the few hundred
//!   metres between waypoints.
//!
//! Both scale a degree of longitude by cos(latitude): the seed's atan2(Δlon, Δlat) did not,
//! and steered 13° off at 51°N (one of the seed's known mistakes).

use scout_types::GeoPoint;
use scout_types::angle::{wrap_deg_180, wrap_deg_360};
use scout_types::config::Geodesy;

/// WGS84 semi-major axis, m.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 semi-minor axis, m.
pub const WGS84_B: f64 = WGS84_A * (1.0 - WGS84_F);
/// Mean radius R1 = (2a + b) / 3, m, for the spherical fallback.
pub const MEAN_RADIUS: f64 = (2.0 * WGS84_A + WGS84_B) / 3.0;

/// Distance and initial bearing from one point to another.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingDistance {
    /// Initial bearing, degrees clockwise from true north, [0, 360). 0 for coincident points.
    pub bearing_deg: f64,
    /// Distance along the surface, m.
    pub distance_m: f64,
}

/// Bearing and distance by the method `geodesy` selects.
pub fn inverse(from: GeoPoint, to: GeoPoint, geodesy: Geodesy) -> BearingDistance {
    match geodesy {
        Geodesy::Ellipsoid => ellipsoid_inverse(from, to),
        Geodesy::Plane => plane_inverse(from, to),
    }
}

/// The geodesic on the WGS84 ellipsoid (Vincenty inverse, spherical fallback when it does not
/// converge).
pub fn ellipsoid_inverse(from: GeoPoint, to: GeoPoint) -> BearingDistance {
    vincenty_inverse(from, to).unwrap_or_else(|| sphere_inverse(from, to))
}

/// Vincenty's inverse formula; `None` when the iteration does not converge (nearly antipodal
/// points).
pub fn vincenty_inverse(from: GeoPoint, to: GeoPoint) -> Option<BearingDistance> {
    let (a, b, f) = (WGS84_A, WGS84_B, WGS84_F);
    let l = wrap_deg_180(to.lon_deg - from.lon_deg).to_radians();
    let u1 = ((1.0 - f) * from.lat_deg.to_radians().tan()).atan();
    let u2 = ((1.0 - f) * to.lat_deg.to_radians().tan()).atan();
    let (sin_u1, cos_u1) = u1.sin_cos();
    let (sin_u2, cos_u2) = u2.sin_cos();

    let mut lambda = l;
    for _ in 0..200 {
        let (sin_l, cos_l) = lambda.sin_cos();
        let t1 = cos_u2 * sin_l;
        let t2 = cos_u1 * sin_u2 - sin_u1 * cos_u2 * cos_l;
        let sin_sigma = (t1 * t1 + t2 * t2).sqrt();
        if sin_sigma == 0.0 {
            return Some(BearingDistance {
                bearing_deg: 0.0,
                distance_m: 0.0,
            });
        }
        let cos_sigma = sin_u1 * sin_u2 + cos_u1 * cos_u2 * cos_l;
        let sigma = sin_sigma.atan2(cos_sigma);
        let sin_alpha = cos_u1 * cos_u2 * sin_l / sin_sigma;
        let cos2_alpha = 1.0 - sin_alpha * sin_alpha;
        // On the equator cos²α = 0 and the term vanishes.
        let cos_2sm = if cos2_alpha != 0.0 {
            cos_sigma - 2.0 * sin_u1 * sin_u2 / cos2_alpha
        } else {
            0.0
        };
        let c = f / 16.0 * cos2_alpha * (4.0 + f * (4.0 - 3.0 * cos2_alpha));
        let next = l
            + (1.0 - c)
                * f
                * sin_alpha
                * (sigma
                    + c * sin_sigma * (cos_2sm + c * cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm)));
        if next.abs() > std::f64::consts::PI || !next.is_finite() {
            return None;
        }
        let done = (next - lambda).abs() < 1e-12;
        lambda = next;
        if done {
            let u_sq = cos2_alpha * (a * a - b * b) / (b * b);
            let big_a =
                1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)));
            let big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)));
            let delta_sigma = big_b
                * sin_sigma
                * (cos_2sm
                    + big_b / 4.0
                        * (cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm)
                            - big_b / 6.0
                                * cos_2sm
                                * (-3.0 + 4.0 * sin_sigma * sin_sigma)
                                * (-3.0 + 4.0 * cos_2sm * cos_2sm)));
            let s = b * big_a * (sigma - delta_sigma);
            let (sin_l, cos_l) = lambda.sin_cos();
            let alpha1 = (cos_u2 * sin_l).atan2(cos_u1 * sin_u2 - sin_u1 * cos_u2 * cos_l);
            return Some(BearingDistance {
                bearing_deg: wrap_deg_360(alpha1.to_degrees()),
                distance_m: s,
            });
        }
    }
    None
}

/// The great circle on the sphere of mean radius (haversine distance, initial bearing).
pub fn sphere_inverse(from: GeoPoint, to: GeoPoint) -> BearingDistance {
    let (p1, p2) = (from.lat_deg.to_radians(), to.lat_deg.to_radians());
    let dl = wrap_deg_180(to.lon_deg - from.lon_deg).to_radians();
    let dp = p2 - p1;
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    let distance_m = 2.0 * MEAN_RADIUS * h.sqrt().min(1.0).asin();
    let y = dl.sin() * p2.cos();
    let x = p1.cos() * p2.sin() - p1.sin() * p2.cos() * dl.cos();
    let bearing_deg = if distance_m == 0.0 {
        0.0
    } else {
        wrap_deg_360(y.atan2(x).to_degrees())
    };
    BearingDistance {
        bearing_deg,
        distance_m,
    }
}

/// Radii of curvature of the ellipsoid at latitude `lat_deg`: (meridian M, prime vertical N), m.
pub fn radii_of_curvature(lat_deg: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let s = lat_deg.to_radians().sin();
    let w2 = 1.0 - e2 * s * s;
    let n = WGS84_A / w2.sqrt();
    let m = WGS84_A * (1.0 - e2) / (w2 * w2.sqrt());
    (m, n)
}

/// East and north offset of `to` from `from`, m, on the local plane at their mean latitude.
pub fn east_north(from: GeoPoint, to: GeoPoint) -> (f64, f64) {
    let mean_lat = 0.5 * (from.lat_deg + to.lat_deg);
    let (m, n) = radii_of_curvature(mean_lat);
    let north = (to.lat_deg - from.lat_deg).to_radians() * m;
    let east =
        wrap_deg_180(to.lon_deg - from.lon_deg).to_radians() * n * mean_lat.to_radians().cos();
    (east, north)
}

/// Bearing and distance on the local east-north plane.
pub fn plane_inverse(from: GeoPoint, to: GeoPoint) -> BearingDistance {
    let (east, north) = east_north(from, to);
    let distance_m = east.hypot(north);
    let bearing_deg = if distance_m == 0.0 {
        0.0
    } else {
        wrap_deg_360(east.atan2(north).to_degrees())
    };
    BearingDistance {
        bearing_deg,
        distance_m,
    }
}

/// The point `east_m` east and `north_m` north of `origin` on its local plane (for waypoints
/// given in metres, the simulator and tests). Latitude is clamped to ±90°, longitude wrapped.
pub fn offset(origin: GeoPoint, east_m: f64, north_m: f64) -> GeoPoint {
    let (m, _) = radii_of_curvature(origin.lat_deg);
    let lat = (origin.lat_deg + (north_m / m).to_degrees()).clamp(-90.0, 90.0);
    let mean_lat = 0.5 * (origin.lat_deg + lat);
    let (_, n) = radii_of_curvature(mean_lat);
    let cos = mean_lat.to_radians().cos().max(1e-12);
    let lon = wrap_deg_180(origin.lon_deg + (east_m / (n * cos)).to_degrees());
    GeoPoint {
        lat_deg: lat,
        lon_deg: if lon == -180.0 { 180.0 } else { lon },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p(lat: f64, lon: f64) -> GeoPoint {
        GeoPoint {
            lat_deg: lat,
            lon_deg: lon,
        }
    }

    fn dms(d: f64, m: f64, s: f64) -> f64 {
        d.signum() * (d.abs() + m / 60.0 + s / 3600.0)
    }

    #[test]
    fn vincenty_reference_flinders_peak_to_buninyong() {
        // Vincenty (1975) / Geoscience Australia's published example (GRS80, which differs
        // from WGS84 by far less than the tolerance here): 54 972.271 m, azimuth 306°52'05.37".
        let from = p(-dms(37.0, 57.0, 3.72030), dms(144.0, 25.0, 29.52440));
        let to = p(-dms(37.0, 39.0, 10.15610), dms(143.0, 55.0, 35.38390));
        let r = vincenty_inverse(from, to).unwrap();
        assert!((r.distance_m - 54_972.271).abs() < 0.002, "{r:?}");
        assert!(
            (r.bearing_deg - dms(306.0, 52.0, 5.37)).abs() < 1e-5,
            "{r:?}"
        );
    }

    #[test]
    fn geographiclib_reference_jfk_to_lhr() {
        // GeographicLib's documented example: Inverse(40.6, -73.8, 51.6, -0.5) on WGS84 gives
        // s12 = 5 551 759.400 m, azi1 = 51.198883°.
        let r = ellipsoid_inverse(p(40.6, -73.8), p(51.6, -0.5));
        assert!((r.distance_m - 5_551_759.400).abs() < 0.01, "{r:?}");
        assert!((r.bearing_deg - 51.198_883).abs() < 1e-5, "{r:?}");
    }

    #[test]
    fn meridian_quadrant_and_equator() {
        // Equator to pole along a meridian: the WGS84 meridian quadrant, 10 001 965.729 m.
        let r = ellipsoid_inverse(p(0.0, 0.0), p(90.0, 0.0));
        assert!((r.distance_m - 10_001_965.729).abs() < 0.01, "{r:?}");
        assert!(r.bearing_deg.abs() < 1e-9);
        // One degree along the equator: a·π/180.
        let r = ellipsoid_inverse(p(0.0, 0.0), p(0.0, 1.0));
        assert!((r.distance_m - WGS84_A.to_radians()).abs() < 1e-6, "{r:?}");
        assert!((r.bearing_deg - 90.0).abs() < 1e-9);
    }

    #[test]
    fn antipodal_points_fall_back_instead_of_failing() {
        let from = p(0.0, 0.0);
        let to = p(0.5, 179.7);
        assert!(vincenty_inverse(from, to).is_none());
        let r = ellipsoid_inverse(from, to);
        assert!(r.distance_m.is_finite() && r.bearing_deg.is_finite());
        // Half the meridian ellipse is 20 003 931 m; the sphere is within 0.5 %.
        assert!(
            (r.distance_m - 20_003_931.0).abs() / 20_003_931.0 < 0.005,
            "{r:?}"
        );
    }

    #[test]
    fn coincident_points() {
        let a = p(51.0, 7.0);
        assert_eq!(ellipsoid_inverse(a, a).distance_m, 0.0);
        assert_eq!(plane_inverse(a, a).distance_m, 0.0);
        assert_eq!(sphere_inverse(a, a).distance_m, 0.0);
    }

    #[test]
    fn plane_agrees_with_ellipsoid_over_short_distances() {
        let a = p(51.0, 7.0);
        for (e, n) in [(100.0, 0.0), (0.0, 250.0), (-300.0, 400.0), (700.0, -700.0)] {
            let b = offset(a, e, n);
            let g = ellipsoid_inverse(a, b);
            let q = plane_inverse(a, b);
            assert!((g.distance_m - q.distance_m).abs() < 0.01, "{g:?} {q:?}");
            assert!(wrap_deg_180(g.bearing_deg - q.bearing_deg).abs() < 0.01);
            assert!((q.distance_m - (e * e + n * n).sqrt()).abs() < 0.01);
        }
    }

    #[test]
    fn crossing_the_antimeridian() {
        let r = ellipsoid_inverse(p(0.0, 179.9995), p(0.0, -179.9995));
        assert!(
            (r.distance_m - 0.001 * WGS84_A.to_radians()).abs() < 1e-4,
            "{r:?}"
        );
        assert!((r.bearing_deg - 90.0).abs() < 1e-6);
        let q = plane_inverse(p(0.0, 179.9995), p(0.0, -179.9995));
        assert!((q.distance_m - r.distance_m).abs() < 1e-4);
    }

    proptest! {
        #[test]
        fn always_finite_and_in_range(
            lat1 in -90f64..=90.0, lon1 in -180f64..=180.0,
            lat2 in -90f64..=90.0, lon2 in -180f64..=180.0,
        ) {
            for g in [Geodesy::Ellipsoid, Geodesy::Plane] {
                let r = inverse(p(lat1, lon1), p(lat2, lon2), g);
                prop_assert!(r.distance_m.is_finite() && r.distance_m >= 0.0);
                prop_assert!((0.0..360.0).contains(&r.bearing_deg));
            }
            let r = ellipsoid_inverse(p(lat1, lon1), p(lat2, lon2));
            prop_assert!(r.distance_m <= 20_004_000.0);
        }

        #[test]
        fn plane_matches_the_geodesic_below_a_kilometre(
            lat in -80f64..80.0, lon in -180f64..180.0, e in -700f64..700.0, n in -700f64..700.0,
        ) {
            let a = p(lat, lon);
            let b = offset(a, e, n);
            let g = ellipsoid_inverse(a, b);
            let q = plane_inverse(a, b);
            prop_assert!((g.distance_m - q.distance_m).abs() < 0.05, "{g:?} {q:?}");
            if g.distance_m > 5.0 {
                prop_assert!(wrap_deg_180(g.bearing_deg - q.bearing_deg).abs() < 0.1, "{g:?} {q:?}");
            }
        }

        #[test]
        fn offset_round_trips(e in -2000f64..2000.0, n in -2000f64..2000.0, lat in -80f64..80.0) {
            let a = p(lat, 13.0);
            let b = offset(a, e, n);
            let (e2, n2) = east_north(a, b);
            prop_assert!((e - e2).abs() < 0.05 && (n - n2).abs() < 0.05, "{e} {n} {e2} {n2}");
        }
    }
}
