//! The stall layer: what the robot does when the laser cannot see what holds it (a low stump,
//! a kerb, deep mud).
//!
//! Each decision feeds the [`StallDetector`](detect::StallDetector) the command in force, the
//! motor current and the latest GPS fix. On a stall the layer takes over: it stops for
//! `stall.settle_s` (the speed controllers unwind), backs `stall.backoff_m` along the robot's
//! own trail (ground it stood on moments ago), and marks the spot as an obstacle: a disc of
//! `stall.mark_radius_m` just beyond the footprint's edge in the direction it was driving. The
//! mark is kept here for `stall.mark_keep_s` as obstacle points in the odometry frame (the
//! arbiter adds them to what the safety layer, the escape and avoidance see) and handed to
//! the planner in [`DeadReckoning`](scout_types::DeadReckoning)`::stall`, which marks it in
//! its map, so the robot routes around it. `stall.max_stalls` stalls within `stall.window_s`
//! end the mission: the layer stops the robot and says why until the goal is cleared.

pub mod detect;

use crate::desire::{Desire, clamp_abs};
use crate::geometry::{Footprint, Point, Pose};
use crate::memory::Odometry;
use detect::{Detection, Signs, StallDetector};
use scout_types::config::StallParams;
use scout_types::{Behaviour, GoalState, GpsFix, StallEvent, StallMark, StallStatus, Stamp};
use std::collections::VecDeque;

/// Marks kept at once (the oldest goes first).
const MARKS_MAX: usize = 32;
/// Points on a mark's rim given to the obstacle checks (and its centre).
const RIM_POINTS: usize = 12;
/// A back-off that has not covered its distance after this many times the time it needs
/// ends anyway (the safety layer refused it, or the robot is held behind too), s.
const BACKOFF_SLACK: f64 = 3.0;
/// Backing along the trail aims at a pose of it between these distances, m, at most this far
/// from the current heading, rad (as the safety layer's back-off does).
const TRAIL_NEAR_M: f64 = 0.15;
const TRAIL_FAR_M: f64 = 0.5;
const TRAIL_MAX_TURN_RAD: f64 = 0.6;

/// What the layer is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Driving; the detector watches.
    Watching,
    /// Stalled: standing still until `until`.
    Settling { until: Stamp, reverse: bool },
    /// Backing away from the spot (forward, when the stall was backing).
    Backing {
        from_travelled: f64,
        deadline: Stamp,
        reverse: bool,
    },
    /// Too many stalls: the mission is over.
    Ended,
}

/// One marked spot, odometry frame.
#[derive(Debug, Clone, Copy)]
struct Mark {
    at: Stamp,
    centre: Point,
    radius: f64,
}

/// What the layer needs of the rest of the robot in one step.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub odom: &'a Odometry,
    pub footprint: Footprint,
    /// Half the distance between the wheels, m.
    pub half_track: f64,
    pub params: &'a StallParams,
    pub goal: &'a GoalState,
    pub now: Stamp,
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct StallLayer {
    detector: StallDetector,
    phase: Phase,
    marks: VecDeque<Mark>,
    /// When the stalls within the window were declared.
    recent: VecDeque<Stamp>,
    status: StallStatus,
    mark: Option<StallMark>,
    started: Option<Stamp>,
}

impl Default for StallLayer {
    fn default() -> Self {
        Self {
            detector: StallDetector::new(),
            phase: Phase::Watching,
            marks: VecDeque::new(),
            recent: VecDeque::new(),
            status: StallStatus::default(),
            mark: None,
            started: None,
        }
    }
}

impl StallLayer {
    /// The telemetry: stalls counted, the last one, a mission ended by them.
    pub fn status(&self) -> &StallStatus {
        &self.status
    }

    /// The latest mark, for the planner.
    pub fn mark(&self) -> Option<StallMark> {
        self.mark
    }

    /// Runs the detector on this step's signs (while driving); on a stall, opens the
    /// response. Call once per decision, before [`StallLayer::desire`].
    pub fn observe(
        &mut self,
        commanded: (f64, f64),
        (current_a, heading_deg): (Option<f64>, Option<f64>),
        fix: Option<&GpsFix>,
        cx: Context,
    ) {
        let now = cx.now;
        self.started.get_or_insert(now);
        let keep = std::time::Duration::from_secs_f64(cx.params.mark_keep_s.clamp(0.0, 1e7));
        while self
            .marks
            .front()
            .is_some_and(|m| now.saturating_duration_since(m.at) > keep)
        {
            self.marks.pop_front();
        }
        if self.phase == Phase::Ended && matches!(cx.goal, GoalState::Idle) {
            // The mission was cleared: a new one may start.
            self.phase = Phase::Watching;
            self.recent.clear();
            self.status.mission_ended = None;
        }
        if self.phase != Phase::Watching {
            self.detector.reset();
            return;
        }
        let signs = Signs {
            commanded,
            current_a,
            fix,
            heading_deg,
        };
        if let Some(hit) = self.detector.step(&signs, cx.params, cx.half_track, now) {
            self.declare(hit, current_a, fix.and_then(|f| f.position), cx);
        }
    }

    fn declare(
        &mut self,
        hit: Detection,
        current_a: Option<f64>,
        position: Option<scout_types::GeoPoint>,
        cx: Context,
    ) {
        let now = cx.now;
        let p = cx.params;
        let robot = cx.odom.pose();
        // The obstacle touches the footprint's edge in the direction of travel.
        let fp = cx.footprint;
        let r = p.mark_radius_m.max(0.01);
        let edge = if hit.reverse {
            fp.center_x - fp.half_length - r
        } else {
            fp.center_x + fp.half_length + r
        };
        let centre = robot.apply(Point::new(edge, 0.0));
        if self.marks.len() >= MARKS_MAX {
            self.marks.pop_front();
        }
        self.marks.push_back(Mark {
            at: now,
            centre,
            radius: r,
        });
        self.status.count += 1;
        self.mark = Some(StallMark {
            seq: self.status.count,
            x: centre.x,
            y: centre.y,
            radius_m: r,
        });
        let t_s = self
            .started
            .map_or(0.0, |s| now.saturating_duration_since(s).as_secs_f64());
        self.status.last = Some(StallEvent {
            stamp: now,
            t_s,
            odom: [robot.x, robot.y],
            position,
            current_a: current_a.unwrap_or(hit.current_a),
            held_s: hit.held_s,
        });
        let window = std::time::Duration::from_secs_f64(p.window_s.clamp(0.0, 1e7));
        self.recent.push_back(now);
        while self
            .recent
            .front()
            .is_some_and(|t| now.saturating_duration_since(*t) > window)
        {
            self.recent.pop_front();
        }
        if self.recent.len() >= p.max_stalls.max(1) as usize {
            let place = match position {
                Some(e) => format!("{:.6}, {:.6}", e.lat_deg, e.lon_deg),
                None => format!("({:.1}, {:.1}) m from the start", robot.x, robot.y),
            };
            self.status.mission_ended = Some(format!(
                "mission ended: {} stalls within {:.0} s, the last at {place} after {t_s:.1} s; \
                 clear the goal to go on",
                self.recent.len(),
                p.window_s
            ));
            self.phase = Phase::Ended;
            return;
        }
        let settle = std::time::Duration::from_secs_f64(p.settle_s.clamp(0.0, 60.0));
        self.phase = Phase::Settling {
            until: now + settle,
            reverse: hit.reverse,
        };
    }

    /// What the layer wants this step, if it has taken over: the stop after a stall, the
    /// back-off, or the stop of a mission ended by stalls.
    pub fn desire(&mut self, cx: Context) -> Option<Desire> {
        let now = cx.now;
        let p = cx.params;
        let n = self.status.count;
        match self.phase {
            Phase::Watching => None,
            Phase::Ended => Some(Desire::stop(
                Behaviour::SafetyStop,
                self.status
                    .mission_ended
                    .clone()
                    .unwrap_or_else(|| "mission ended by stalls".into()),
            )),
            Phase::Settling { until, reverse } => {
                if now < until {
                    return Some(Desire::stop(
                        Behaviour::SafetyStop,
                        format!("stalled (stall {n}): stopped, the spot marked as an obstacle"),
                    ));
                }
                let speed = p.backoff_speed_mps.max(0.0);
                let need_s = if speed > 0.0 {
                    p.backoff_m / speed
                } else {
                    0.0
                };
                self.phase = Phase::Backing {
                    from_travelled: cx.odom.travelled(),
                    deadline: now
                        + std::time::Duration::from_secs_f64(
                            (need_s * BACKOFF_SLACK + 1.0).clamp(0.0, 600.0),
                        ),
                    reverse,
                };
                self.desire(cx)
            }
            Phase::Backing {
                from_travelled,
                deadline,
                reverse,
            } => {
                let backed = cx.odom.travelled() - from_travelled;
                let speed = p.backoff_speed_mps.max(0.0);
                if backed >= p.backoff_m || now >= deadline || speed <= 0.0 {
                    self.phase = Phase::Watching;
                    return None;
                }
                // Straight back along the trail, or along the arc to a pose of it.
                let sign = if reverse { 1.0 } else { -1.0 };
                let w = if reverse {
                    0.0
                } else {
                    cx.odom
                        .trail_behind(TRAIL_NEAR_M, TRAIL_FAR_M, TRAIL_MAX_TURN_RAD)
                        .map_or(0.0, |t| {
                            let d2 = (t.x * t.x + t.y * t.y).max(1e-6);
                            clamp_abs(-speed * 2.0 * t.y / d2, 0.8)
                        })
                };
                Some(Desire {
                    v: sign * speed,
                    w,
                    behaviour: Behaviour::BackOff,
                    reason: format!(
                        "stalled (stall {n}): backing along its own trail ({backed:.2} of {:.2} m)",
                        p.backoff_m
                    ),
                })
            }
        }
    }

    /// The marks as obstacle points in the robot frame at `pose` (odometry frame): each
    /// disc's centre and rim. Without the newest while the robot stands at the spot or backs
    /// away from it: that mark touches the footprint until then, and a check of the back-off
    /// against it would refuse every motion. The older ones stay, so the back-off cannot run
    /// into the spot of an earlier stall.
    pub fn points(&self, pose: Pose, out: &mut Vec<Point>) {
        let responding = matches!(self.phase, Phase::Settling { .. } | Phase::Backing { .. });
        let shown = self.marks.len() - usize::from(responding && !self.marks.is_empty());
        let inv = pose.inverse().transform();
        for m in self.marks.iter().take(shown) {
            out.push(inv.apply(m.centre));
            for k in 0..RIM_POINTS {
                let a = k as f64 * std::f64::consts::TAU / RIM_POINTS as f64;
                let p = Point::new(
                    m.centre.x + m.radius * a.cos(),
                    m.centre.y + m.radius * a.sin(),
                );
                out.push(inv.apply(p));
            }
        }
    }

    /// Forgets a response in progress (a mode change); the count, the marks and an ended
    /// mission stay.
    pub fn interrupt(&mut self) {
        self.detector.reset();
        if self.phase != Phase::Ended {
            self.phase = Phase::Watching;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    struct Rig {
        layer: StallLayer,
        odom: Odometry,
        params: StallParams,
        t0: Stamp,
        t: f64,
    }

    impl Rig {
        fn new() -> Self {
            Self {
                layer: StallLayer::default(),
                odom: Odometry::new(),
                params: StallParams::default(),
                t0: Stamp::now(),
                t: 0.0,
            }
        }

        /// One 15 Hz step with the command (v, ω) in force since the last, the motor
        /// current, and the goal; returns what the layer wants.
        fn step(&mut self, v: f64, amps: f64, goal: &GoalState) -> Option<Desire> {
            let dt = 1.0 / 15.0;
            self.t += dt;
            let now = self.t0 + Duration::from_secs_f64(self.t);
            self.odom.advance(now, v, 0.0, dt, None);
            let cx = Context {
                odom: &self.odom,
                footprint: Footprint {
                    center_x: 0.0,
                    half_length: 0.25,
                    half_width: 0.2,
                },
                half_track: 0.19,
                params: &self.params,
                goal,
                now,
            };
            self.layer.observe((v, 0.0), (Some(amps), None), None, cx);
            self.layer.desire(cx)
        }

        /// Drives at 0.5 m/s into a stall; returns the steps until the layer took over.
        fn stall(&mut self, goal: &GoalState) -> usize {
            for k in 0..100 {
                if self.step(0.5, 9.0, goal).is_some() {
                    return k;
                }
            }
            panic!("no stall declared");
        }

        /// Follows what the layer wants (the odometry drives its back-off) until it lets go.
        fn respond(&mut self, goal: &GoalState) -> Vec<Behaviour> {
            let mut seen = Vec::new();
            let mut v = 0.0;
            for _ in 0..200 {
                match self.step(v, 0.5, goal) {
                    Some(d) => {
                        v = d.v;
                        seen.push(d.behaviour);
                    }
                    None => return seen,
                }
            }
            panic!("the layer never let go: {seen:?}");
        }
    }

    fn seeking() -> GoalState {
        GoalState::Seeking {
            waypoint: 0,
            relative: scout_types::Radians(0.0),
            bearing_deg: 0.0,
            distance: scout_types::Meters(10.0),
            leg: scout_types::Leg::default(),
        }
    }

    #[test]
    fn a_stall_stops_backs_off_along_the_trail_and_marks_the_spot() {
        let mut r = Rig::new();
        let goal = seeking();
        for _ in 0..30 {
            assert!(r.step(0.5, 1.4, &goal).is_none(), "driving normally");
        }
        let before = r.odom.pose();
        // The current alone (no fix): debounce and the confirmation wait, within 1.1 s.
        let steps = r.stall(&goal);
        assert!(steps as f64 / 15.0 <= 1.1, "{steps} steps");
        let status = r.layer.status().clone();
        assert_eq!(status.count, 1);
        let last = status.last.expect("the last stall");
        assert!(last.current_a >= 6.0 && last.held_s >= 0.5);
        let mark = r.layer.mark().expect("a mark for the planner");
        assert_eq!(mark.seq, 1);
        // The disc lies just beyond the front edge, ahead of where it stood.
        let at = r.odom.pose();
        assert!(
            (mark.x - (at.x + 0.25 + 0.25)).abs() < 1e-9 && mark.y.abs() < 1e-9,
            "{mark:?}"
        );
        assert!(at.x > before.x);
        // No marks for the guard while it stands and backs away.
        let mut pts = Vec::new();
        r.layer.points(at, &mut pts);
        assert!(pts.is_empty());
        let seen = r.respond(&goal);
        assert_eq!(seen.first(), Some(&Behaviour::SafetyStop), "{seen:?}");
        assert_eq!(seen.last(), Some(&Behaviour::BackOff), "{seen:?}");
        let backed = at.x - r.odom.pose().x;
        assert!((0.4..0.5).contains(&backed), "backed {backed} m");
        // Then the mark is an obstacle ahead: its centre and rim in the robot frame.
        r.layer.points(r.odom.pose(), &mut pts);
        assert_eq!(pts.len(), 1 + RIM_POINTS);
        assert!(pts.iter().all(|p| p.x > 0.25 + backed - 0.01), "{pts:?}");
    }

    #[test]
    fn three_stalls_within_the_window_end_the_mission_until_the_goal_is_cleared() {
        let mut r = Rig::new();
        let goal = seeking();
        for n in 1..=3 {
            r.stall(&goal);
            // While it responds, the guard sees every earlier mark, only not the newest; the
            // third ends the mission instead, and then the guard sees all three.
            let mut pts = Vec::new();
            r.layer.points(r.odom.pose(), &mut pts);
            let shown = if n < 3 { n - 1 } else { 3 };
            assert_eq!(pts.len(), shown * (1 + RIM_POINTS), "stall {n}");
            if n < 3 {
                r.respond(&goal);
            }
        }
        let why = r.layer.status().mission_ended.clone().expect("ended");
        assert!(
            why.starts_with("mission ended: 3 stalls within 120 s"),
            "{why}"
        );
        for _ in 0..30 {
            let d = r.step(0.0, 0.0, &goal).expect("held stopped");
            assert!(d.is_stop() && d.behaviour == Behaviour::SafetyStop);
            assert_eq!(d.reason, why);
        }
        // Cleared: a new mission may start; the count stays.
        assert!(r.step(0.0, 0.0, &GoalState::Idle).is_none());
        assert!(r.layer.status().mission_ended.is_none());
        assert_eq!(r.layer.status().count, 3);
        assert!(r.step(0.5, 1.4, &goal).is_none());
    }

    #[test]
    fn stalls_farther_apart_than_the_window_do_not_end_the_mission() {
        let mut r = Rig::new();
        r.params.window_s = 5.0;
        let goal = seeking();
        for _ in 0..4 {
            r.stall(&goal);
            r.respond(&goal);
            for _ in 0..(6 * 15) {
                r.step(0.5, 1.4, &goal);
            }
        }
        assert_eq!(r.layer.status().count, 4);
        assert!(r.layer.status().mission_ended.is_none());
    }
}
