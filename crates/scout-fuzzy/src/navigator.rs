//! The sans-I/O navigator: one scan in, one [`Avoidance`] out (spec §3–§4).
//!
//! Everything that depends only on the beam angles and the parameters (sin φ, cos φ, μA,
//! the weighting, whether a beam is in the field of view or ahead) is computed once per scan
//! geometry into a table and reused, so a step costs one `atan` per beam in the field of view
//! and does not allocate.

use scout_types::config::{BeamWeighting, FuzzyParams, SpeedParams};
use scout_types::{Avoidance, Meters, MetersPerSecond, Radians, Scan, Turn, angle::wrap_pi};
use std::f64::consts::{FRAC_PI_2, PI};

/// Slack for comparing beam angles with the field-of-view edge: a beam computed as
/// `angle_min + i·step` lands a few ulp off ±fov/2, and must still count (181 beams of a
/// TiM310 at 180°, not 179).
const ANGLE_EPS: f64 = 1e-9;

/// Predicate A, "is in driving direction": μA(φ) = 1 − k_A·φ² (φ in rad), clamped to
/// [0, 1]. For k_A = 0.4 it stays positive up to ±90° (μA(±90°) ≈ 0.013); a wider field of
/// view or a larger k_A would make it negative, which is no membership grade, so such beams
/// count 0 ("not in driving direction at all") instead of pushing γ the wrong way.
#[inline]
pub fn mu_a(k_a: f64, phi: f64) -> f64 {
    (1.0 - k_a * phi * phi).clamp(0.0, 1.0)
}

/// Predicate B, "is free": μB(x) = atan(k_B·(x − d))/π + 0.5, x and d in mm, k_B per mm.
/// In (0, 1); 0.5 at x = d.
#[inline]
pub fn mu_b(k_b: f64, d_mm: f64, x_mm: f64) -> f64 {
    (k_b * (x_mm - d_mm)).atan() / PI + 0.5
}

/// The weight of a beam at φ in the sums (1 for uniform, cos φ for cosine weighting).
#[inline]
pub fn weight(weighting: BeamWeighting, phi: f64) -> f64 {
    match weighting {
        BeamWeighting::Uniform => 1.0,
        BeamWeighting::Cosine => phi.cos().max(0.0),
    }
}

/// One beam's contributions `(X, Y)` = (sin φ·μA(φ)·μB(x)·w, cos φ·μA(φ)·μB(x)·w), with
/// `x_mm` the range (use the maximum range for no echo). Zero outside the field of view.
/// For plots and checks; [`Navigator::step`] uses a precomputed table of the same terms.
pub fn beam_terms(params: &FuzzyParams, phi: f64, x_mm: f64) -> (f64, f64) {
    let phi = wrap_pi(phi);
    if phi.abs() > (params.fov_deg / 2.0).to_radians() + ANGLE_EPS {
        return (0.0, 0.0);
    }
    let m =
        mu_a(params.k_a, phi) * mu_b(params.k_b, params.d_mm, x_mm) * weight(params.weighting, phi);
    (phi.sin() * m, phi.cos() * m)
}

/// The per-beam constants of one scan geometry.
#[derive(Debug, Clone, Copy, Default)]
struct Beam {
    /// sin φ·μA(φ)·w; 0 outside the field of view.
    wx: f64,
    /// cos φ·μA(φ)·w; 0 outside the field of view.
    wy: f64,
    sin: f64,
    cos: f64,
    /// In the field of view with μA > 0: needs μB.
    fuzzy: bool,
    /// cos φ > 0: may lie on the virtual street.
    ahead: bool,
}

/// What the table was built for: angle_min, angle_step (bit patterns) and the beam count.
type Geometry = (u64, u64, usize);

/// The fuzzy navigator with its virtual-street speed control and the turn-direction memory.
///
/// Conventions (spec §2): robot frame, φ = 0 straight ahead, counter-clockwise positive, so
/// γ > 0 means "steer left". The beam angles are taken from each scan (`angle_min`,
/// `angle_step`), never assumed.
#[derive(Debug, Clone)]
pub struct Navigator {
    fuzzy: FuzzyParams,
    speed: SpeedParams,
    max_range: Meters,
    /// μB of a beam with no echo (x = maximum range).
    mu_b_free: f64,
    geometry: Option<Geometry>,
    table: Vec<Beam>,
    /// Whether any beam of the current geometry looks ahead (cos φ > 0).
    sees_ahead: bool,
    /// The rotation chosen when the street became blocked, kept until it is free (hysteresis).
    turning: Option<Turn>,
    /// X and Y of the last step.
    sums: (f64, f64),
}

impl Navigator {
    /// A navigator for these parameters. `max_range` is the range a beam with no echo counts
    /// as (`laser.max_range_m`); hits beyond it count as no echo too.
    pub fn new(fuzzy: &FuzzyParams, speed: &SpeedParams, max_range: Meters) -> Self {
        let mut nav = Self {
            fuzzy: fuzzy.clone(),
            speed: speed.clone(),
            max_range,
            mu_b_free: 0.0,
            geometry: None,
            table: Vec::new(),
            sees_ahead: false,
            turning: None,
            sums: (0.0, 0.0),
        };
        nav.set_params(fuzzy, speed, max_range);
        nav
    }

    /// Takes new parameters (a live config change). Keeps the turn direction: a change of a
    /// gain in front of a wall must not make the robot flip its rotation.
    pub fn set_params(&mut self, fuzzy: &FuzzyParams, speed: &SpeedParams, max_range: Meters) {
        self.fuzzy = fuzzy.clone();
        self.speed = speed.clone();
        self.max_range = max_range;
        self.mu_b_free = mu_b(fuzzy.k_b, fuzzy.d_mm, max_range.mm());
        self.geometry = None;
    }

    /// Whether these parameters differ from the ones in use.
    pub fn params_differ(
        &self,
        fuzzy: &FuzzyParams,
        speed: &SpeedParams,
        max_range: Meters,
    ) -> bool {
        self.fuzzy != *fuzzy || self.speed != *speed || self.max_range != max_range
    }

    /// Forgets the turn direction (as if the street had been free).
    pub fn reset(&mut self) {
        self.turning = None;
    }

    /// The rotation in force, if the street is blocked.
    pub fn turning(&self) -> Option<Turn> {
        self.turning
    }

    /// The sums X = Σ sin φ·μA·μB·w and Y = Σ cos φ·μA·μB·w of the last step.
    pub fn sums(&self) -> (f64, f64) {
        self.sums
    }

    /// The fuzzy parameters in use.
    pub fn fuzzy_params(&self) -> &FuzzyParams {
        &self.fuzzy
    }

    /// The speed parameters in use.
    pub fn speed_params(&self) -> &SpeedParams {
        &self.speed
    }

    /// Evaluates one scan.
    ///
    /// - γ = atan2(X, Y) over the beams with |φ| ≤ fov/2 (clamped to ±90°, which only a field
    ///   of view wider than 180° can reach).
    /// - dto = min r·cos φ over the hits with cos φ > 0 and |r·sin φ| < b/2 (every beam ahead,
    ///   whatever the fuzzy field of view); v = v_max·min(1, dto/dto_max), v_max when the
    ///   street is free.
    /// - dto < dto_min: v = 0 and rotate toward the sign of γ (left for γ = 0), keeping that
    ///   direction on every following scan until dto ≥ dto_min again.
    /// - A scan with no beam ahead at all is blind: v = 0.
    pub fn step(&mut self, scan: &Scan) -> Avoidance {
        self.prepare(scan);
        let k_b = self.fuzzy.k_b;
        let d_mm = self.fuzzy.d_mm;
        let max_r = self.max_range.0;
        let half_b = self.speed.street_width_m / 2.0;
        let (mut x, mut y) = (0.0f64, 0.0f64);
        let mut dto = f64::INFINITY;
        for (beam, &r) in self.table.iter().zip(&scan.ranges_m) {
            let r = f64::from(r);
            // NaN fails both comparisons: no echo, as for 0.
            let hit = r > 0.0 && r <= max_r;
            if beam.fuzzy {
                let mb = if hit {
                    mu_b(k_b, d_mm, r * 1000.0)
                } else {
                    self.mu_b_free
                };
                x += beam.wx * mb;
                y += beam.wy * mb;
            }
            if beam.ahead && hit && (r * beam.sin).abs() < half_b {
                dto = dto.min(r * beam.cos);
            }
        }
        self.sums = (x, y);
        let gamma = x.atan2(y).clamp(-FRAC_PI_2, FRAC_PI_2);
        let dto = dto.is_finite().then_some(dto);

        let (speed, rotate) = match dto {
            Some(d) if d < self.speed.dto_min_m => {
                let turn =
                    *self
                        .turning
                        .get_or_insert(if gamma < 0.0 { Turn::Right } else { Turn::Left });
                (0.0, Some(turn))
            }
            _ => {
                self.turning = None;
                let v_max = self.speed.v_max_mps;
                let v = match dto {
                    _ if !self.sees_ahead => 0.0,
                    // Written as a comparison so that dto_max = 0 cannot divide by zero.
                    Some(d) if d < self.speed.dto_max_m => v_max * (d / self.speed.dto_max_m),
                    _ => v_max,
                };
                (v, None)
            }
        };
        Avoidance {
            stamp: scan.stamp,
            gamma: Radians(gamma),
            speed: MetersPerSecond(speed),
            rotate,
            dto: dto.map(Meters),
            scan_counter: scan.device.scan_counter,
        }
    }

    /// Builds the beam table for the scan's geometry, unless it is the one already built.
    fn prepare(&mut self, scan: &Scan) {
        let geometry = (
            scan.angle_min.0.to_bits(),
            scan.angle_step.0.to_bits(),
            scan.ranges_m.len(),
        );
        if self.geometry == Some(geometry) {
            return;
        }
        let half_fov = (self.fuzzy.fov_deg / 2.0).to_radians() + ANGLE_EPS;
        let (k_a, weighting) = (self.fuzzy.k_a, self.fuzzy.weighting);
        self.table.clear();
        self.table.extend((0..scan.ranges_m.len()).map(|i| {
            let phi = wrap_pi(scan.angle(i).0);
            let (sin, cos) = phi.sin_cos();
            let m = if phi.abs() <= half_fov {
                mu_a(k_a, phi) * weight(weighting, phi)
            } else {
                0.0
            };
            Beam {
                wx: sin * m,
                wy: cos * m,
                sin,
                cos,
                fuzzy: m > 0.0,
                // cos(±π/2) comes out as ±6e-17, not 0: a beam exactly sideways is not ahead.
                ahead: cos > ANGLE_EPS,
            }
        }));
        self.sees_ahead = self.table.iter().any(|b| b.ahead);
        self.geometry = Some(geometry);
    }
}

#[cfg(test)]
mod tests;
