//! Plane geometry of the safety layer: poses, the footprint rectangle, constant-curvature
//! sweeps and the swept-footprint check.
//!
//! The swept check samples the motion so densely that no point of the body moves more than
//! [`SAMPLE_STEP_M`] between two samples, and demands a clearance of at least half of that at
//! every sample. Between samples the body can come at most `SAMPLE_STEP_M / 2` closer, so a
//! sweep that passes never touches a point, whatever the motion (proof in `docs/safety.md`).

/// Largest displacement of any point of the body between two samples of a sweep, m.
pub const SAMPLE_STEP_M: f64 = 0.02;
/// Least clearance demanded at a sample: half a step plus a little, m.
pub const MIN_CLEARANCE_M: f64 = SAMPLE_STEP_M / 2.0 + 0.002;
/// A point already closer than the margin may stay where it is but must not come closer than
/// its distance at the start minus this slack, m (so the robot can leave a tight spot).
pub const KEEP_SLACK_M: f64 = 0.005;
/// At most this many samples per sweep (longer sweeps get coarser steps and a larger clearance).
const MAX_SAMPLES: usize = 400;

/// A point in the plane, m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    pub fn norm_sq(self) -> f64 {
        self.x * self.x + self.y * self.y
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// A planar pose: position and heading (rad, CCW).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The point `p`, given in this pose's frame, in the parent frame.
    #[inline]
    pub fn apply(&self, p: Point) -> Point {
        let (s, c) = self.theta.sin_cos();
        Point::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// The transform with its sine and cosine computed once, for many points.
    pub fn transform(&self) -> Transform {
        let (s, c) = self.theta.sin_cos();
        Transform {
            x: self.x,
            y: self.y,
            c,
            s,
        }
    }

    /// `self ⊕ local`: the pose `local` (in this pose's frame) in the parent frame.
    pub fn compose(&self, local: Pose) -> Pose {
        let p = self.apply(Point::new(local.x, local.y));
        Pose::new(p.x, p.y, self.theta + local.theta)
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            -self.theta,
        )
    }

    /// The pose reached from the origin by a constant-curvature motion of signed arc length `s`
    /// (negative: backwards) and heading change `theta`.
    #[inline]
    pub fn arc(s: f64, theta: f64) -> Pose {
        if theta.abs() < 1e-9 {
            Pose::new(s, 0.0, theta)
        } else {
            let r = s / theta;
            let (sn, cs) = theta.sin_cos();
            Pose::new(r * sn, r * (1.0 - cs), theta)
        }
    }
}

/// A pose as a ready rigid transform (see [`Pose::transform`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    x: f64,
    y: f64,
    c: f64,
    s: f64,
}

impl Transform {
    #[inline]
    pub fn apply(&self, p: Point) -> Point {
        Point::new(
            self.x + self.c * p.x - self.s * p.y,
            self.y + self.s * p.x + self.c * p.y,
        )
    }
}

/// The robot's footprint: a rectangle in the robot frame, centred `center_x` ahead of the
/// rotation centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub center_x: f64,
    pub half_length: f64,
    pub half_width: f64,
}

impl Footprint {
    /// From `robot.length_m`, `width_m`, `footprint_offset_x_m` (non-finite or negative
    /// sizes become a small default so the check never degenerates).
    pub fn from_config(robot: &scout_types::config::RobotParams) -> Self {
        let sane = |v: f64, d: f64| if v.is_finite() && v > 0.0 { v } else { d };
        Self {
            center_x: if robot.footprint_offset_x_m.is_finite() {
                robot.footprint_offset_x_m
            } else {
                0.0
            },
            half_length: sane(robot.length_m, 0.5) / 2.0,
            half_width: sane(robot.width_m, 0.43) / 2.0,
        }
    }

    /// Squared distance from `p` (robot frame) to the rectangle; 0 inside.
    #[inline]
    pub fn distance_sq(&self, p: Point) -> f64 {
        let dx = ((p.x - self.center_x).abs() - self.half_length).max(0.0);
        let dy = (p.y.abs() - self.half_width).max(0.0);
        dx * dx + dy * dy
    }

    pub fn contains(&self, p: Point) -> bool {
        (p.x - self.center_x).abs() <= self.half_length && p.y.abs() <= self.half_width
    }

    /// Distance from the rotation centre to the farthest corner: the circle a rotation in
    /// place sweeps.
    pub fn reach(&self) -> f64 {
        let fx = (self.center_x.abs() + self.half_length).max(0.0);
        fx.hypot(self.half_width)
    }

    /// The four corners, counter-clockwise from front-left.
    pub fn corners(&self) -> [Point; 4] {
        let (f, b) = (
            self.center_x + self.half_length,
            self.center_x - self.half_length,
        );
        let w = self.half_width;
        [
            Point::new(f, w),
            Point::new(b, w),
            Point::new(b, -w),
            Point::new(f, -w),
        ]
    }
}

/// A motion from the current pose over the horizon: signed arc length and heading change of
/// a constant-curvature path (`s = 0`: rotation in place).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sweep {
    pub s: f64,
    pub theta: f64,
}

impl Sweep {
    /// The sweep of a command `(v, ω)` held for `react_s` and then braked to a stop at
    /// `decel` (m/s²) along the same curvature, or, in place, at `ang_decel` (rad/s²).
    ///
    /// On a tight arc (much turn, little speed) the turn takes longer to brake than the speed:
    /// then the sweep is the arc of the same curvature as long as braking the turn takes.
    /// (Braking only the speed's share of it under-estimated the rotation: at 0.1 m/s and
    /// 3 rad/s the robot still turns ~40° before it stands, and its corners swept into
    /// the post that goal seeking had turned it back toward.)
    pub fn of_command(v: f64, omega: f64, react_s: f64, decel: f64, ang_decel: f64) -> Self {
        let react_s = react_s.max(0.0);
        let turn = omega.abs() * react_s + omega * omega / (2.0 * ang_decel.max(1e-3));
        if v.abs() > 1e-6 {
            let mut dist = v.abs() * react_s + v * v / (2.0 * decel.max(1e-3));
            let curvature = omega / v.abs();
            let mut theta = curvature * dist;
            if turn > theta.abs() {
                theta = omega.signum() * turn;
                dist = turn / curvature.abs();
            }
            Self {
                s: v.signum() * dist,
                theta,
            }
        } else {
            Self {
                s: 0.0,
                theta: omega.signum() * turn,
            }
        }
    }

    /// The pose at fraction `u` in [0, 1].
    #[inline]
    pub fn pose_at(&self, u: f64) -> Pose {
        Pose::arc(self.s * u, self.theta * u)
    }
}

/// What a swept check found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepResult {
    /// Fraction of the sweep known free: 1.0 = the whole sweep passes.
    pub free: f64,
    /// The point that blocked it (robot frame), if any.
    pub blocker: Option<Point>,
}

impl SweepResult {
    pub fn is_free(&self) -> bool {
        self.blocker.is_none()
    }
}

/// The swept-footprint check. Holds a scratch buffer so that checking does not allocate once
/// warmed up.
#[derive(Debug, Clone, Default)]
pub struct SweepChecker {
    /// Candidate points: x, y, squared clearance demanded.
    scratch: Vec<(f64, f64, f64)>,
}

impl SweepChecker {
    pub fn new() -> Self {
        Self::default()
    }

    /// Checks `sweep` of `footprint` against `points` (robot frame), keeping `margin` to
    /// every point (or, for a point already closer, not coming closer than it is).
    pub fn check(
        &mut self,
        points: &[Point],
        footprint: &Footprint,
        margin: f64,
        sweep: Sweep,
    ) -> SweepResult {
        self.check_split(points, points.len(), footprint, margin, margin, sweep)
    }

    /// Like [`SweepChecker::check`], but the points from index `split` on keep
    /// `margin_after` (the remembered points in the blind sector, whose far side was never
    /// seen, keep a larger one).
    pub fn check_split(
        &mut self,
        points: &[Point],
        split: usize,
        footprint: &Footprint,
        margin: f64,
        margin_after: f64,
        sweep: Sweep,
    ) -> SweepResult {
        let sane = |m: f64| if m.is_finite() { m.max(0.0) } else { 0.0 };
        let (margin, margin_after) = (sane(margin), sane(margin_after));
        let (s, theta) = (
            if sweep.s.is_finite() { sweep.s } else { 0.0 },
            if sweep.theta.is_finite() {
                sweep.theta
            } else {
                0.0
            },
        );
        let reach = footprint.reach();
        let travel = s.abs() + theta.abs() * reach;
        let n = ((travel / SAMPLE_STEP_M).ceil() as usize).clamp(1, MAX_SAMPLES);
        let step = travel / n as f64;
        let min_clear = (step / 2.0 + 0.002).max(MIN_CLEARANCE_M);
        let limit = s.abs() + reach + margin.max(margin_after).max(min_clear);
        let limit_sq = limit * limit;

        self.scratch.clear();
        for (i, &p) in points.iter().enumerate() {
            if !p.is_finite() || p.norm_sq() > limit_sq {
                continue;
            }
            let margin = if i >= split { margin_after } else { margin };
            let d0_sq = footprint.distance_sq(p);
            if d0_sq <= 0.0 {
                // Inside the body: a self-reflection or a collision already happened; nothing
                // a motion could avoid. Ignored rather than freezing the robot.
                continue;
            }
            let d0 = d0_sq.sqrt();
            let clear = (d0 - KEEP_SLACK_M).min(margin).max(min_clear);
            self.scratch.push((p.x, p.y, clear * clear));
        }
        if self.scratch.is_empty() {
            return SweepResult {
                free: 1.0,
                blocker: None,
            };
        }
        let (cx, hl, hw) = (
            footprint.center_x,
            footprint.half_length,
            footprint.half_width,
        );
        for k in 1..=n {
            let u = k as f64 / n as f64;
            let pose = sweep_pose(s, theta, u);
            let (sn, cs) = pose.theta.sin_cos();
            for &(px, py, c2) in &self.scratch {
                let dx = px - pose.x;
                let dy = py - pose.y;
                let qx = cs * dx + sn * dy;
                let qy = -sn * dx + cs * dy;
                let ex = ((qx - cx).abs() - hl).max(0.0);
                let ey = (qy.abs() - hw).max(0.0);
                if ex * ex + ey * ey < c2 {
                    return SweepResult {
                        free: (k - 1) as f64 / n as f64,
                        blocker: Some(Point::new(px, py)),
                    };
                }
            }
        }
        SweepResult {
            free: 1.0,
            blocker: None,
        }
    }
}

#[inline]
fn sweep_pose(s: f64, theta: f64, u: f64) -> Pose {
    Pose::arc(s * u, theta * u)
}

/// Distance along direction `phi` (robot frame, from the rotation centre) to the first point
/// inside a corridor of half-width `half_width`, up to `max_len`.
pub fn corridor_clearance(points: &[Point], phi: f64, half_width: f64, max_len: f64) -> f64 {
    let (sn, cs) = phi.sin_cos();
    let mut best = max_len;
    for p in points {
        let along = cs * p.x + sn * p.y;
        if along <= 0.0 || along >= best {
            continue;
        }
        let across = -sn * p.x + cs * p.y;
        if across.abs() < half_width {
            best = along;
        }
    }
    best
}

/// The largest speed from which the robot, reacting after `react_s` and braking at `decel`,
/// stops within `dist`: solves `v·t + v²/(2a) = dist`.
pub fn speed_to_stop_within(dist: f64, react_s: f64, decel: f64) -> f64 {
    if dist.is_nan() || dist <= 0.0 {
        return 0.0;
    }
    let a = decel.max(1e-3);
    let t = react_s.max(0.0);
    a * (-t + (t * t + 2.0 * dist / a).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fp() -> Footprint {
        Footprint {
            center_x: 0.0,
            half_length: 0.25,
            half_width: 0.215,
        }
    }

    #[test]
    fn pose_algebra() {
        let a = Pose::new(1.0, 2.0, 0.7);
        let id = a.compose(a.inverse());
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.theta.abs() < 1e-12);
        let q = Pose::arc(std::f64::consts::PI, std::f64::consts::PI);
        // Half a unit circle to the left ends at (0, 2).
        assert!(q.x.abs() < 1e-9 && (q.y - 2.0).abs() < 1e-9);
    }

    #[test]
    fn straight_sweep_stops_before_a_wall() {
        let mut c = SweepChecker::new();
        let wall: Vec<Point> = (-10..=10)
            .map(|i| Point::new(0.6, i as f64 * 0.05))
            .collect();
        let r = c.check(&wall, &fp(), 0.05, Sweep { s: 1.0, theta: 0.0 });
        assert!(!r.is_free());
        // Front at 0.25 must stop before 0.6 − 0.05.
        assert!(r.free * 1.0 <= 0.3 + 1e-9, "{r:?}");
        assert!(r.free > 0.25, "{r:?}");
        let r = c.check(&wall, &fp(), 0.05, Sweep { s: 0.2, theta: 0.0 });
        assert!(r.is_free());
    }

    #[test]
    fn rotation_sweeps_the_corner_circle() {
        let mut c = SweepChecker::new();
        // A post just off the front-right corner, inside the corner circle.
        let post = [Point::new(0.30, -0.12)];
        // Turning right pushes the front-right side into it... the front edge at x=0.25
        // rotates toward the post.
        let right = c.check(
            &post,
            &fp(),
            0.02,
            Sweep {
                s: 0.0,
                theta: -0.5,
            },
        );
        let left = c.check(&post, &fp(), 0.02, Sweep { s: 0.0, theta: 0.5 });
        assert!(!right.is_free() || !left.is_free());
        // Far away is always free.
        let far = [Point::new(3.0, 0.0)];
        assert!(
            c.check(&far, &fp(), 0.05, Sweep { s: 0.0, theta: 3.0 })
                .is_free()
        );
    }

    #[test]
    fn a_tight_arc_sweeps_as_much_turn_as_braking_the_turn_takes() {
        // 0.1 m/s and 3 rad/s, 25 rad/s² to brake the turn, 20 m/s² the speed: the speed is
        // gone in 5 ms, the turn only after 0.12 s, and the robot turns on for all of it.
        let s = Sweep::of_command(0.1, 3.0, 0.0, 20.0, 25.0);
        assert!((s.theta - 9.0 / 50.0).abs() < 1e-9, "{s:?}");
        // Still on the commanded arc (curvature 30 /m).
        assert!((s.theta / s.s - 30.0).abs() < 1e-9, "{s:?}");
        // A wide arc is limited by the speed, as before.
        let w = Sweep::of_command(1.0, 0.1, 0.0, 2.0, 25.0);
        assert!(
            (w.s - 0.25).abs() < 1e-9 && (w.theta - 0.025).abs() < 1e-9,
            "{w:?}"
        );
        // In place: the braking rotation.
        let r = Sweep::of_command(0.0, -2.0, 0.1, 2.0, 20.0);
        assert!(r.s == 0.0 && (r.theta + 0.3).abs() < 1e-9, "{r:?}");
    }

    #[test]
    fn speed_to_stop() {
        let v = speed_to_stop_within(0.5, 0.1, 2.0);
        assert!((v * 0.1 + v * v / 4.0 - 0.5).abs() < 1e-9);
        assert_eq!(speed_to_stop_within(-1.0, 0.1, 2.0), 0.0);
        assert_eq!(speed_to_stop_within(f64::NAN, 0.1, 2.0), 0.0);
    }

    #[test]
    fn corridor() {
        let pts = [Point::new(1.0, 0.1), Point::new(0.5, 0.5)];
        assert!((corridor_clearance(&pts, 0.0, 0.3, 4.0) - 1.0).abs() < 1e-12);
        assert_eq!(
            corridor_clearance(&pts, std::f64::consts::PI, 0.3, 4.0),
            4.0
        );
    }
}
