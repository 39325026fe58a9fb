//! The angle conventions of Scout (`docs/navigation.md`, "Conventions"). Everything that converts between frames calls
//! these functions; nothing else does its own `± 90°` or `360 −`.
//!
//! | quantity | zero | positive | unit |
//! |---|---|---|---|
//! | robot frame angle φ | straight ahead (x) | counter-clockwise (left, y) | rad |
//! | SICK beam angle | to the right of the scanner | counter-clockwise; 90° = ahead | deg |
//! | compass heading | magnetic north | clockwise | deg, [0, 360) |
//! | true heading / bearing | true north | clockwise | deg, [0, 360) |
//!
//! - robot angle = SICK angle − 90° (beam 0 of a TiM310 at −45° is −135°, right and behind).
//! - true heading = magnetic heading + declination (east positive) + mount offset.
//! - goal direction in the robot frame = −wrap(bearing − true heading), because bearings turn
//!   clockwise and robot angles counter-clockwise: a goal to the right is negative.

use std::f64::consts::PI;

/// Wraps degrees into (−180, 180]. The seed's `fabs(x) − 360` lost the sign; this does not.
pub fn wrap_deg_180(deg: f64) -> f64 {
    let mut a = deg % 360.0;
    if a <= -180.0 {
        a += 360.0;
    } else if a > 180.0 {
        a -= 360.0;
    }
    a
}

/// Wraps degrees into [0, 360).
pub fn wrap_deg_360(deg: f64) -> f64 {
    let a = deg.rem_euclid(360.0);
    // rem_euclid of a tiny negative number can round to exactly 360.0.
    if a >= 360.0 { 0.0 } else { a }
}

/// Wraps radians into (−π, π].
pub fn wrap_pi(rad: f64) -> f64 {
    let mut a = rad % (2.0 * PI);
    if a <= -PI {
        a += 2.0 * PI;
    } else if a > PI {
        a -= 2.0 * PI;
    }
    a
}

/// A SICK scanner's beam angle (degrees, 0° to the right, 90° ahead) to a robot-frame angle
/// (radians, 0 ahead, CCW positive). `upside_down` mirrors the scan for a scanner mounted
/// upside down, whose beams run clockwise.
pub fn sick_deg_to_robot_rad(sick_deg: f64, upside_down: bool) -> f64 {
    let robot_deg = sick_deg - 90.0;
    let robot_deg = if upside_down { -robot_deg } else { robot_deg };
    robot_deg.to_radians()
}

/// True heading (degrees clockwise from true north, [0, 360)) from a compass reading.
pub fn true_heading_deg(magnetic_deg: f64, declination_deg: f64, mount_offset_deg: f64) -> f64 {
    wrap_deg_360(magnetic_deg + declination_deg + mount_offset_deg)
}

/// The direction to a goal in the robot frame (radians, CCW positive, (−π, π]), from the
/// bearing to the goal and the robot's true heading (both degrees clockwise from true north).
pub fn bearing_to_robot_rad(bearing_deg: f64, true_heading_deg: f64) -> f64 {
    // Clockwise difference in (−180, 180], then flip to CCW. The flip maps 180 to −180,
    // which `wrap_pi` brings back to +π so that the range stays (−π, π].
    wrap_pi(-wrap_deg_180(bearing_deg - true_heading_deg).to_radians())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn wrap_keeps_the_sign() {
        // The seed's mistake (2): −200° became −160°; it must be +160°.
        assert!(close(wrap_deg_180(-200.0), 160.0));
        assert!(close(wrap_deg_180(200.0), -160.0));
        assert!(close(wrap_deg_180(180.0), 180.0));
        assert!(close(wrap_deg_180(-180.0), 180.0));
        assert!(close(wrap_deg_180(540.0), 180.0));
        assert!(close(wrap_deg_360(-90.0), 270.0));
        assert!(close(wrap_deg_360(720.0), 0.0));
    }

    #[test]
    fn tim310_beams_in_robot_frame() {
        // Beam 0 at SICK −45° is right-behind, beam 135 at 90° is ahead, beam 270 at 225° is
        // left-behind.
        assert!(close(
            sick_deg_to_robot_rad(-45.0, false),
            (-135.0f64).to_radians()
        ));
        assert!(close(sick_deg_to_robot_rad(90.0, false), 0.0));
        assert!(close(
            sick_deg_to_robot_rad(225.0, false),
            135.0f64.to_radians()
        ));
        // Upside down, the first beam is on the left.
        assert!(close(
            sick_deg_to_robot_rad(-45.0, true),
            135.0f64.to_radians()
        ));
    }

    #[test]
    fn heading_and_goal_direction() {
        // Declination east positive adds to the magnetic heading.
        assert!(close(true_heading_deg(350.0, 15.0, 0.0), 5.0));
        // Facing north, a goal due east (bearing 90) is to the right: negative.
        assert!(close(bearing_to_robot_rad(90.0, 0.0), -PI / 2.0));
        // Facing east, a goal due north is to the left: positive.
        assert!(close(bearing_to_robot_rad(0.0, 90.0), PI / 2.0));
        // Directly behind maps to +π, never −π.
        assert!(close(bearing_to_robot_rad(180.0, 0.0), PI));
    }

    proptest! {
        #[test]
        fn wraps_stay_in_range(d in -1e6f64..1e6) {
            let a = wrap_deg_180(d);
            prop_assert!(a > -180.0 && a <= 180.0);
            let b = wrap_deg_360(d);
            prop_assert!((0.0..360.0).contains(&b));
            let r = wrap_pi(d.to_radians());
            prop_assert!(r > -PI && r <= PI);
            // Wrapping never changes the direction.
            prop_assert!(((a - d).rem_euclid(360.0) < 1e-6) || ((a - d).rem_euclid(360.0) > 360.0 - 1e-6));
        }

        #[test]
        fn goal_direction_in_range(b in 0f64..360.0, h in 0f64..360.0) {
            let r = bearing_to_robot_rad(b, h);
            prop_assert!(r > -PI && r <= PI);
        }
    }
}
