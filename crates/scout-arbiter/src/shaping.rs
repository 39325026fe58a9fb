//! Drive shaping: acceleration, deceleration and turn-rate limits, skid-steer mixing into
//! left/right wheel speeds, and wheel-speed saturation that keeps the curvature.
//!
//! Limits are applied over the real time since the previous command (`now − last`). A stop
//! is never shaped: it goes out at once and the next motion starts again from rest.

use scout_types::Stamp;
use scout_types::config::RobotParams;

/// The longest step a rate limit integrates over; after a longer pause the robot starts
/// from what it was last told, not from a huge allowance.
const MAX_DT_S: f64 = 0.25;

/// A shaped command: body speeds and the wheel speeds they mix into.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaped {
    pub linear: f64,
    pub angular: f64,
    pub left: f64,
    pub right: f64,
}

/// Rate limiter and mixer. Remembers the last command it produced.
#[derive(Debug, Clone, Default)]
pub struct Shaper {
    last_linear: f64,
    last_angular: f64,
    last_time: Option<Stamp>,
}

impl Shaper {
    pub fn new() -> Self {
        Self::default()
    }

    /// The last body command produced (`(v, ω)`).
    pub fn last(&self) -> (f64, f64) {
        (self.last_linear, self.last_angular)
    }

    /// A stop, at once.
    pub fn stop(&mut self, now: Stamp) -> Shaped {
        self.last_linear = 0.0;
        self.last_angular = 0.0;
        self.last_time = Some(now);
        Shaped::default()
    }

    /// Replaces the remembered last command (after a final safety correction).
    pub fn set_last(&mut self, linear: f64, angular: f64) {
        self.last_linear = linear;
        self.last_angular = angular;
    }

    /// Shapes the desired `(v, ω)`. With `urgent`, speed magnitudes may drop at once (a safety
    /// limit); increases are always rate-limited.
    pub fn shape(
        &mut self,
        linear: f64,
        angular: f64,
        now: Stamp,
        urgent: bool,
        robot: &RobotParams,
    ) -> Shaped {
        let dt = self
            .last_time
            .map(|t| now.saturating_duration_since(t).as_secs_f64())
            .unwrap_or(0.0)
            .min(MAX_DT_S);
        self.last_time = Some(now);
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let max_turn = finite(robot.max_turn_rate_dps).abs().to_radians();
        let max_wheel = finite(robot.max_wheel_speed_mps).abs();
        let linear = finite(linear).clamp(-max_wheel, max_wheel);
        let angular = finite(angular).clamp(-max_turn, max_turn);

        let down = if urgent {
            f64::INFINITY
        } else {
            finite(robot.max_decel_mps2).abs() * dt
        };
        let v = rate_limit(
            self.last_linear,
            linear,
            finite(robot.max_accel_mps2).abs() * dt,
            down,
        );
        let ang = finite(robot.max_angular_accel_dps2).abs().to_radians() * dt;
        let w = rate_limit(
            self.last_angular,
            angular,
            ang,
            if urgent { f64::INFINITY } else { ang },
        );
        let out = mix(v, w, robot);
        self.last_linear = out.linear;
        self.last_angular = out.angular;
        out
    }
}

/// Moves `last` toward `target`, by at most `up` when the magnitude grows and `down` when it
/// shrinks; a sign change brakes through zero first.
fn rate_limit(last: f64, target: f64, up: f64, down: f64) -> f64 {
    if last == 0.0 || (last.signum() == target.signum() && target.abs() >= last.abs()) {
        let grown = last + (target - last).clamp(-up, up);
        // Never overshoot the target.
        if (target - last).abs() <= up {
            target
        } else {
            grown
        }
    } else if last.signum() == target.signum() || target == 0.0 {
        if (last - target).abs() <= down {
            target
        } else {
            last - last.signum() * down
        }
    } else if last.abs() <= down {
        // Through zero within this step: what is left is the start of the new direction.
        target.signum() * target.abs().min(up)
    } else {
        last - last.signum() * down
    }
}

/// Skid-steer mixing with saturation: when a wheel would exceed its top speed, both body
/// speeds are scaled down together so that the curvature ω/v stays the same.
pub fn mix(linear: f64, angular: f64, robot: &RobotParams) -> Shaped {
    let track = if robot.track_m.is_finite() && robot.track_m > 0.0 {
        robot.track_m
    } else {
        0.38
    };
    let max_wheel = if robot.max_wheel_speed_mps.is_finite() {
        robot.max_wheel_speed_mps.abs()
    } else {
        0.0
    };
    let (mut v, mut w) = (linear, angular);
    let half = w * track / 2.0;
    let peak = (v - half).abs().max((v + half).abs());
    if peak > max_wheel && peak > 0.0 {
        let k = max_wheel / peak;
        v *= k;
        w *= k;
    }
    let half = w * track / 2.0;
    Shaped {
        linear: v,
        angular: w,
        left: v - half,
        right: v + half,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn robot() -> RobotParams {
        RobotParams::default()
    }

    #[test]
    fn mixing_conventions() {
        // A positive turn rate (left, CCW) makes the right wheel faster.
        let s = mix(0.5, 1.0, &robot());
        assert!(s.right > s.left);
        assert!((s.right - s.left - robot().track_m).abs() < 1e-12);
        assert!(((s.left + s.right) / 2.0 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn saturation_keeps_curvature() {
        let r = robot();
        let s = mix(1.0, 4.0, &r);
        assert!(s.left.abs() <= r.max_wheel_speed_mps + 1e-12);
        assert!(s.right.abs() <= r.max_wheel_speed_mps + 1e-12);
        assert!((s.angular / s.linear - 4.0).abs() < 1e-12);
    }

    #[test]
    fn acceleration_is_limited_and_stop_is_not() {
        let r = robot();
        let t0 = Stamp::now();
        let mut sh = Shaper::new();
        sh.stop(t0);
        let a = sh.shape(1.0, 0.0, t0 + Duration::from_millis(100), false, &r);
        assert!((a.linear - r.max_accel_mps2 * 0.1).abs() < 1e-9, "{a:?}");
        let b = sh.shape(1.0, 0.0, t0 + Duration::from_millis(200), false, &r);
        assert!((b.linear - 0.2).abs() < 1e-9);
        // Braking is limited too...
        let c = sh.shape(0.0, 0.0, t0 + Duration::from_millis(250), false, &r);
        assert!(
            (c.linear - (0.2 - r.max_decel_mps2 * 0.05)).abs() < 1e-9,
            "{c:?}"
        );
        // ... but an urgent limit and a stop are immediate.
        let d = sh.shape(0.0, 0.0, t0 + Duration::from_millis(260), true, &r);
        assert_eq!(d.linear, 0.0);
        let e = sh.stop(t0 + Duration::from_millis(270));
        assert_eq!(e, Shaped::default());
    }

    #[test]
    fn turn_rate_is_limited() {
        let r = robot();
        let t0 = Stamp::now();
        let mut sh = Shaper::new();
        sh.stop(t0);
        let mut t = t0;
        for _ in 0..100 {
            t += Duration::from_millis(50);
            let s = sh.shape(0.0, 10.0, t, false, &r);
            assert!(s.angular <= r.max_turn_rate_dps.to_radians() + 1e-12);
        }
        assert!((sh.last().1 - r.max_turn_rate_dps.to_radians()).abs() < 1e-9);
    }

    #[test]
    fn reversal_brakes_through_zero() {
        assert_eq!(rate_limit(0.5, -0.5, 0.1, 0.2), 0.3);
        assert!((rate_limit(0.1, -0.5, 0.1, 0.2) - -0.1).abs() < 1e-12);
        assert_eq!(rate_limit(0.0, 0.05, 0.1, 0.2), 0.05);
    }
}
