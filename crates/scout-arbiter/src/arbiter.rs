//! The sans-I/O arbiter: one step runs the layers in their subsumption order. No channels,
//! no clocks: [`Arbiter::step`] takes the latest value of every input and the time.

use crate::desire::{Desire, GoalView, Turns};
use crate::escape::{EscapeLayer, EscapeState, Surroundings};
use crate::geometry::{Footprint, Point, Pose, Sweep, SweepResult};
use crate::goal::{self, Aim, GoalTracker};
use crate::guard::Guard;
use crate::handover::{Handover, HandoverLayer, gamma_side, street_speed};
pub use crate::inputs::ArbiterInputs;
use crate::memory::Odometry;
use crate::params::Params;
use crate::perception::Perception;
use crate::pursuit::{self, Pursuit};
use crate::safety::{Ground, SafetyLayer, Situation};
use crate::shaping::{Shaped, Shaper, mix};
use crate::stale::stale_reason;
use crate::stall::{self, StallLayer};
use scout_types::config::{Config, NavMode, PlannerGoal};

/// With line tracking and `mission.planner_goal = "lookahead"`, the local planner's goal lies
/// at least this far along the direction steered at, m.
const PLANNER_LEAD_M: f64 = 6.0;

use scout_types::plan::OdomPose;
use scout_types::{
    Avoidance, Behaviour, DeadReckoning, DecisionTrace, DriveCommand, MetersPerSecond, Provenance,
    RadiansPerSecond, Stamp,
};

/// The arbiter core. One per robot; call [`Arbiter::step`] on every new avoidance output and
/// whenever an input changes or the latest scan turns stale.
#[derive(Debug, Clone)]
pub struct Arbiter {
    config: Config,
    params: Params,
    odom: Odometry,
    perception: Perception,
    guard: Guard,
    safety: SafetyLayer,
    escape: EscapeLayer,
    handover: HandoverLayer,
    pursuit: Pursuit,
    stall: StallLayer,
    /// The stall marks' points of this step, kept so that no step allocates for them.
    stall_points: Vec<crate::geometry::Point>,
    goal: GoalTracker,
    turns: Turns,
    shaper: Shaper,
    last_step: Option<Stamp>,
    last_avoidance: Option<Stamp>,
    /// The goal of the last decision in the odometry frame, for [`Arbiter::dead_reckoning`].
    last_goal: Option<[f64; 2]>,
    /// With line tracking, the leg's line of the last decision in the odometry frame.
    last_line: Option<[[f64; 2]; 2]>,
}

impl Arbiter {
    pub fn new(config: &Config) -> Self {
        let params = Params::new(config);
        Self {
            config: config.clone(),
            guard: Guard::new(Footprint::from_config(&config.robot), &params),
            params,
            odom: Odometry::new(),
            perception: Perception::default(),
            safety: SafetyLayer::default(),
            escape: EscapeLayer::default(),
            handover: HandoverLayer::default(),
            pursuit: Pursuit::default(),
            stall: StallLayer::default(),
            stall_points: Vec::new(),
            goal: GoalTracker::default(),
            turns: Turns::default(),
            shaper: Shaper::new(),
            last_step: None,
            last_avoidance: None,
            last_goal: None,
            last_line: None,
        }
    }

    /// Takes a new configuration (live changes from the GUI). Switching `nav.mode` forgets
    /// the state of the layers beyond the seed's.
    pub fn set_config(&mut self, config: &Config) {
        if config.nav.mode != self.config.nav.mode {
            self.escape.reset();
            self.turns.committed = None;
            self.turns.refused = None;
            self.safety.end_backoff();
            self.handover.reset();
            self.stall.interrupt();
        }
        self.config = config.clone();
        self.params = Params::new(config);
        self.guard
            .set_params(Footprint::from_config(&config.robot), &self.params);
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The footprint the safety layer checks.
    pub fn footprint(&self) -> Footprint {
        self.guard.footprint()
    }

    /// The dead-reckoned pose in the odometry frame.
    pub fn pose(&self) -> Pose {
        self.odom.pose()
    }

    /// The pose now and at the stamp of the scan in `inputs`, and the goal the last step saw,
    /// for the planner.
    pub fn dead_reckoning(&self, inputs: &ArbiterInputs, now: Stamp) -> DeadReckoning {
        let odom = |p: Pose| OdomPose {
            x: p.x,
            y: p.y,
            theta: p.theta,
        };
        DeadReckoning {
            stamp: now,
            pose: odom(self.odom.pose()),
            at_scan: inputs
                .scan
                .as_ref()
                .map(|s| (s.stamp, odom(self.odom.pose_at(s.stamp)))),
            goal: self.last_goal,
            stall: self.stall.mark(),
            line: self.last_line,
        }
    }

    /// The stall detector's telemetry: stalls counted, the last one, a mission they ended.
    pub fn stall_status(&self) -> &scout_types::StallStatus {
        self.stall.status()
    }

    /// The obstacle points (robot frame) the last step decided on: scan, ultrasonic and the
    /// remembered points in the blind sector. Empty in `nav.mode = "seed"`.
    pub fn obstacles(&self) -> &[Point] {
        self.perception.obstacles().points
    }

    /// How many points the memory holds.
    pub fn remembered(&self) -> usize {
        self.perception.remembered()
    }

    /// The escape in progress, if any.
    pub fn escape(&self) -> Option<EscapeState> {
        self.escape.escape()
    }

    /// Escapes that failed for the current waypoint.
    pub fn failed_escapes(&self) -> u32 {
        self.escape.failed_escapes()
    }

    /// The current handover state.
    pub fn handover(&self) -> Handover {
        self.handover.state()
    }

    /// The time the safety layer assumes a command stays in force before the next decision
    /// can change it: one scan period plus the configured latency, s.
    pub fn reaction_time_s(&self) -> f64 {
        self.guard.reaction_time_s()
    }

    /// The sweep the safety layer checks for the command `(v, ω)`: reaction time at that
    /// command, then braking to a stop on the same curvature.
    pub fn horizon(&self, v: f64, w: f64) -> Sweep {
        self.guard.horizon(v, w)
    }

    /// Checks `(v, ω)` against `points` (robot frame) as the safety layer does.
    pub fn check_motion(&mut self, points: &[Point], v: f64, w: f64) -> SweepResult {
        self.guard.check_motion(points, v, w)
    }

    /// Decides one drive command. Never panics, whatever the inputs.
    pub fn step(&mut self, inputs: &ArbiterInputs, now: Stamp) -> (DriveCommand, DecisionTrace) {
        self.sense(inputs, now);
        let desire = goal::within_speed_limit(self.decide(inputs, now), &inputs.goal);
        let (shaped, behaviour, reason) = self.actuate(desire, now);
        let (stamp, provenance) = match inputs.avoidance {
            Some(a) if self.last_avoidance != Some(a.stamp) => {
                self.last_avoidance = Some(a.stamp);
                let provenance = Provenance {
                    scan: Some((a.scan_counter, a.stamp)),
                    avoided: Some(a.computed),
                    decided: Some(now),
                };
                (a.stamp, provenance)
            }
            _ => (
                now,
                Provenance {
                    decided: Some(now),
                    ..Provenance::default()
                },
            ),
        };
        let cmd = DriveCommand {
            stamp,
            linear: MetersPerSecond(shaped.linear),
            angular: RadiansPerSecond(shaped.angular),
            left: MetersPerSecond(shaped.left),
            right: MetersPerSecond(shaped.right),
            behaviour,
            provenance,
        };
        let trace = DecisionTrace {
            stamp: now,
            behaviour,
            reason,
        };
        (cmd, trace)
    }

    /// Where the robot is and what is around it: the odometry and the motion estimate
    /// advanced by the command in force since the last step, then this step's obstacles.
    fn sense(&mut self, inputs: &ArbiterInputs, now: Stamp) {
        let dt = self
            .last_step
            .map(|t| now.saturating_duration_since(t).as_secs_f64())
            .unwrap_or(0.0)
            .min(1.0);
        self.last_step = Some(now);
        let (v0, w0) = self.shaper.last();
        let fresh = inputs.fresh_sensors(now, self.params.stale_link_s);
        let compass = if self.params.compass_odometry {
            fresh
                .and_then(|s| s.heading)
                .map(|h| -h.magnetic_deg.to_radians())
        } else {
            None
        };
        self.odom.advance(now, v0, w0, dt, compass);
        self.guard.advance_motion(v0, w0, dt);
        let stall_cx = stall_context(&self.odom, &self.guard, &self.config, inputs, now);
        self.stall.observe(
            (v0, w0),
            (
                fresh.map(|s| s.currents.motors.0),
                fresh.and_then(|s| s.heading).map(|h| h.magnetic_deg),
            ),
            inputs.fix.as_ref(),
            stall_cx,
        );
        if self.params.full() {
            self.perception.perceive(
                inputs.scan.as_deref(),
                fresh.map(|s| &s.ultrasonic),
                &self.odom,
                &self.params,
            );
            self.stall_points.clear();
            self.stall.points(self.odom.pose(), &mut self.stall_points);
            self.perception
                .extend_remembered(self.stall_points.iter().copied());
        } else {
            self.perception.clear_points();
        }
    }

    /// The layers below the footprint safety layer, highest first: emergency stop, safety
    /// stop, then (with a goal) pocket escape over avoidance over goal seeking, or the goal
    /// reached, no-fix and idle stops.
    fn decide(&mut self, inputs: &ArbiterInputs, now: Stamp) -> Desire {
        if inputs.estop.engaged {
            self.escape.pause(now);
            return Desire::stop(Behaviour::EmergencyStop, "emergency stop engaged");
        }
        if let Some(reason) = stale_reason(inputs, &self.params, now) {
            self.escape.pause(now);
            return Desire::stop(Behaviour::SafetyStop, reason);
        }
        let stall_cx = stall_context(&self.odom, &self.guard, &self.config, inputs, now);
        if let Some(d) = self.stall.desire(stall_cx) {
            // The stall response holds the robot: the no-progress clock waits meanwhile.
            self.escape.pause(now);
            return d;
        }
        let Some(av) = inputs.avoidance else {
            return Desire::stop(Behaviour::SafetyStop, "no avoidance output yet");
        };
        self.turns.gamma_hint = gamma_side(&av);
        let aim = self.goal.aim(&inputs.goal, &self.odom, &self.params, now);
        (self.last_goal, self.last_line) = match &aim {
            Aim::Goal(GoalView {
                relative,
                distance: Some(d),
                ..
            }) => {
                let p = self.odom.pose();
                let at = |rel: f64, d: f64| {
                    let heading = p.theta + rel;
                    [p.x + d * heading.cos(), p.y + d * heading.sin()]
                };
                let to_waypoint = self.config.mission.planner_goal == PlannerGoal::Waypoint;
                match &inputs.goal.state {
                    // With `planner_goal = "waypoint"` the planner is sent to the waypoint
                    // itself, not to the point steered at (which may sit just behind an
                    // obstacle on the line), and its search keeps near the leg's line. Both are placed from
                    // the pose at the goal's stamp, where they were measured: placed from
                    // the pose now, the line would shift sideways by the robot's own motion
                    // since the fix (0.4 m at 2 m/s and 5 Hz), and the search's cheapest way
                    // round an obstacle with it.
                    scout_types::GoalState::Seeking {
                        leg:
                            scout_types::Leg {
                                line: Some(line), ..
                            },
                        ..
                    } if to_waypoint
                        && line.to_rad.is_finite()
                        && line.from_rad.is_finite()
                        && line.from_m.is_finite() =>
                    {
                        let then = if self.params.full() {
                            self.odom.pose_at(inputs.goal.stamp)
                        } else {
                            p
                        };
                        let at_then = |rel: f64, d: f64| {
                            let heading = then.theta + rel;
                            [then.x + d * heading.cos(), then.y + d * heading.sin()]
                        };
                        let goal = at_then(line.to_rad, *d);
                        (
                            Some(goal),
                            Some([at_then(line.from_rad, line.from_m), goal]),
                        )
                    }
                    // Else toward the point steered at on the line, at least PLANNER_LEAD_M
                    // away (a goal just ahead may sit in an obstacle on the line); without
                    // line tracking toward the waypoint.
                    scout_types::GoalState::Seeking { leg, .. } => {
                        let d = leg
                            .aim_m
                            .filter(|a| a.is_finite())
                            .map_or(*d, |a| a.max(PLANNER_LEAD_M).min(*d));
                        (Some(at(*relative, d)), None)
                    }
                    _ => (Some(at(*relative, *d)), None),
                }
            }
            _ => (None, None),
        };
        match aim {
            Aim::Stop(stop) => {
                self.escape.pause(now);
                stop
            }
            Aim::KeepHeading(view) => {
                self.escape.pause(now);
                let d = self.avoid_or_seek(&av, view, now);
                Desire {
                    behaviour: Behaviour::NoFix,
                    reason: format!("no trusted fix: keeping the last heading; {}", d.reason),
                    ..d
                }
            }
            Aim::Goal(view) => {
                if self.params.mode == NavMode::Planner
                    && let Some(carrot) =
                        pursuit::carrot(inputs.plan.as_deref(), self.odom.pose(), &self.params, now)
                    && self.pursuit.may_follow(self.odom.pose(), now)
                {
                    // The plan finds the way: the no-progress clock waits while it does.
                    self.escape.pause(now);
                    return self
                        .pursuit
                        .follow(&av, carrot, view.distance, &self.params);
                }
                let handed_back = self.pursuit.handed_back();
                if !handed_back {
                    self.pursuit.idle();
                }
                let d = self.reactive(&av, view, now);
                if self.params.mode == NavMode::Planner {
                    let why = pursuit::why_no_carrot(
                        inputs.plan.as_deref(),
                        handed_back,
                        &self.params,
                        now,
                    );
                    return Desire {
                        reason: format!("{why}; {}", d.reason),
                        ..d
                    };
                }
                d
            }
        }
    }

    /// The reactive layers toward `view`: pocket escape over avoidance over goal seeking.
    fn reactive(&mut self, av: &Avoidance, view: GoalView, now: Stamp) -> Desire {
        if self.params.full() && self.params.escape {
            let around = Surroundings {
                obstacles: &self.perception.obstacles(),
                footprint: self.guard.footprint(),
                corridor_half_width: self.guard.corridor_half_width(),
                pose: self.odom.pose(),
                street: street_speed(av),
                params: &self.params,
            };
            if let Some(d) = self.escape.step(view, around, &mut self.turns, now) {
                return d;
            }
        } else {
            self.escape.cancel();
        }
        self.avoid_or_seek(av, view, now)
    }

    fn avoid_or_seek(&mut self, av: &Avoidance, goal: GoalView, now: Stamp) -> Desire {
        let obstacles = self.perception.obstacles();
        let through = (self.params.full() && self.params.footprint_check)
            .then_some((&mut self.guard, &obstacles));
        self.handover
            .decide(av, goal, &mut self.turns, through, &self.params, now)
    }

    /// The footprint safety layer over the desire, then shaping (acceleration and turn-rate
    /// limits, wheel mixing); what shaping sends is checked once more.
    fn actuate(&mut self, desire: Desire, now: Stamp) -> (Shaped, Behaviour, String) {
        self.guard.begin_decision(self.shaper.last());
        if desire.is_stop() {
            if !matches!(desire.behaviour, Behaviour::BoxedIn) {
                self.safety.end_backoff();
            }
            return (self.shaper.stop(now), desire.behaviour, desire.reason);
        }
        let guard_on = self.params.full() && self.params.footprint_check;
        let (odom, perception, params) = (&self.odom, &self.perception, &self.params);
        let rear_seen = || perception.rear_seen_recently(odom, now, params.memory_s);
        let at = Situation {
            odom,
            rear_seen: &rear_seen,
            speed: params.backoff_speed,
            max_m: params.backoff_max_m,
            now,
        };
        self.safety.account(at);
        let obstacles = perception.obstacles();
        let mut desire = desire;
        let mut urgent = false;
        if guard_on {
            let mut ground = Ground {
                guard: &mut self.guard,
                obstacles: &obstacles,
                turns: &mut self.turns,
                at,
                turn_rate: params.turn_rate,
            };
            let (guarded, changed) = self.safety.apply(desire, &mut ground);
            desire = guarded;
            urgent = changed;
            if desire.is_stop() {
                return (self.shaper.stop(now), desire.behaviour, desire.reason);
            }
        } else {
            self.safety.end_backoff();
        }
        let robot = &self.config.robot;
        let shaped = self.shaper.shape(desire.v, desire.w, now, urgent, robot);
        if !guard_on {
            return (shaped, desire.behaviour, desire.reason);
        }
        // What is actually sent is checked again: rate limits change the arc.
        if let Some((v, w)) = self
            .guard
            .limit_motion(&obstacles, shaped.linear, shaped.angular)
        {
            if v == shaped.linear && w == shaped.angular {
                return (shaped, desire.behaviour, desire.reason);
            }
            let out = mix(v, w, robot);
            self.shaper.set_last(out.linear, out.angular);
            let mut reason = desire.reason;
            reason.push_str("; shaped command limited by the footprint check");
            return (out, Behaviour::Safety, reason);
        }
        let mut reason = desire.reason;
        reason.push_str("; shaped command would touch an obstacle: stopped");
        (self.shaper.stop(now), Behaviour::Safety, reason)
    }
}

/// What the stall layer needs of the rest of the arbiter in one step (the parts apart, so
/// that the layer itself can be borrowed mutably beside them).
fn stall_context<'a>(
    odom: &'a Odometry,
    guard: &Guard,
    config: &'a Config,
    inputs: &'a ArbiterInputs,
    now: Stamp,
) -> stall::Context<'a> {
    stall::Context {
        odom,
        footprint: guard.footprint(),
        half_track: config.robot.track_m / 2.0,
        params: &config.stall,
        goal: &inputs.goal.state,
        now,
    }
}
