//! Plane geometry of the world: vectors, poses, the robot's footprint rectangle, and the exact
//! tests the simulator needs (footprint against circle and segment, ray against circle and
//! segment, distances for the clearance figure).
//!
//! World frame: x east, y north, metres. A [`Pose`]'s `yaw` is the mathematical angle of the
//! robot's forward axis, counter-clockwise from east (so heading north is `yaw = π/2`); the
//! compass convention (clockwise from north) is converted at the edges with [`yaw_from_heading_deg`].

use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the world plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    #[inline]
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z of the 3D cross product.
    #[inline]
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }
    #[inline]
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    #[inline]
    pub fn dist(self, o: Self) -> f64 {
        (self - o).norm()
    }
    /// Unit vector at mathematical angle `a`.
    #[inline]
    pub fn from_angle(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self { x: c, y: s }
    }
    /// Rotated counter-clockwise by the angle whose sine and cosine are given.
    #[inline]
    pub fn rotate_sc(self, s: f64, c: f64) -> Self {
        Self {
            x: c * self.x - s * self.y,
            y: s * self.x + c * self.y,
        }
    }
}

impl Add for Vec2 {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
}
impl Neg for Vec2 {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// Position and orientation of the robot's rotation centre.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    /// Forward axis, radians counter-clockwise from east.
    pub yaw: f64,
}

impl Pose {
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
    /// A point given in the robot frame (x forward, y left), in world coordinates.
    pub fn to_world(&self, local: Vec2) -> Vec2 {
        let (s, c) = self.yaw.sin_cos();
        self.pos() + local.rotate_sc(s, c)
    }
    /// Heading as a compass would give it with no error: degrees clockwise from true north.
    pub fn heading_deg(&self) -> f64 {
        scout_types::angle::wrap_deg_360(90.0 - self.yaw.to_degrees())
    }
}

/// Mathematical yaw (CCW from east, rad) from a heading (clockwise from north, degrees).
pub fn yaw_from_heading_deg(heading_deg: f64) -> f64 {
    scout_types::angle::wrap_pi((90.0 - heading_deg).to_radians())
}

/// The robot's footprint: a rectangle `length` × `width`, its centre `offset_x` ahead of the
/// rotation centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub length: f64,
    pub width: f64,
    pub offset_x: f64,
}

impl Footprint {
    pub fn from_config(r: &scout_types::config::RobotParams) -> Self {
        Self {
            length: r.length_m,
            width: r.width_m,
            offset_x: r.footprint_offset_x_m,
        }
    }

    /// The rectangle at `pose`.
    pub fn at(&self, pose: &Pose) -> Obb {
        let (s, c) = pose.yaw.sin_cos();
        Obb {
            centre: pose.to_world(Vec2::new(self.offset_x, 0.0)),
            half: Vec2::new(self.length / 2.0, self.width / 2.0),
            sin: s,
            cos: c,
        }
    }

    /// Radius of the circle around the rotation centre that contains the footprint.
    pub fn reach(&self) -> f64 {
        (self.offset_x.abs() + self.length / 2.0).hypot(self.width / 2.0)
    }
}

/// An oriented rectangle (the footprint placed in the world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    pub centre: Vec2,
    /// Half length along the forward axis, half width across it.
    pub half: Vec2,
    sin: f64,
    cos: f64,
}

impl Obb {
    /// A world point in the rectangle's own frame.
    #[inline]
    pub fn to_local(&self, p: Vec2) -> Vec2 {
        (p - self.centre).rotate_sc(-self.sin, self.cos)
    }

    /// The four corners in world coordinates, counter-clockwise from front-left.
    pub fn corners(&self) -> [Vec2; 4] {
        let h = self.half;
        [
            Vec2::new(h.x, h.y),
            Vec2::new(-h.x, h.y),
            Vec2::new(-h.x, -h.y),
            Vec2::new(h.x, -h.y),
        ]
        .map(|l| self.centre + l.rotate_sc(self.sin, self.cos))
    }

    /// Radius of the circumscribed circle.
    pub fn radius(&self) -> f64 {
        self.half.norm()
    }

    /// Distance from a world point to the rectangle (0 inside).
    #[inline]
    pub fn dist_point(&self, p: Vec2) -> f64 {
        let l = self.to_local(p);
        let dx = (l.x.abs() - self.half.x).max(0.0);
        let dy = (l.y.abs() - self.half.y).max(0.0);
        dx.hypot(dy)
    }

    /// Whether the closed rectangle and the closed disc intersect.
    pub fn hits_circle(&self, c: Vec2, r: f64) -> bool {
        self.dist_point(c) <= r
    }

    /// Whether the closed rectangle and the segment `a`–`b` intersect (Liang–Barsky clip of
    /// the segment against the rectangle in its own frame).
    pub fn hits_segment(&self, a: Vec2, b: Vec2) -> bool {
        let p = self.to_local(a);
        let d = self.to_local(b) - p;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        clip_slab(p.x, d.x, -self.half.x, self.half.x, &mut t0, &mut t1)
            && clip_slab(p.y, d.y, -self.half.y, self.half.y, &mut t0, &mut t1)
    }

    /// Distance between the rectangle and a segment (0 when they intersect).
    pub fn dist_segment(&self, a: Vec2, b: Vec2) -> f64 {
        if self.hits_segment(a, b) {
            return 0.0;
        }
        // Two disjoint convex sets: the nearest pair involves a vertex of one of them.
        let mut d = self.dist_point(a).min(self.dist_point(b));
        for c in self.corners() {
            d = d.min(point_segment_dist(c, a, b));
        }
        d
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_dist(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let l2 = ab.dot(ab);
    let t = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.dist(a + ab * t)
}

/// Distance along a ray (origin `o`, unit direction `d`) to a circle, if it is hit at
/// `t ≥ 0`. A ray starting inside the circle hits it at 0.
#[inline]
pub fn ray_circle(o: Vec2, d: Vec2, c: Vec2, r: f64) -> Option<f64> {
    let m = o - c;
    let b = m.dot(d);
    let cc = m.dot(m) - r * r;
    if cc <= 0.0 {
        return Some(0.0);
    }
    if b > 0.0 {
        return None;
    }
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// Distance along a ray (origin `o`, unit direction `d`) to the segment `a`–`b`, if hit.
#[inline]
pub fn ray_segment(o: Vec2, d: Vec2, a: Vec2, b: Vec2) -> Option<f64> {
    let e = b - a;
    let denom = d.cross(e);
    if denom.abs() < 1e-12 {
        return None; // parallel: a grazing ray sees the segment's end points as nothing
    }
    let ao = a - o;
    let t = ao.cross(e) / denom;
    let u = ao.cross(d) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

/// Whether `p` lies inside the closed polygon (even-odd rule).
pub fn point_in_polygon(p: Vec2, poly: &[Vec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// One axis of a Liang–Barsky clip: narrows the parameter interval `[t0, t1]` of the segment
/// `p + t·d` to where its coordinate lies in `[lo, hi]`; false when nothing is left.
pub(crate) fn clip_slab(p: f64, d: f64, lo: f64, hi: f64, t0: &mut f64, t1: &mut f64) -> bool {
    if d.abs() < 1e-15 {
        return (lo..=hi).contains(&p);
    }
    let (ta, tb) = ((lo - p) / d, (hi - p) / d);
    *t0 = t0.max(ta.min(tb));
    *t1 = t1.min(ta.max(tb));
    *t0 <= *t1
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    fn fp() -> Footprint {
        Footprint {
            length: 0.5,
            width: 0.4,
            offset_x: 0.0,
        }
    }

    #[test]
    fn heading_and_yaw_agree() {
        assert!((yaw_from_heading_deg(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_from_heading_deg(90.0).abs() < 1e-12);
        assert!((Pose::new(0.0, 0.0, FRAC_PI_2).heading_deg()).abs() < 1e-9);
        assert!((Pose::new(0.0, 0.0, 0.0).heading_deg() - 90.0).abs() < 1e-9);
    }

    #[test]
    fn footprint_against_circle_exact() {
        // Facing north: the footprint spans x ±0.2, y ±0.25.
        let obb = fp().at(&Pose::new(0.0, 0.0, FRAC_PI_2));
        assert!(obb.hits_circle(Vec2::new(0.3, 0.0), 0.1 + 1e-9));
        assert!(!obb.hits_circle(Vec2::new(0.3, 0.0), 0.099));
        assert!(obb.hits_circle(Vec2::new(0.0, 0.35), 0.1 + 1e-9));
        assert!(!obb.hits_circle(Vec2::new(0.0, 0.35), 0.099));
        // Near the corner (0.2, 0.25) the rounded distance counts, not the box.
        let c = Vec2::new(0.2 + 0.07, 0.25 + 0.07);
        assert!(!obb.hits_circle(c, 0.098));
        assert!(obb.hits_circle(c, 0.0991));
    }

    #[test]
    fn footprint_against_segment() {
        let obb = fp().at(&Pose::new(0.0, 0.0, 0.0)); // facing east: x ±0.25, y ±0.2
        assert!(obb.hits_segment(Vec2::new(-1.0, 0.1), Vec2::new(1.0, 0.1)));
        assert!(!obb.hits_segment(Vec2::new(-1.0, 0.21), Vec2::new(1.0, 0.21)));
        assert!(obb.hits_segment(Vec2::new(0.0, 0.0), Vec2::new(0.01, 0.01))); // inside
        assert!(!obb.hits_segment(Vec2::new(0.3, -1.0), Vec2::new(0.3, 1.0)));
        assert!((obb.dist_segment(Vec2::new(0.3, -1.0), Vec2::new(0.3, 1.0)) - 0.05).abs() < 1e-12);
        // Diagonal segment passing near a corner.
        let d = obb.dist_segment(Vec2::new(0.35, 0.2), Vec2::new(0.25, 0.3));
        assert!((d - 0.1 / 2f64.sqrt()).abs() < 1e-9, "{d}");
    }

    #[test]
    fn rays() {
        let o = Vec2::new(0.0, 0.0);
        let d = Vec2::new(1.0, 0.0);
        assert!((ray_circle(o, d, Vec2::new(2.0, 0.0), 0.5).unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(ray_circle(o, d, Vec2::new(-2.0, 0.0), 0.5), None);
        assert_eq!(ray_circle(o, d, Vec2::new(2.0, 0.6), 0.5), None);
        assert!(
            (ray_segment(o, d, Vec2::new(3.0, -1.0), Vec2::new(3.0, 1.0)).unwrap() - 3.0).abs()
                < 1e-12
        );
        assert_eq!(
            ray_segment(o, d, Vec2::new(3.0, 0.5), Vec2::new(3.0, 1.0)),
            None
        );
    }

    #[test]
    fn polygon_containment() {
        let sq = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        assert!(point_in_polygon(Vec2::new(0.5, 0.5), &sq));
        assert!(!point_in_polygon(Vec2::new(1.5, 0.5), &sq));
    }

    proptest! {
        /// The exact circle test agrees with a dense sampling of the rectangle.
        #[test]
        fn circle_test_matches_sampling(x in -1.0f64..1.0, y in -1.0f64..1.0, r in 0.01f64..0.3, yaw in -3.2f64..3.2) {
            let obb = fp().at(&Pose::new(0.0, 0.0, yaw));
            let c = Vec2::new(x, y);
            let mut min_d = f64::INFINITY;
            for i in 0..=40 {
                for j in 0..=40 {
                    let l = Vec2::new(-0.25 + 0.5 * i as f64 / 40.0, -0.2 + 0.4 * j as f64 / 40.0);
                    let p = obb.centre + l.rotate_sc(yaw.sin(), yaw.cos());
                    min_d = min_d.min(p.dist(c));
                }
            }
            // Sampling is at most half a sample diagonal (≈ 0.0080 m) off.
            if min_d < r - 0.01 { prop_assert!(obb.hits_circle(c, r)); }
            if min_d > r + 0.01 { prop_assert!(!obb.hits_circle(c, r)); }
            prop_assert!((obb.dist_point(c) - min_d).abs() < 0.01);
        }

        #[test]
        fn segment_distance_is_zero_iff_hit(ax in -1.0f64..1.0, ay in -1.0f64..1.0, bx in -1.0f64..1.0, by in -1.0f64..1.0, yaw in -3.2f64..3.2) {
            let obb = fp().at(&Pose::new(0.1, -0.1, yaw));
            let (a, b) = (Vec2::new(ax, ay), Vec2::new(bx, by));
            let hit = obb.hits_segment(a, b);
            let d = obb.dist_segment(a, b);
            prop_assert_eq!(hit, d == 0.0);
            // Sample the segment: no sample is nearer than the distance.
            for k in 0..=50 {
                let p = a + (b - a) * (k as f64 / 50.0);
                prop_assert!(obb.dist_point(p) >= d - 1e-9);
            }
        }
    }
}
