//! Worlds for the planner's tests and benchmark: walls and posts drawn into the map, and
//! ray-cast scans of them.
#![allow(dead_code)]

use scout_planner::{CellState, OdomPose, Plan, PlanState, Planner, PlannerParams};
use scout_types::config::RobotParams;
use scout_types::{Meters, Radians, Scan, ScanDeviceInfo, Stamp};

/// A world of segments and circles.
#[derive(Debug, Clone, Default)]
pub struct World {
    pub walls: Vec<([f64; 2], [f64; 2])>,
    /// (x, y, radius).
    pub posts: Vec<(f64, f64, f64)>,
}

impl World {
    pub fn wall(mut self, a: [f64; 2], b: [f64; 2]) -> Self {
        self.walls.push((a, b));
        self
    }

    /// Draws the world's obstacles into the planner's map as occupied cells, and the free
    /// ground around them within `known` m of `around` as free.
    pub fn draw(&self, planner: &mut Planner, around: [f64; 2], known: f64) {
        let map = planner.map_mut();
        let cell = map.cell();
        let steps = (2.0 * known / cell) as i64;
        for i in 0..=steps {
            for j in 0..=steps {
                let x = around[0] - known + i as f64 * cell;
                let y = around[1] - known + j as f64 * cell;
                map.set_at(x, y, CellState::Free);
            }
        }
        for &(a, b) in &self.walls {
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let n = (len / (cell / 2.0)).ceil() as usize;
            for k in 0..=n {
                let t = k as f64 / n.max(1) as f64;
                map.set_at(
                    a[0] + t * (b[0] - a[0]),
                    a[1] + t * (b[1] - a[1]),
                    CellState::Occupied,
                );
            }
        }
        for &(px, py, r) in &self.posts {
            let n = (r / cell).ceil() as i64 + 1;
            for i in -n..=n {
                for j in -n..=n {
                    let (x, y) = (px + i as f64 * cell, py + j as f64 * cell);
                    if (x - px).hypot(y - py) <= r {
                        map.set_at(x, y, CellState::Occupied);
                    }
                }
            }
        }
    }

    /// The range along a ray from `o` in direction `d` (unit) to the first obstacle.
    pub fn cast(&self, o: [f64; 2], d: [f64; 2], max: f64) -> Option<f64> {
        let mut best = f64::INFINITY;
        for &(a, b) in &self.walls {
            let e = [b[0] - a[0], b[1] - a[1]];
            let den = d[0] * e[1] - d[1] * e[0];
            if den.abs() < 1e-12 {
                continue;
            }
            let w = [a[0] - o[0], a[1] - o[1]];
            let t = (w[0] * e[1] - w[1] * e[0]) / den;
            let u = (w[0] * d[1] - w[1] * d[0]) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        for &(px, py, r) in &self.posts {
            let w = [px - o[0], py - o[1]];
            let tc = w[0] * d[0] + w[1] * d[1];
            let d2 = w[0] * w[0] + w[1] * w[1] - tc * tc;
            if tc > 0.0 && d2 <= r * r {
                best = best.min(tc - (r * r - d2).sqrt());
            }
        }
        (best <= max).then_some(best)
    }

    /// A TiM310 scan (271 beams, 1°, 4 m) of the world from `pose`, laser at `laser`.
    pub fn scan(&self, pose: OdomPose, laser: [f64; 2], stamp: Stamp) -> Scan {
        let (s, c) = pose.theta.sin_cos();
        let o = [
            pose.x + c * laser[0] - s * laser[1],
            pose.y + s * laser[0] + c * laser[1],
        ];
        let ranges_m = (0..271)
            .map(|i| {
                let a = pose.theta + (-135.0 + i as f64).to_radians();
                self.cast(o, [a.cos(), a.sin()], 4.0)
                    .map_or(0.0, |r| r as f32)
            })
            .collect();
        empty_scan(ranges_m, stamp)
    }
}

pub fn empty_scan(ranges_m: Vec<f32>, stamp: Stamp) -> Scan {
    Scan {
        stamp,
        angle_min: Radians::from_deg(-135.0),
        angle_step: Radians::from_deg(1.0),
        ranges_m,
        masked: Vec::new(),
        max_range: Meters(4.0),
        device: ScanDeviceInfo::default(),
    }
}

pub fn planner() -> Planner {
    Planner::new(&PlannerParams::default(), &RobotParams::default())
}

pub fn pose(x: f64, y: f64, theta: f64) -> OdomPose {
    OdomPose { x, y, theta }
}

/// A BARN-like world: side walls 4.5 m apart, posts of 7.5 cm radius on a 0.15 m lattice in a
/// 4.5 × 4.2 m field starting 2.1 m ahead of the start, the start at (0, 0) facing +x. A
/// winding lane keeps post centres 0.45 m (measured across x) from its middle line, so at
/// least one way through has gaps of about 0.6 m, as narrow as BARN's. `seed` picks the posts (a fixed LCG, so the
/// world is the same on every run).
pub fn barn_like(seed: u64, posts: usize) -> World {
    let mut w = World::default()
        .wall([-3.0, -2.25], [15.0, -2.25])
        .wall([-3.0, 2.25], [15.0, 2.25])
        .wall([-3.0, -2.25], [-3.0, 2.25]);
    let mut s = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    let mut next = move || {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (s >> 33) as usize
    };
    let phase = (seed % 7) as f64;
    let lane = |x: f64| 0.8 * (x / 1.2 + phase).sin();
    let mut taken = std::collections::HashSet::new();
    let mut tries = 0;
    while w.posts.len() < posts && tries < 100 * posts {
        tries += 1;
        let (i, j) = (next() % 30, next() % 29);
        let x = 2.1 + i as f64 * 0.15;
        let y = -2.1 + j as f64 * 0.15;
        if (y - lane(x)).abs() < 0.45 {
            continue;
        }
        if taken.insert((i, j)) {
            w.posts.push((x, y, 0.075));
        }
    }
    w
}

/// One step of an ideal robot that follows `plan`: 0.1 m toward the carrot (less when it is
/// nearer), facing it; without a carrot (no path) it turns on the spot by 0.3 rad.
pub fn step_to_carrot(at: &mut OdomPose, plan: &Plan) {
    if let (PlanState::Ok, Some(c)) = (&plan.state, plan.carrot) {
        let (cx, cy) = (c[0] - at.x, c[1] - at.y);
        let d = cx.hypot(cy).max(1e-9);
        let s = 0.1f64.min(d);
        at.theta = cy.atan2(cx);
        at.x += s * cx / d;
        at.y += s * cy / d;
    } else {
        at.theta += 0.3;
    }
}

/// The distance from `p` to the nearest wall.
pub fn clearance(world: &World, p: [f64; 2]) -> f64 {
    world
        .walls
        .iter()
        .map(|&(a, b)| {
            let e = [b[0] - a[0], b[1] - a[1]];
            let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]))
                .clamp(0.0, 1.0);
            (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1])
        })
        .fold(f64::INFINITY, f64::min)
}
