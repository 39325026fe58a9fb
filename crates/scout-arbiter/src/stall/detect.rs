//! The stall detector: commanded to move, not moving, drawing a stall current.
//!
//! Sans-I/O: each decision hands it the command in force, the motor current and compass
//! heading of a fresh sensor frame and the latest GPS fix, with the time. The current is the
//! strong sign: a held motor draws several times its running current, more than most
//! manoeuvres do. The observed motion confirms or vetoes: the
//! receiver's speed over ground (a Doppler measurement, independent of the wheels) from a
//! fix taken after the signs began. The pose estimate cannot: its process model predicts with
//! the commanded speeds, so during a stall it moves on at about the commanded speed until the
//! fixes pull it back (measured: over 0.5 s the estimate moved as far as commanded).
//!
//! A stall is declared once the command and the current have held for `stall.debounce_s`
//! and a fix since confirms that the robot does not move (its speed at most
//! `stall.max_motion_ratio` of the commanded speed). A fix that shows it moving calls it a
//! climb, not a stall, and the detector looks again. So does the compass: a skid-steer turns
//! at well under its wheels' rate, but a held one does not turn at all, so a net turn of the
//! heading (either way) by more than [`TURN_MOTION_RATIO`] of the commanded turn plus 5° says
//! it moves. That covers a turn on the spot, which the speed over ground cannot
//! tell, and a hard start out of a turn, which it lags: both draw a stall current (the
//! Jackal's 3 rad/s in place about 8.5 A in the simulator). Without either (no GPS, a fix
//! without speed, a turn without a compass) the current decides alone [`CONFIRM_WAIT_S`]
//! later.

use scout_types::GpsFix;
use scout_types::Stamp;
use scout_types::config::StallParams;

/// A fix older than this does not confirm a stall, s.
const FIX_STALE_S: f64 = 1.0;
/// A fix confirms only when it was taken at least this long after the signs began (the
/// receiver's speed lags the motion), s.
const FIX_LAG_S: f64 = 0.2;
/// Without a confirming fix, the current decides alone this long after the debounce, s.
pub const CONFIRM_WAIT_S: f64 = 0.5;
/// Speed-over-ground noise allowed on top of the ratio, m/s.
const SPEED_NOISE_MPS: f64 = 0.05;
/// A gap between two steps longer than this counts as this long in the commanded travel, s.
const MAX_STEP_S: f64 = 0.5;
/// A turn on the spot that the compass saw follow at least this share of the commanded turn
/// is a turn, not a stall: skid-steers turn at 40–90 % of the rate their wheels ask
/// (`docs/simulator.md`, wheel slip); a held robot at none.
pub const TURN_MOTION_RATIO: f64 = 0.25;
/// Compass noise, and the shift of its motor-current bias as a held motor's current climbs,
/// allowed on top of the ratio, rad (5°).
const HEADING_NOISE_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// What the detector looks at in one step.
#[derive(Debug, Clone, Copy)]
pub struct Signs<'a> {
    /// The command in force since the previous step: forward speed (m/s), turn rate (rad/s).
    pub commanded: (f64, f64),
    /// The motors' current from a fresh sensor frame, A (`None`: no fresh frame).
    pub current_a: Option<f64>,
    /// The latest GPS fix (its speed over ground).
    pub fix: Option<&'a GpsFix>,
    /// The compass's heading from the same fresh frame, degrees clockwise from magnetic north
    /// (`None`: no compass, or no fresh frame).
    pub heading_deg: Option<f64>,
}

/// A declared stall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// When the signs began to hold.
    pub since: Stamp,
    /// How long they held, s.
    pub held_s: f64,
    /// The highest current meanwhile, A.
    pub current_a: f64,
    /// The commanded travel meanwhile (wheel travel: forward and turning), m.
    pub commanded_m: f64,
    /// The confirming fix's speed over ground, m/s (`None`: the current decided alone).
    pub gps_speed_mps: Option<f64>,
    /// The command was backwards: the obstacle is behind.
    pub reverse: bool,
}

#[derive(Debug, Clone, Copy)]
struct Suspect {
    since: Stamp,
    last: Stamp,
    commanded_m: f64,
    peak_a: f64,
    reverse: bool,
    /// The commanded turn since the start, rad (magnitude).
    commanded_turn_rad: f64,
    /// The compass's last heading, and how far it has turned since the start (net, rad).
    heading: Option<(f64, f64)>,
}

/// See the module documentation.
#[derive(Debug, Clone, Default)]
pub struct StallDetector {
    suspect: Option<Suspect>,
}

impl StallDetector {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets a stall in the making (a stop, the back-off, a new configuration).
    pub fn reset(&mut self) {
        self.suspect = None;
    }

    /// Whether the signs of a stall hold now, but not yet for long enough.
    pub fn suspecting(&self) -> bool {
        self.suspect.is_some()
    }

    /// One step at `now`; `half_track` is half the distance between the wheels, m (a turn's
    /// wheel travel). Returns the stall when it is declared, once.
    pub fn step(
        &mut self,
        signs: &Signs,
        params: &StallParams,
        half_track: f64,
        now: Stamp,
    ) -> Option<Detection> {
        let (v, w) = signs.commanded;
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (v, w) = (finite(v), finite(w));
        let wheel = v.abs() + w.abs() * half_track.max(0.0);
        let asked = wheel >= params.min_command_mps.max(1e-3);
        let current = signs.current_a.filter(|a| a.is_finite());
        let stalling = current.is_some_and(|a| a >= params.current_a);
        if !(params.enabled && asked && stalling) {
            self.suspect = None;
            return None;
        }
        let current = current.unwrap_or(0.0);
        let s = self.suspect.get_or_insert(Suspect {
            since: now,
            last: now,
            commanded_m: 0.0,
            peak_a: current,
            reverse: v < 0.0,
            commanded_turn_rad: 0.0,
            heading: None,
        });
        let dt = now
            .saturating_duration_since(s.last)
            .as_secs_f64()
            .min(MAX_STEP_S);
        s.commanded_m += wheel * dt;
        s.commanded_turn_rad += w.abs() * dt;
        if let Some(h) = signs.heading_deg.filter(|h| h.is_finite()) {
            let h = h.to_radians();
            s.heading = Some(match s.heading {
                Some((last, turned)) => (h, turned + scout_types::angle::wrap_pi(h - last)),
                None => (h, 0.0),
            });
        }
        s.last = now;
        s.peak_a = s.peak_a.max(current);
        let held_s = now.saturating_duration_since(s.since).as_secs_f64();
        if held_s < params.debounce_s {
            return None;
        }
        let since = s.since;
        // The speed over ground of a fix taken since, while driving (not turning) on.
        let gps_speed = signs
            .fix
            .filter(|_| v.abs() >= params.min_command_mps.max(1e-3))
            .filter(|f| f.stamp.saturating_duration_since(since).as_secs_f64() >= FIX_LAG_S)
            .filter(|f| now.saturating_duration_since(f.stamp).as_secs_f64() <= FIX_STALE_S)
            .and_then(|f| f.speed)
            .map(|m| m.0)
            .filter(|m| m.is_finite());
        // The compass: a heading that followed the commanded turn says the robot moves (a
        // fast turn, or a hard start out of one, draws a stall current too, and the speed
        // over ground lags a hard acceleration). A held robot keeps its heading.
        let turned = s.heading.map(|(_, turned)| turned.abs());
        if let Some(t) = turned
            && t > TURN_MOTION_RATIO * s.commanded_turn_rad + HEADING_NOISE_RAD
        {
            // It turns. Look again from here.
            self.suspect = None;
            return None;
        }
        match gps_speed {
            Some(g) if g > params.max_motion_ratio * v.abs() + SPEED_NOISE_MPS => {
                // It moves, if slowly: a steep climb or soft ground, not a stall. Look
                // again from here.
                self.suspect = None;
                return None;
            }
            Some(_) => {}
            None if held_s < params.debounce_s + CONFIRM_WAIT_S => return None,
            None => {}
        }
        let s = *s;
        self.suspect = None;
        Some(Detection {
            since: s.since,
            held_s,
            current_a: s.peak_a,
            commanded_m: s.commanded_m,
            gps_speed_mps: gps_speed,
            reverse: s.reverse,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const HALF_TRACK: f64 = 0.19;

    fn params() -> StallParams {
        StallParams::default()
    }

    /// A fix taken at `at` with `speed` m/s over ground.
    fn fix(at: Stamp, speed: f64) -> GpsFix {
        GpsFix {
            stamp: at,
            utc_time_s: None,
            position: None,
            altitude: None,
            quality: scout_types::FixQuality::Gps,
            satellites: Some(9),
            hdop: Some(0.9),
            course_deg: Some(0.0),
            speed: Some(scout_types::MetersPerSecond(speed)),
            true_heading_deg: None,
            magnetic_variation_deg: None,
            trusted: true,
            distrust: None,
        }
    }

    /// Runs the detector at 15 Hz for `secs` with the command, current and GPS speed (fixes
    /// at 5 Hz) as functions of the time since the start; returns the time of the detection.
    fn run(
        secs: f64,
        cmd: impl Fn(f64) -> (f64, f64),
        amps: impl Fn(f64) -> Option<f64>,
        speed: impl Fn(f64) -> Option<f64>,
    ) -> Option<(f64, Detection)> {
        run_with_compass(secs, cmd, amps, speed, |_| None)
    }

    /// [`run`] with the compass's heading (degrees) as a function of the time too.
    fn run_with_compass(
        secs: f64,
        cmd: impl Fn(f64) -> (f64, f64),
        amps: impl Fn(f64) -> Option<f64>,
        speed: impl Fn(f64) -> Option<f64>,
        heading: impl Fn(f64) -> Option<f64>,
    ) -> Option<(f64, Detection)> {
        let t0 = Stamp::now();
        let mut d = StallDetector::new();
        let p = params();
        let steps = (secs * 15.0) as usize;
        // The fix in force: a receiver that stops giving speeds leaves its last fix in force,
        // growing old, as the arbiter's input does.
        let mut f = None;
        for k in 0..=steps {
            let t = k as f64 / 15.0;
            let now = t0 + Duration::from_secs_f64(t);
            // The latest 5 Hz epoch.
            let t_fix = (t * 5.0).floor() / 5.0;
            if let Some(v) = speed(t_fix) {
                f = Some(fix(t0 + Duration::from_secs_f64(t_fix), v));
            }
            let signs = Signs {
                commanded: cmd(t),
                current_a: amps(t),
                fix: f.as_ref(),
                heading_deg: heading(t),
            };
            if let Some(hit) = d.step(&signs, &p, HALF_TRACK, now) {
                return Some((t, hit));
            }
        }
        None
    }

    #[test]
    fn a_held_robot_drawing_the_stall_current_is_stalled_after_the_debounce() {
        // Driving at 0.5 m/s until 2 s, then held: the current jumps, the speed over ground
        // drops to the receiver's noise.
        let (t, hit) = run(
            6.0,
            |_| (0.5, 0.0),
            |t| Some(if t < 2.0 { 1.4 } else { 9.0 }),
            |t| Some(if t < 2.0 { 0.5 } else { 0.04 }),
        )
        .expect("a stall");
        assert!((2.5..2.6).contains(&t), "declared at {t}");
        assert!(hit.held_s >= 0.5 && hit.current_a == 9.0 && !hit.reverse);
        assert_eq!(hit.gps_speed_mps, Some(0.04));
        assert!((hit.commanded_m - 0.5 * hit.held_s).abs() < 0.05, "{hit:?}");
    }

    #[test]
    fn without_a_fix_the_current_decides_alone_a_little_later() {
        let (t, hit) = run(
            3.0,
            |_| (-0.3, 0.0),
            |t| Some(if t < 1.0 { 1.0 } else { 8.0 }),
            |_| None,
        )
        .expect("a stall");
        let due = 1.0 + 0.5 + CONFIRM_WAIT_S;
        assert!((due..due + 0.1).contains(&t), "declared at {t}");
        assert!(hit.reverse && hit.gps_speed_mps.is_none());
        // A spin on the spot: the speed over ground cannot tell; the current decides.
        let (t, _) = run(
            3.0,
            |_| (0.0, 1.0),
            |t| Some(if t < 1.0 { 3.0 } else { 8.0 }),
            |_| Some(0.0),
        )
        .expect("a stall");
        assert!((due..due + 0.1).contains(&t), "declared at {t}");
    }

    #[test]
    fn a_fast_turn_on_the_spot_that_the_compass_follows_is_no_stall() {
        // The Jackal's 3 rad/s in place draws 8.5 A, above the stall current; the compass
        // turns at 0.6 of the commanded rate (skid-steer slip), clockwise for a CCW command,
        // wrapping through north.
        let turn = |t: f64| Some((350.0 - 0.6 * 3.0 * t.to_degrees()).rem_euclid(360.0));
        let spin = |_| (0.0, 3.0);
        assert!(run_with_compass(5.0, spin, |_| Some(8.5), |_| Some(0.0), turn).is_none());
        // Held: the compass stands still (a few tenths of a degree of noise) and the
        // current decides, as without a compass.
        let held = |t: f64| Some(120.0 + 0.3 * (7.0 * t).sin());
        let (t, _) =
            run_with_compass(5.0, spin, |_| Some(8.5), |_| Some(0.0), held).expect("a stall");
        let due = 0.5 + CONFIRM_WAIT_S;
        assert!((due..due + 0.1).contains(&t), "declared at {t}");
        // A slow turn that follows a quarter of the command or less counts as held.
        let crawl = |t: f64| Some(200.0 + 0.2 * 3.0 * t.to_degrees());
        assert!(run_with_compass(5.0, spin, |_| Some(8.5), |_| Some(0.0), crawl).is_some());
    }

    #[test]
    fn a_high_current_while_moving_is_a_climb_not_a_stall() {
        // The receiver sees it move at 0.4 of the commanded 0.5 m/s: whatever the current.
        assert!(run(5.0, |_| (0.5, 0.0), |_| Some(9.0), |_| Some(0.4)).is_none());
    }

    #[test]
    fn a_fix_from_before_the_hold_does_not_confirm_it() {
        // Fixes stop coming at 2 s, when the hold begins: the last one (moving) is too old
        // to veto, and too early to confirm; the current decides alone.
        let (t, hit) = run(
            6.0,
            |_| (0.5, 0.0),
            |t| Some(if t < 2.0 { 1.4 } else { 9.0 }),
            |t| (t < 2.0).then_some(0.5),
        )
        .expect("a stall");
        assert!(hit.gps_speed_mps.is_none(), "{hit:?}");
        assert!(t >= 2.0 + 0.5 + CONFIRM_WAIT_S - 0.01, "declared at {t}");
    }

    #[test]
    fn no_stall_without_a_command_or_below_the_stall_current() {
        // Standing still with the current up (a stop after a stall: the current falls).
        assert!(run(5.0, |_| (0.0, 0.0), |_| Some(9.0), |_| Some(0.0)).is_none());
        // A spin at full turn rate draws a lot, but not the stall current.
        assert!(run(5.0, |_| (0.0, 1.57), |_| Some(4.6), |_| Some(0.0)).is_none());
        // No sensor frame: no current, no stall.
        assert!(run(5.0, |_| (0.5, 0.0), |_| None, |_| Some(0.0)).is_none());
        // A non-finite current is no current.
        assert!(run(5.0, |_| (0.5, 0.0), |_| Some(f64::NAN), |_| Some(0.0)).is_none());
    }

    #[test]
    fn a_short_spike_is_debounced() {
        // 0.3 s of stall current (a root under a wheel), then running again.
        let spike = |t: f64| Some(if (2.0..2.3).contains(&t) { 9.0 } else { 1.4 });
        assert!(run(5.0, |_| (0.5, 0.0), spike, |_| Some(0.0)).is_none());
    }

    #[test]
    fn disabled_detects_nothing() {
        let t0 = Stamp::now();
        let mut d = StallDetector::new();
        let p = StallParams {
            enabled: false,
            ..params()
        };
        let signs = Signs {
            commanded: (0.5, 0.0),
            current_a: Some(9.0),
            fix: None,
            heading_deg: None,
        };
        for k in 0..60 {
            let now = t0 + Duration::from_millis(100 * k);
            assert!(d.step(&signs, &p, HALF_TRACK, now).is_none());
        }
        assert!(!d.suspecting());
    }
}
