//! Wire units <-> SI, in one place: device units (mm, mA, mV, centidegrees) stop at the crate
//! boundary, and everything past it is in SI.

use scout_link::SensorFrame;
use scout_types::{
    Amperes, Currents, Heading, Meters, MetersPerSecond, Sensors, Stamp, Ultrasonic, Volts,
};

/// A sensor frame in SI, stamped with its receive time. A compass value outside
/// `0..36000` centidegrees is reported as no heading (the board sends `None` itself when the
/// compass fails; an out-of-range value is a firmware bug the session counts).
pub fn sensors_from_wire(frame: &SensorFrame, stamp: Stamp) -> Sensors {
    let range = |mm: u16| (mm > 0).then(|| Meters::from_mm(f64::from(mm)));
    Sensors {
        stamp,
        seq: frame.seq,
        board_time_ms: frame.board_time_ms,
        heading: frame.compass_cdeg.filter(|&c| c < 36_000).map(|c| Heading {
            magnetic_deg: f64::from(c) / 100.0,
        }),
        ultrasonic: Ultrasonic {
            ranges: frame.ultrasonic_mm.map(range),
        },
        currents: Currents {
            electronics: Amperes::from_ma(f64::from(frame.electronics_ma)),
            motors: Amperes::from_ma(f64::from(frame.motors_ma)),
        },
        battery: Volts(f64::from(frame.battery_mv) / 1000.0),
    }
}

/// A wheel speed on the wire: millimetres per second, rounded, saturated to the `i16` range
/// (±32.767 m/s, far beyond any rover). Not-a-number becomes 0: a broken command stops.
pub fn wheel_to_wire(speed: MetersPerSecond) -> i16 {
    let mm_s = speed.0 * 1000.0;
    if !mm_s.is_finite() {
        return if mm_s.is_nan() {
            0
        } else if mm_s > 0.0 {
            i16::MAX
        } else {
            -i16::MAX
        };
    }
    // -i16::MAX, not i16::MIN: the range is symmetric so that mirroring a command is exact.
    mm_s.round()
        .clamp(-f64::from(i16::MAX), f64::from(i16::MAX)) as i16
}

/// A wire wheel speed in SI.
pub fn wheel_from_wire(mm_s: i16) -> MetersPerSecond {
    MetersPerSecond(f64::from(mm_s) / 1000.0)
}

/// Sensor values in SI -> the wire frame the board would send (for the emulator).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct WireSensors {
    pub compass_cdeg: Option<u16>,
    pub ultrasonic_mm: [u16; 3],
    pub electronics_ma: i32,
    pub motors_ma: i32,
    pub battery_mv: u16,
}

pub(crate) fn sat_u16(x: f64) -> u16 {
    if x.is_nan() {
        0
    } else {
        x.round().clamp(0.0, f64::from(u16::MAX)) as u16
    }
}

pub(crate) fn sat_i32(x: f64) -> i32 {
    if x.is_nan() {
        0
    } else {
        x.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_frame_to_si() {
        let f = SensorFrame {
            seq: 3,
            board_time_ms: 1500,
            compass_cdeg: Some(27_345),
            ultrasonic_mm: [1234, 0, 3999],
            electronics_ma: 812,
            motors_ma: -250,
            battery_mv: 12_480,
        };
        let s = sensors_from_wire(&f, Stamp::now());
        assert_eq!(s.heading.map(|h| h.magnetic_deg), Some(273.45));
        assert_eq!(
            s.ultrasonic.ranges,
            [Some(Meters(1.234)), None, Some(Meters(3.999))]
        );
        assert_eq!(s.currents.electronics, Amperes(0.812));
        assert_eq!(s.currents.motors, Amperes(-0.25));
        assert_eq!(s.battery, Volts(12.48));
        assert_eq!((s.seq, s.board_time_ms), (3, 1500));
        let bad = SensorFrame {
            compass_cdeg: Some(36_000),
            ..f
        };
        assert_eq!(sensors_from_wire(&bad, Stamp::now()).heading, None);
    }

    #[test]
    fn wheel_speeds_round_and_saturate() {
        assert_eq!(wheel_to_wire(MetersPerSecond(0.5)), 500);
        assert_eq!(wheel_to_wire(MetersPerSecond(-0.2504)), -250);
        assert_eq!(wheel_to_wire(MetersPerSecond(0.0004)), 0);
        assert_eq!(wheel_to_wire(MetersPerSecond(1e9)), i16::MAX);
        assert_eq!(wheel_to_wire(MetersPerSecond(-1e9)), -i16::MAX);
        assert_eq!(wheel_to_wire(MetersPerSecond(f64::NAN)), 0);
        assert_eq!(wheel_to_wire(MetersPerSecond(f64::NEG_INFINITY)), -i16::MAX);
        assert_eq!(wheel_from_wire(-250), MetersPerSecond(-0.25));
    }
}
