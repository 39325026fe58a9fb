//! One step of the estimator as a pure function of its state and one input: the filter in
//! time order, with its start (the first fix and compass reading), the drive in force and the
//! gate's runs. [`crate::history`] replays these steps when an input comes late, so everything
//! that an input changes lives here, and nothing else does.

use crate::ekf::{B0, B1, Cov, Ekf, Motion, SV, SW, State, Update};
use crate::params::EstimatorParams;
use scout_types::Stamp;

/// An input in the local frame, ready to apply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    Drive {
        stamp: Stamp,
        motion: Motion,
    },
    Compass {
        stamp: Stamp,
        /// rad clockwise from true north.
        bearing: f64,
        amps: f64,
    },
    Gps {
        stamp: Stamp,
        east: f64,
        north: f64,
        /// m² per axis.
        var: f64,
        /// The receiver's speed over ground, m/s.
        speed: Option<f64>,
    },
}

/// The kinds of input, in the order inputs of the same stamp are applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    Drive = 0,
    Compass = 1,
    Gps = 2,
}

impl Input {
    pub fn stamp(&self) -> Stamp {
        match *self {
            Self::Drive { stamp, .. } | Self::Compass { stamp, .. } | Self::Gps { stamp, .. } => {
                stamp
            }
        }
    }

    pub fn kind(&self) -> Kind {
        match self {
            Self::Drive { .. } => Kind::Drive,
            Self::Compass { .. } => Kind::Compass,
            Self::Gps { .. } => Kind::Gps,
        }
    }
}

/// What became of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// In the estimate.
    Used,
    /// Left out by the innovation gate.
    Gated,
    /// Taken as the truth after a long run of gated inputs.
    Reset,
    /// Kept until the filter can start (it needs a fix and a compass reading).
    Waiting,
}

/// The gate of a speed over ground: χ² with 1 degree of freedom, 99.9 % of good ones pass.
const SPEED_GATE_CHI2: f64 = 10.8;

/// The estimator's state between two inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Core {
    /// The time of the newest input applied.
    pub t: Option<Stamp>,
    /// The filter, once started.
    pub ekf: Option<Ekf>,
    /// The wheel motion in force.
    pub motion: Motion,
    /// Before the start: the latest compass reading (bearing, amps) and fix (east, north, var).
    compass: Option<(f64, f64)>,
    fix: Option<(f64, f64, f64)>,
    /// The latest input of each kind and what became of it.
    pub last: [Option<(Stamp, Outcome)>; 3],
    /// Since when every compass reading (index 0) and every fix (1) was gated.
    gated_since: [Option<Stamp>; 2],
}

impl Core {
    /// Applies one input at its stamp (which is never before `self.t` in a replay).
    pub fn apply(&mut self, input: &Input, params: &EstimatorParams) -> Outcome {
        let stamp = input.stamp();
        if let (Some(ekf), Some(t)) = (self.ekf.as_mut(), self.t) {
            let dt = stamp.saturating_duration_since(t).as_secs_f64();
            ekf.predict(self.motion, dt, &params.process_noise());
        }
        self.t = Some(self.t.map_or(stamp, |t| t.max(stamp)));
        let outcome = match *input {
            Input::Drive { motion, .. } => {
                self.motion = motion;
                Outcome::Used
            }
            Input::Compass { bearing, amps, .. } => match self.ekf.as_mut() {
                Some(ekf) => {
                    let var = params.compass_var();
                    let update = ekf.compass(bearing, amps, var, params.pose.compass_gate_chi2);
                    let reset = run_of_gated(&mut self.gated_since[0], update, stamp, params);
                    if reset {
                        ekf.reset_heading(bearing, amps, var);
                    }
                    outcome(update, reset)
                }
                None => {
                    self.compass = Some((bearing, amps));
                    self.start(params)
                }
            },
            Input::Gps {
                east,
                north,
                var,
                speed,
                ..
            } => match self.ekf.as_mut() {
                Some(ekf) => {
                    if let (Some(sog), Some(var)) = (speed, params.speed_var(self.motion)) {
                        // Its own gate: a speed left out (a wheel spinning free, a receiver
                        // holding a stale speed) leaves the position update alone.
                        ekf.speed(sog, self.motion.linear, var, SPEED_GATE_CHI2);
                    }
                    let update = ekf.gps(east, north, var, params.pose.gps_gate_chi2);
                    let reset = run_of_gated(&mut self.gated_since[1], update, stamp, params);
                    if reset {
                        ekf.reset_position(east, north, var, params.gps_bias_var());
                    }
                    outcome(update, reset)
                }
                None => {
                    self.fix = Some((east, north, var));
                    self.start(params)
                }
            },
        };
        self.last[input.kind() as usize] = Some((stamp, outcome));
        outcome
    }

    /// Starts the filter once a fix and a compass reading are in: the position from the fix
    /// (its bias at the prior, 0), the heading from the compass with the bias at its prior (0), the slip factors at 1.
    fn start(&mut self, params: &EstimatorParams) -> Outcome {
        let (Some((bearing, amps)), Some((east, north, var))) = (self.compass, self.fix) else {
            return Outcome::Waiting;
        };
        let p = &params.pose;
        let mut x = State::zeros();
        x[SV] = 1.0;
        x[SW] = 1.0;
        let mut diag = State::zeros();
        diag[SV] = p.slip_initial_sd * p.slip_initial_sd;
        diag[SW] = p.slip_initial_sd * p.slip_initial_sd;
        diag[B0] = p.bias_initial_deg.to_radians().powi(2);
        diag[B1] = p.bias_per_amp_initial_deg.to_radians().powi(2);
        let mut ekf = Ekf {
            x,
            p: Cov::from_diagonal(&diag),
        };
        ekf.reset_position(east, north, var, params.gps_bias_var());
        ekf.reset_heading(bearing, amps, params.compass_var());
        self.ekf = Some(ekf);
        Outcome::Used
    }
}

/// Keeps the run of gated inputs; true when it has lasted `pose.gate_reset_s`, and the input
/// is to be taken as the truth.
fn run_of_gated(
    since: &mut Option<Stamp>,
    update: Update,
    stamp: Stamp,
    params: &EstimatorParams,
) -> bool {
    match update {
        Update::Used => {
            *since = None;
            false
        }
        Update::Gated => {
            let start = *since.get_or_insert(stamp);
            if stamp.saturating_duration_since(start) >= params.gate_reset() {
                *since = None;
                true
            } else {
                false
            }
        }
    }
}

fn outcome(update: Update, reset: bool) -> Outcome {
    match (update, reset) {
        (_, true) => Outcome::Reset,
        (Update::Used, false) => Outcome::Used,
        (Update::Gated, false) => Outcome::Gated,
    }
}
