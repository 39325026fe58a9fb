//! SI newtypes. They are thin on purpose: a named type at every crate boundary, plain `f64`
//! arithmetic inside a core.

use serde::{Deserialize, Serialize};

macro_rules! unit {
    ($(#[$doc:meta])* $name:ident, $sym:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
        #[serde(transparent)]
        pub struct $name(pub f64);

        impl $name {
            /// The raw value in SI units.
            #[inline]
            pub const fn get(self) -> f64 {
                self.0
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{} {}", self.0, $sym)
            }
        }

        impl std::ops::Add for $name {
            type Output = Self;
            fn add(self, o: Self) -> Self { Self(self.0 + o.0) }
        }
        impl std::ops::Sub for $name {
            type Output = Self;
            fn sub(self, o: Self) -> Self { Self(self.0 - o.0) }
        }
        impl std::ops::Neg for $name {
            type Output = Self;
            fn neg(self) -> Self { Self(-self.0) }
        }
        impl std::ops::Mul<f64> for $name {
            type Output = Self;
            fn mul(self, k: f64) -> Self { Self(self.0 * k) }
        }
    };
}

unit!(/// A length in metres.
    Meters, "m");
unit!(/// A speed in metres per second.
    MetersPerSecond, "m/s");
unit!(/// An angle in radians. Robot-frame angles are counter-clockwise positive.
    Radians, "rad");
unit!(/// An angular rate in radians per second, counter-clockwise positive.
    RadiansPerSecond, "rad/s");
unit!(/// A current in amperes.
    Amperes, "A");
unit!(/// A voltage in volts.
    Volts, "V");

impl Radians {
    /// From degrees (same sign convention).
    pub fn from_deg(deg: f64) -> Self {
        Self(deg.to_radians())
    }
    /// In degrees (same sign convention).
    pub fn deg(self) -> f64 {
        self.0.to_degrees()
    }
}

impl Meters {
    /// From millimetres, the unit of the TiM and the ultrasonic sensors.
    pub fn from_mm(mm: f64) -> Self {
        Self(mm / 1000.0)
    }
    /// In millimetres.
    pub fn mm(self) -> f64 {
        self.0 * 1000.0
    }
}

impl Amperes {
    /// From milliamperes, the unit of the ARM board's current sensors.
    pub fn from_ma(ma: f64) -> Self {
        Self(ma / 1000.0)
    }
}

/// A WGS84 position in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoPoint {
    /// Latitude, degrees north positive, in [−90, 90].
    pub lat_deg: f64,
    /// Longitude, degrees east positive, in [−180, 180].
    pub lon_deg: f64,
}

impl GeoPoint {
    /// A point, if both coordinates are finite and in range; `None` otherwise.
    pub fn new(lat_deg: f64, lon_deg: f64) -> Option<Self> {
        let ok = lat_deg.is_finite()
            && lon_deg.is_finite()
            && (-90.0..=90.0).contains(&lat_deg)
            && (-180.0..=180.0).contains(&lon_deg);
        ok.then_some(Self { lat_deg, lon_deg })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        assert_eq!(Meters::from_mm(1500.0), Meters(1.5));
        assert!((Radians::from_deg(180.0).get() - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(Amperes::from_ma(250.0), Amperes(0.25));
        assert_eq!((Meters(1.0) + Meters(0.5)) * 2.0, Meters(3.0));
    }

    #[test]
    fn geo_point_rejects_out_of_range() {
        assert!(GeoPoint::new(51.0, 7.0).is_some());
        assert!(GeoPoint::new(91.0, 7.0).is_none());
        assert!(GeoPoint::new(0.0, f64::NAN).is_none());
        assert!(GeoPoint::new(0.0, -180.5).is_none());
    }
}
