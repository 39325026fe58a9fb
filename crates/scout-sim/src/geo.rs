//! The GPS datum: the WGS84 position of the world's origin, and the conversion between the
//! world plane (x east, y north, metres) and latitude/longitude.
//!
//! A local tangent plane with the ellipsoid's radii of curvature at the datum: over the
//! hundred metres of a world its error is below a millimetre, far under any GPS error.

/// WGS84 semi-major axis, m.
const A: f64 = 6_378_137.0;
/// WGS84 first eccentricity squared.
const E2: f64 = 6.694_379_990_14e-3;

/// The world's origin on the globe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Metres per degree of latitude and of longitude at the datum.
    m_per_deg_lat: f64,
    m_per_deg_lon: f64,
}

impl Datum {
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        let phi = lat_deg.to_radians();
        let w = (1.0 - E2 * phi.sin().powi(2)).sqrt();
        let meridian = A * (1.0 - E2) / (w * w * w);
        let normal = A / w;
        Self {
            lat_deg,
            lon_deg,
            m_per_deg_lat: meridian.to_radians(),
            m_per_deg_lon: (normal * phi.cos()).to_radians(),
        }
    }

    /// World point (east, north) of a WGS84 position.
    pub fn to_local(&self, lat_deg: f64, lon_deg: f64) -> crate::geom::Vec2 {
        crate::geom::Vec2::new(
            (lon_deg - self.lon_deg) * self.m_per_deg_lon,
            (lat_deg - self.lat_deg) * self.m_per_deg_lat,
        )
    }

    /// WGS84 position (lat, lon) of a world point.
    pub fn to_geo(&self, p: crate::geom::Vec2) -> (f64, f64) {
        (
            self.lat_deg + p.y / self.m_per_deg_lat,
            self.lon_deg + p.x / self.m_per_deg_lon,
        )
    }

    /// The world point as a [`scout_types::GeoPoint`].
    pub fn geo_point(&self, p: crate::geom::Vec2) -> Option<scout_types::GeoPoint> {
        let (lat, lon) = self.to_geo(p);
        scout_types::GeoPoint::new(lat, lon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;

    #[test]
    fn a_degree_at_51_north() {
        let d = Datum::new(51.0, 7.0);
        // Published values for 51°: 111 238 m per degree of latitude, 70 197 m of longitude.
        let p = d.to_local(52.0, 8.0);
        assert!((p.y - 111_238.0).abs() < 50.0, "{p:?}");
        assert!((p.x - 70_197.0).abs() < 50.0, "{p:?}");
        let (lat, lon) = d.to_geo(Vec2::new(30.0, -40.0));
        let back = d.to_local(lat, lon);
        assert!((back.x - 30.0).abs() < 1e-9 && (back.y + 40.0).abs() < 1e-9);
    }
}
