//! The extended Kalman filter: the state, the process model over the wheel speeds, the compass
//! and GPS measurement models, and the innovation gate.
//!
//! State (the order of [`State`]'s indices):
//!
//! | index | what | unit |
//! |---|---|---|
//! | `X`, `Y` | position east and north of the frame's origin | m |
//! | `YAW` | heading, counter-clockwise from east | rad |
//! | `SV` | forward slip factor: real speed over the wheels' speed | 1 |
//! | `SW` | turn slip factor: real turn rate over the wheels' turn rate | 1 |
//! | `B0` | compass bias with the motors off, clockwise (reading minus truth) | rad |
//! | `B1` | compass bias per ampere of motor current, clockwise | rad/A |
//! | `BX`, `BY` | the fixes' wandering bias east and north (multipath): a fix measures position plus this | m |
//!
//! Everything here is plain arithmetic on fixed-size `nalgebra` matrices: no allocation, and
//! a copy of the whole filter is a few hundred bytes (the history keeps one per input).

use nalgebra::{SMatrix, SVector};
use scout_types::angle::wrap_pi;
use std::f64::consts::FRAC_PI_2;

/// Number of state variables.
pub const N: usize = 9;
pub const X: usize = 0;
pub const Y: usize = 1;
pub const YAW: usize = 2;
pub const SV: usize = 3;
pub const SW: usize = 4;
pub const B0: usize = 5;
pub const B1: usize = 6;
pub const BX: usize = 7;
pub const BY: usize = 8;

pub type State = SVector<f64, N>;
pub type Cov = SMatrix<f64, N, N>;

/// The longest step the process model integrates in one go, s: the heading turns little
/// within it, so the midpoint rule stays within millimetres of the true arc.
const MAX_STEP_S: f64 = 0.1;

/// Bounds of both slip factors. A factor outside them is a broken drive, not ground; keeping
/// the factor in them stops a run of bad measurements from flipping the model's sign.
pub const SLIP_MIN: f64 = 0.1;
pub const SLIP_MAX: f64 = 2.0;

/// The process noise, as spectral densities (variance per second while the wheels turn).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// Position, each axis, m²/s.
    pub position: f64,
    /// Heading, rad²/s.
    pub yaw: f64,
    /// Each slip factor, 1/s.
    pub slip: f64,
    /// Compass offset, rad²/s.
    pub bias: f64,
    /// Compass bias per ampere, rad²/A²/s.
    pub bias_per_amp: f64,
    /// The fixes' wandering bias: its variance per axis, m², and its correlation time, s.
    /// Unlike the rest it wanders with time, not with driving: multipath changes as the
    /// satellites move, whether the robot stands or not.
    pub gps_bias_var: f64,
    pub gps_bias_tau_s: f64,
}

impl ProcessNoise {
    /// The bias's decay over `dt` and the variance it gains, per axis: the exact discrete
    /// first-order Gauss–Markov step, `b ← φ·b + w`, `var(w) = σ²(1 − φ²)`.
    fn gps_bias_step(&self, dt: f64) -> (f64, f64) {
        let phi = (-dt / self.gps_bias_tau_s.max(1e-3)).exp();
        (phi, self.gps_bias_var * (1.0 - phi * phi))
    }
}

/// The body motion the wheels command: forward speed and turn rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// m/s, forward positive.
    pub linear: f64,
    /// rad/s, counter-clockwise positive.
    pub angular: f64,
}

impl Motion {
    /// Whether the wheels turn at all. A skid-steer rover whose wheels stand still does not
    /// move, so its pose gains no uncertainty while it stands.
    pub fn moving(self) -> bool {
        self.linear != 0.0 || self.angular != 0.0
    }
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    Used,
    /// The innovation gate rejected it; the state is unchanged.
    Gated,
}

/// The filter: state and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ekf {
    pub x: State,
    pub p: Cov,
}

impl Ekf {
    /// Moves the state `dt` seconds on under `motion` (the commanded wheel motion, before slip).
    pub fn predict(&mut self, motion: Motion, dt: f64, q: &ProcessNoise) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        // Standing wheels leave the pose and its covariance as they are (the step's Jacobian
        // is the identity and no noise is added), however long they stand; only the fixes'
        // bias wanders on.
        if !motion.moving() {
            self.gps_bias_step(dt, q);
            return;
        }
        let steps = (dt / MAX_STEP_S).ceil().max(1.0);
        let h = dt / steps;
        for _ in 0..steps as usize {
            self.predict_step(motion, h, q);
        }
    }

    fn predict_step(&mut self, m: Motion, dt: f64, q: &ProcessNoise) {
        let (yaw, sv, sw) = (self.x[YAW], self.x[SV], self.x[SW]);
        let v = sv * m.linear;
        let w = sw * m.angular;
        let mid = yaw + 0.5 * w * dt;
        let (s, c) = mid.sin_cos();
        self.x[X] += v * dt * c;
        self.x[Y] += v * dt * s;
        self.x[YAW] = wrap_pi(yaw + w * dt);

        // Jacobian of the step with respect to the state.
        let mut f = Cov::identity();
        f[(X, YAW)] = -v * dt * s;
        f[(X, SV)] = m.linear * dt * c;
        f[(X, SW)] = -v * dt * s * 0.5 * m.angular * dt;
        f[(Y, YAW)] = v * dt * c;
        f[(Y, SV)] = m.linear * dt * s;
        f[(Y, SW)] = v * dt * c * 0.5 * m.angular * dt;
        f[(YAW, SW)] = m.angular * dt;
        let (phi, gain) = q.gps_bias_step(dt);
        self.x[BX] *= phi;
        self.x[BY] *= phi;
        f[(BX, BX)] = phi;
        f[(BY, BY)] = phi;
        self.p = f * self.p * f.transpose();
        self.p[(X, X)] += q.position * dt;
        self.p[(Y, Y)] += q.position * dt;
        self.p[(YAW, YAW)] += q.yaw * dt;
        self.p[(SV, SV)] += q.slip * dt;
        self.p[(SW, SW)] += q.slip * dt;
        self.p[(B0, B0)] += q.bias * dt;
        self.p[(B1, B1)] += q.bias_per_amp * dt;
        self.p[(BX, BX)] += gain;
        self.p[(BY, BY)] += gain;
        self.symmetrise();
    }

    /// The fixes' bias alone moved on `dt` (the rest of the state stands).
    fn gps_bias_step(&mut self, dt: f64, q: &ProcessNoise) {
        let (phi, gain) = q.gps_bias_step(dt);
        self.x[BX] *= phi;
        self.x[BY] *= phi;
        // F = I but φ at BX, BY: F P Fᵀ scales their rows and columns by φ (their block by φ²).
        for b in [BX, BY] {
            for i in 0..N {
                self.p[(b, i)] *= phi;
                self.p[(i, b)] *= phi;
            }
            self.p[(b, b)] += gain;
        }
    }

    /// A compass reading: `bearing` is the compass's true bearing (clockwise from north, rad,
    /// declination and mount offset applied), `amps` the motor current of the same frame.
    /// Predicted reading: `π/2 − yaw + b0 + b1·amps`.
    pub fn compass(&mut self, bearing: f64, amps: f64, var: f64, gate_chi2: f64) -> Update {
        let predicted = FRAC_PI_2 - self.x[YAW] + self.x[B0] + self.x[B1] * amps;
        let nu = SVector::<f64, 1>::new(wrap_pi(bearing - predicted));
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[(0, YAW)] = -1.0;
        h[(0, B0)] = 1.0;
        h[(0, B1)] = amps;
        let r = SMatrix::<f64, 1, 1>::new(var);
        self.update(&nu, &h, &r, gate_chi2)
    }

    /// A position fix in the local frame with its white noise's variance per axis, m². It
    /// measures the position plus the fixes' bias.
    pub fn gps(&mut self, east: f64, north: f64, var: f64, gate_chi2: f64) -> Update {
        let nu = self.gps_innovation(east, north);
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, X)] = 1.0;
        h[(0, BX)] = 1.0;
        h[(1, Y)] = 1.0;
        h[(1, BY)] = 1.0;
        let r = SMatrix::<f64, 2, 2>::identity() * var;
        self.update(&nu, &h, &r, gate_chi2)
    }

    /// The receiver's speed over ground `sog` (m/s, a Doppler measurement: the fixes'
    /// wandering bias is not in it) against the commanded forward speed `linear`: it measures
    /// `s_v · linear`, and so the forward slip, which a bias drifting along the track would
    /// otherwise pass for.
    pub fn speed(&mut self, sog: f64, linear: f64, var: f64, gate_chi2: f64) -> Update {
        let nu = SVector::<f64, 1>::new(sog - self.x[SV] * linear);
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[(0, SV)] = linear;
        let r = SMatrix::<f64, 1, 1>::new(var);
        self.update(&nu, &h, &r, gate_chi2)
    }

    /// The squared Mahalanobis distance of a fix from the predicted position.
    pub fn gps_distance2(&self, east: f64, north: f64, var: f64) -> f64 {
        let nu = self.gps_innovation(east, north);
        // The covariance of position plus bias: P_xx + P_xb + P_bx + P_bb.
        let pxx = self.p.fixed_view::<2, 2>(X, X).into_owned();
        let pxb = self.p.fixed_view::<2, 2>(X, BX).into_owned();
        let pbb = self.p.fixed_view::<2, 2>(BX, BX).into_owned();
        let s = pxx + pxb + pxb.transpose() + pbb + SMatrix::<f64, 2, 2>::identity() * var;
        s.try_inverse()
            .map_or(f64::INFINITY, |si| (nu.transpose() * si * nu)[(0, 0)])
    }

    fn gps_innovation(&self, east: f64, north: f64) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(
            east - self.x[X] - self.x[BX],
            north - self.x[Y] - self.x[BY],
        )
    }

    /// The gated update, in Joseph form (symmetric and positive semi-definite whatever the
    /// rounding of the gain).
    fn update<const M: usize>(
        &mut self,
        nu: &SVector<f64, M>,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
        gate_chi2: f64,
    ) -> Update {
        let pht = self.p * h.transpose();
        let s = h * pht + r;
        let Some(s_inv) = s.try_inverse() else {
            return Update::Gated;
        };
        let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
        // A NaN distance (a broken covariance) is gated too.
        if d2.is_nan() || d2 > gate_chi2 {
            return Update::Gated;
        }
        let k = pht * s_inv;
        self.x += k * nu;
        self.x[YAW] = wrap_pi(self.x[YAW]);
        self.x[SV] = self.x[SV].clamp(SLIP_MIN, SLIP_MAX);
        self.x[SW] = self.x[SW].clamp(SLIP_MIN, SLIP_MAX);
        let i_kh = Cov::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        self.symmetrise();
        Update::Used
    }

    /// Takes a fix as the truth: the bias starts again at its prior (0 with variance
    /// `bias_var`), and the position becomes the fix minus it: the fix's value, with the
    /// variance of its noise and of the bias, and correlated (−1) with the bias alone.
    pub fn reset_position(&mut self, east: f64, north: f64, var: f64, bias_var: f64) {
        self.x[X] = east;
        self.x[Y] = north;
        self.x[BX] = 0.0;
        self.x[BY] = 0.0;
        for i in 0..N {
            for j in [X, Y, BX, BY] {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        for (pos, bias) in [(X, BX), (Y, BY)] {
            self.p[(pos, pos)] = var + bias_var;
            self.p[(bias, bias)] = bias_var;
            self.p[(pos, bias)] = -bias_var;
            self.p[(bias, pos)] = -bias_var;
        }
    }

    /// Takes a compass reading as the truth about the heading, with the bias as it stands:
    /// `yaw = π/2 − bearing + b0 + b1·amps + noise`, so the heading's covariance with every
    /// other variable is that of `b0 + b1·amps`, and its variance adds the reading's.
    pub fn reset_heading(&mut self, bearing: f64, amps: f64, var: f64) {
        self.x[YAW] = wrap_pi(FRAC_PI_2 - bearing + self.x[B0] + self.x[B1] * amps);
        let row: [f64; N] = std::array::from_fn(|j| self.p[(B0, j)] + amps * self.p[(B1, j)]);
        let var_yaw = row[B0] + amps * row[B1] + var;
        for (j, &v) in row.iter().enumerate() {
            self.p[(YAW, j)] = v;
            self.p[(j, YAW)] = v;
        }
        self.p[(YAW, YAW)] = var_yaw;
    }

    fn symmetrise(&mut self) {
        self.p = 0.5 * (self.p + self.p.transpose());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> Ekf {
        let mut x = State::zeros();
        x[SV] = 1.0;
        x[SW] = 1.0;
        Ekf {
            x,
            p: Cov::from_diagonal(&State::from_column_slice(&[
                0.01, 0.01, 0.001, 0.01, 0.01, 0.01, 0.001, 0.25, 0.25,
            ])),
        }
    }

    const Q: ProcessNoise = ProcessNoise {
        position: 0.0,
        yaw: 0.0,
        slip: 0.0,
        bias: 0.0,
        bias_per_amp: 0.0,
        gps_bias_var: 0.0,
        gps_bias_tau_s: 60.0,
    };

    #[test]
    fn a_quarter_circle_ends_where_the_arc_does() {
        // 1 m/s at π/2 rad/s for 1 s: a quarter circle of radius 2/π.
        let mut f = filter();
        f.predict(
            Motion {
                linear: 1.0,
                angular: FRAC_PI_2,
            },
            1.0,
            &Q,
        );
        let r = 2.0 / std::f64::consts::PI;
        assert!((f.x[X] - r).abs() < 2e-3, "{}", f.x[X]);
        assert!((f.x[Y] - r).abs() < 2e-3, "{}", f.x[Y]);
        assert!((f.x[YAW] - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn reset_heading_keeps_the_covariance_positive_definite() {
        let mut f = filter();
        f.p[(B0, B1)] = 0.0005;
        f.p[(B1, B0)] = 0.0005;
        f.reset_heading(0.3, 2.0, 0.001);
        assert!(f.p.cholesky().is_some());
        assert!((f.x[YAW] - (FRAC_PI_2 - 0.3)).abs() < 1e-12);
    }
}
