//! [`Estimator`]: the sans-I/O pose estimator. Messages go in with their stamps
//! ([`Estimator::drive`], [`Estimator::sensors`], [`Estimator::fix`]), an estimate comes out
//! for any time ([`Estimator::estimate`]), and time acts through
//! [`Estimator::next_deadline`] / [`Estimator::tick`] (an input growing stale).

use crate::core::{Core, Input, Kind, Outcome};
use crate::ekf::{B0, B1, Ekf, Motion, SV, SW, X, Y, YAW};
use crate::error::PoseError;
use crate::frame::LocalFrame;
use crate::history::{Change, History};
use crate::input::{CompassInput, DriveInput, FixInput};
use crate::params::EstimatorParams;
use scout_types::angle::wrap_deg_360;
use scout_types::journal::PoseInput;
use scout_types::pose::{
    CHI2_2D_95, Ellipse, InputState, InputStates, Learned, PoseCounters, PoseEstimate,
};
use scout_types::{DriveCommand, GpsFix, Sensors, Stamp};
use std::time::Duration;

/// The pose estimator.
#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    /// Set by the first trusted fix, never moved.
    frame: Option<LocalFrame>,
    history: History,
    counters: PoseCounters,
    /// The last time [`Estimator::tick`] ran: deadlines up to it have been acted on.
    ticked: Option<Stamp>,
    /// The magnetic variation of the latest fix that carried one (trusted or not: the
    /// receiver's field model does not depend on the fix's quality), deg east positive.
    variation_deg: Option<f64>,
}

impl Estimator {
    pub fn new(params: EstimatorParams) -> Self {
        Self {
            params,
            frame: None,
            history: History::default(),
            counters: PoseCounters::default(),
            ticked: None,
            variation_deg: None,
        }
    }

    /// Takes new parameters (live config); the state is kept.
    pub fn set_params(&mut self, params: EstimatorParams) {
        self.params = params;
    }

    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// The drive command in force from its stamp on.
    pub fn drive(&mut self, cmd: &DriveCommand) -> Result<Outcome, PoseError> {
        let d = DriveInput::from_command(cmd, &self.params);
        self.drive_input(d)
    }

    /// Wheel speeds (commanded or measured) in force from their stamp on.
    pub fn drive_input(&mut self, d: Result<DriveInput, PoseError>) -> Result<Outcome, PoseError> {
        let d = self.refuse(d)?;
        self.insert(Input::Drive {
            stamp: d.stamp,
            motion: Motion {
                linear: d.linear,
                angular: d.angular,
            },
        })
    }

    /// A sensor frame: its compass reading with its motor current. `Ok(None)` when the frame
    /// has no compass reading (the board reports the compass as failed).
    pub fn sensors(&mut self, s: &Sensors) -> Result<Option<Outcome>, PoseError> {
        let c = CompassInput::from_sensors(s, &self.params, self.variation_deg);
        match self.refuse(c)? {
            Some(c) => self.compass(c).map(Some),
            None => Ok(None),
        }
    }

    /// A compass reading.
    pub fn compass(&mut self, c: CompassInput) -> Result<Outcome, PoseError> {
        self.insert(Input::Compass {
            stamp: c.stamp,
            bearing: c.bearing,
            amps: c.motor_amps,
        })
    }

    /// A judged fix: only a trusted one with a measured position enters. The first anchors the
    /// local frame.
    pub fn fix(&mut self, fix: &GpsFix) -> Result<Outcome, PoseError> {
        self.note_variation(fix);
        let f = FixInput::from_fix(fix, &self.params);
        let f = self.refuse(f)?;
        let frame = *self.frame.get_or_insert(LocalFrame { origin: f.position });
        let (east, north) = frame.to_local(f.position);
        self.insert(Input::Gps {
            stamp: f.stamp,
            east,
            north,
            var: f.var,
            speed: f.speed,
        })
    }

    /// Keeps the receiver's magnetic variation for the compass readings that follow.
    fn note_variation(&mut self, fix: &GpsFix) {
        if let Some(v) = fix.magnetic_variation_deg.filter(|v| v.is_finite()) {
            self.variation_deg = Some(v);
        }
    }

    /// The declination applied to the compass now, deg east positive
    /// (`gps.declination_source` with the receiver's latest variation).
    pub fn declination_deg(&self) -> f64 {
        self.params.declination(self.variation_deg)
    }

    fn refuse<T>(&mut self, r: Result<T, PoseError>) -> Result<T, PoseError> {
        if r.is_err() {
            self.counters.refused += 1;
        }
        r
    }

    fn insert(&mut self, input: Input) -> Result<Outcome, PoseError> {
        let kind = input.kind();
        let changes = self.history.insert(input, &self.params).map_err(|e| {
            self.counters.too_late += 1;
            PoseError::TooLate {
                input: kind_name(kind),
                late_by: e.late_by,
                history: self.params.history(),
            }
        })?;
        for c in &changes {
            self.count(c);
        }
        Ok(changes.first().map_or(Outcome::Used, |c| c.after))
    }

    /// Keeps the counters in step with what became of each input, also when a late input
    /// changed the outcome of those after it.
    fn count(&mut self, c: &Change) {
        let counters = &mut self.counters;
        let mut bump = |o: Outcome, by: i64| {
            let field = match (c.kind, o) {
                (Kind::Compass, Outcome::Used | Outcome::Reset) => Some(&mut counters.compass_used),
                (Kind::Compass, Outcome::Gated) => Some(&mut counters.compass_gated),
                (Kind::Gps, Outcome::Used | Outcome::Reset) => Some(&mut counters.gps_used),
                (Kind::Gps, Outcome::Gated) => Some(&mut counters.gps_gated),
                _ => None,
            };
            if let Some(f) = field {
                *f = f.saturating_add_signed(by);
            }
            if o == Outcome::Reset {
                counters.resets = counters.resets.saturating_add_signed(by);
            }
        };
        if let Some(before) = c.before {
            bump(before, -1);
        }
        bump(c.after, 1);
    }

    /// Counts since the start.
    pub fn counters(&self) -> PoseCounters {
        self.counters
    }

    /// The filter after the newest input (its whole state and covariance), once started.
    pub fn filter(&self) -> Option<&Ekf> {
        self.history.current().ekf.as_ref()
    }

    /// Whether the filter has started (a fix and a compass reading have come).
    pub fn started(&self) -> bool {
        self.history.current().ekf.is_some()
    }

    /// The estimate at `now`: the state after the newest input, moved on to `now` under the
    /// drive in force (never back: an earlier `now` gives the newest state). `None` until the
    /// filter has started.
    pub fn estimate(&self, now: Stamp) -> Option<PoseEstimate> {
        let core = self.history.current();
        let frame = self.frame?;
        let mut ekf = core.ekf?;
        let t = core.t?;
        let stamp = now.max(t);
        ekf.predict(
            core.motion,
            stamp.saturating_duration_since(t).as_secs_f64(),
            &self.params.process_noise(),
        );
        let (x, p) = (ekf.x, ekf.p);
        let yaw = x[YAW];
        let speed = x[SV] * core.motion.linear;
        let position_cov_m2 = [[p[(X, X)], p[(X, Y)]], [p[(Y, X)], p[(Y, Y)]]];
        Some(PoseEstimate {
            stamp,
            origin: frame.origin,
            position: frame.to_geo(x[X], x[Y]),
            east_north_m: [x[X], x[Y]],
            yaw_rad: yaw,
            heading_deg: wrap_deg_360(90.0 - yaw.to_degrees()),
            velocity_mps: [speed * yaw.cos(), speed * yaw.sin()],
            yaw_rate_rps: x[SW] * core.motion.angular,
            position_cov_m2,
            heading_var_rad2: p[(YAW, YAW)],
            ellipse: Ellipse::from_covariance(position_cov_m2, CHI2_2D_95),
            learned: Learned {
                speed_slip: x[SV],
                turn_slip: x[SW],
                compass_offset_deg: x[B0].to_degrees(),
                compass_per_amp_deg: x[B1].to_degrees(),
            },
            inputs: self.input_states(core, stamp),
            counters: self.counters,
        })
    }

    fn input_states(&self, core: &Core, now: Stamp) -> InputStates {
        let state = |kind: Kind| match core.last[kind as usize] {
            None => InputState::None,
            Some((stamp, _)) if now.saturating_duration_since(stamp) > self.stale_after(kind) => {
                InputState::Stale
            }
            Some((_, Outcome::Gated)) => InputState::Gated,
            Some(_) => InputState::Used,
        };
        InputStates {
            drive: state(Kind::Drive),
            compass: state(Kind::Compass),
            gps: state(Kind::Gps),
        }
    }

    fn stale_after(&self, kind: Kind) -> Duration {
        match kind {
            Kind::Drive => self.params.drive_stale,
            Kind::Compass => self.params.compass_stale(),
            Kind::Gps => self.params.gps_stale(),
        }
    }

    /// The next time an input turns stale (after the last [`Estimator::tick`]).
    pub fn next_deadline(&self) -> Option<Stamp> {
        let core = self.history.current();
        [Kind::Drive, Kind::Compass, Kind::Gps]
            .into_iter()
            .filter_map(|k| {
                let (stamp, _) = core.last[k as usize]?;
                // Stale is "older than the limit", so the state flips just after it.
                Some(stamp + self.stale_after(k) + Duration::from_millis(1))
            })
            .filter(|d| self.ticked.is_none_or(|t| *d > t))
            .min()
    }

    /// Acts on the deadlines up to `now`; true when an input turned stale since the last tick
    /// (the estimate's input states changed and are worth publishing).
    pub fn tick(&mut self, now: Stamp) -> bool {
        let due = self.next_deadline().is_some_and(|d| d <= now);
        self.ticked = Some(self.ticked.map_or(now, |t| t.max(now)));
        due
    }

    /// One event of the pose actor, as the actor and `scout replay` both run it: `input`
    /// taken at `now`, then the estimate at `now`. An untrusted fix is the acceptance stage's
    /// to count and does not enter; a refused input is counted in the estimate's counters and
    /// returned beside it.
    pub fn take(
        &mut self,
        input: &PoseInput,
        now: Stamp,
    ) -> (Option<PoseEstimate>, Option<PoseError>) {
        let refused = match input {
            PoseInput::Drive(cmd) => self.drive(cmd).err(),
            PoseInput::Sensors(s) => self.sensors(s).err(),
            PoseInput::Fix(f) if f.trusted => self.fix(f).err(),
            PoseInput::Fix(f) => {
                self.note_variation(f);
                None
            }
            PoseInput::Tick => {
                self.tick(now);
                None
            }
        };
        (self.estimate(now), refused)
    }

    /// How many inputs the late-input history holds.
    pub fn history_len(&self) -> usize {
        self.history.len()
    }
}

fn kind_name(kind: Kind) -> &'static str {
    match kind {
        Kind::Drive => "drive",
        Kind::Compass => "compass",
        Kind::Gps => "gps",
    }
}
