//! Between two searches: the robot follows the last plan's path for as long as every new
//! scan leaves it clear.
//!
//! A search costs from a fraction of a millisecond to a few (a dead end the robot must go
//! round floods the whole window), and between two scans 67 ms apart the world rarely
//! changes enough to change the answer. So a full search runs at most every
//! `replan_period_s` of scan time while the path holds. In between, the plan is the last
//! path from the robot's place on it onward, checked on the fresh map: no occupied cell
//! within the inflation radius of any cell the path passes, the same rule that makes a cell
//! lethal for the search. Whatever could change the answer searches at once: a new goal,
//! the robot off the path or inside the inflation, an obstacle seen on the path, a path that
//! runs short of the goal, or a last search that found no way (a way out of a trap is
//! wanted on the scan it appears).

use crate::map::{CellState, LocalMap};
use scout_types::Stamp;
use scout_types::plan::{Plan, PlanState};
use std::time::Duration;

/// The robot counts as on the path within this many cells of it (as the kept route).
const ON_PATH_CELLS: f64 = 3.5;
/// A path whose end lies this close to the goal ends at the goal, m.
const END_AT_GOAL_M: f64 = 1.0;

/// The last searched plan and what it was searched for.
#[derive(Debug, Clone)]
struct Searched {
    at: Stamp,
    goal: [f64; 2],
    /// The thinned path, odometry frame, start first.
    path: Vec<[f64; 2]>,
    cost: f64,
    /// The first segment the robot may still be on.
    progress: usize,
}

/// When to search, and the plan between searches.
#[derive(Debug, Clone)]
pub struct Follow {
    period: Duration,
    cell: f64,
    carrot_m: f64,
    /// Cell offsets closer than the inflation radius to a cell centre.
    disc: Vec<(i64, i64)>,
    last: Option<Searched>,
}

impl Follow {
    /// `period` s of scan time between searches (0: search on every scan); `lethal2` is the
    /// squared inflation radius in cells², below which a cell is lethal.
    pub fn new(period_s: f64, cell: f64, lethal2: u16, carrot_m: f64) -> Self {
        let r = f64::from(lethal2).sqrt().ceil() as i64;
        let disc = (-r..=r)
            .flat_map(|dx| (-r..=r).map(move |dy| (dx, dy)))
            .filter(|&(dx, dy)| dx * dx + dy * dy < i64::from(lethal2))
            .collect();
        Self {
            period: Duration::try_from_secs_f64(period_s).unwrap_or(Duration::ZERO),
            cell,
            carrot_m,
            disc,
            last: None,
        }
    }

    /// Remembers the plan a search made for `goal`; only a plan with a path can be followed.
    pub fn searched(&mut self, plan: &Plan, goal: [f64; 2]) {
        self.last = (plan.state == PlanState::Ok && plan.path.len() >= 2).then(|| Searched {
            at: plan.stamp,
            goal,
            path: plan.path.clone(),
            cost: plan.cost,
            progress: 0,
        });
    }

    /// The plan for the robot at `at` going to `goal` on the scan of `stamp`, without a
    /// search, if the last path still holds; `None` when it is time to search.
    pub fn follow(
        &mut self,
        map: &LocalMap,
        at: [f64; 2],
        goal: [f64; 2],
        stamp: Stamp,
    ) -> Option<Plan> {
        let (cell, carrot_m) = (self.cell, self.carrot_m);
        let last = self.last.as_mut()?;
        if stamp < last.at || stamp.saturating_duration_since(last.at) >= self.period {
            return None;
        }
        let moved = (goal[0] - last.goal[0]).hypot(goal[1] - last.goal[1]);
        if moved > cell || moved.is_nan() {
            return None;
        }
        let (seg, off, travelled) = nearest_segment(&last.path, last.progress, at)?;
        if off > ON_PATH_CELLS * cell {
            return None;
        }
        last.progress = seg;
        let mut path = Vec::with_capacity(last.path.len() - seg);
        path.push(at);
        path.extend_from_slice(&last.path[seg + 1..]);
        let (length, end) = length_of(&path);
        let to_goal = (goal[0] - end[0]).hypot(goal[1] - end[1]);
        if length < carrot_m && to_goal > END_AT_GOAL_M {
            return None;
        }
        let clear = |a: [f64; 2], b: [f64; 2]| segment_clear(map, &self.disc, a, b);
        if !path.windows(2).all(|w| clear(w[0], w[1])) {
            return None;
        }
        // The carrot as the search places it: the first point the carrot distance along,
        // moved back while the straight line to it is not clear.
        let mut arc = 0.0;
        let mut k = path.len() - 1;
        for j in 1..path.len() {
            arc += (path[j][0] - path[j - 1][0]).hypot(path[j][1] - path[j - 1][1]);
            if arc >= carrot_m {
                k = j;
                break;
            }
        }
        while k > 1 && !clear(at, path[k]) {
            k -= 1;
        }
        let carrot = path[k];
        Some(Plan {
            stamp,
            state: PlanState::Ok,
            carrot: Some(carrot),
            cost: (last.cost - travelled).max(length),
            path,
        })
    }
}

/// From segment `from` on, the segment of `path` nearest `at`: its index, the distance to
/// it, and the path's length up to the point nearest `at`.
fn nearest_segment(path: &[[f64; 2]], from: usize, at: [f64; 2]) -> Option<(usize, f64, f64)> {
    let mut best: Option<(usize, f64, f64)> = None;
    let mut before = 0.0;
    for (i, w) in path.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((at[0] - a[0]) * dx + (at[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (a[0] + t * dx - at[0]).hypot(a[1] + t * dy - at[1]);
        let len = len2.sqrt();
        if i >= from && best.is_none_or(|(_, bd, _)| d < bd) {
            best = Some((i, d, before + t * len));
        }
        before += len;
    }
    best.filter(|b| b.1.is_finite())
}

/// The length of a polyline and its last point.
fn length_of(path: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let length = path
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    (length, path.last().copied().unwrap_or([0.0; 2]))
}

/// Whether every cell the straight line from `a` to `b` passes is farther than the
/// inflation radius from every occupied cell. The line is sampled every half cell, which
/// visits each cell it crosses but for corners it merely touches.
fn segment_clear(map: &LocalMap, disc: &[(i64, i64)], a: [f64; 2], b: [f64; 2]) -> bool {
    let cell = map.cell();
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let steps = (2.0 * len / cell).ceil().min(1.0e6) as usize;
    let mut last = None;
    for s in 0..=steps {
        let t = if steps == 0 {
            0.0
        } else {
            s as f64 / steps as f64
        };
        let Some(c) = map.index_of(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])) else {
            return false;
        };
        if last == Some(c) {
            continue;
        }
        last = Some(c);
        if disc
            .iter()
            .any(|&(dx, dy)| CellState::of(map.log_odds(c.0 + dx, c.1 + dy)) == CellState::Occupied)
        {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(stamp: Stamp, path: Vec<[f64; 2]>) -> Plan {
        Plan {
            stamp,
            state: PlanState::Ok,
            carrot: path.get(1).copied(),
            cost: 5.0,
            path,
        }
    }

    fn straight() -> Vec<[f64; 2]> {
        (0..=20).map(|i| [0.25 * f64::from(i), 0.0]).collect()
    }

    /// Inflation of 5 cells at 5 cm, a 0.2 s period, carrot 0.5 m.
    fn follow() -> Follow {
        Follow::new(0.2, 0.05, 25, 0.5)
    }

    #[test]
    fn follows_the_path_from_the_robot_until_the_period_is_over() {
        let map = LocalMap::new(0.05, 200);
        let mut f = follow();
        let t0 = Stamp::now();
        f.searched(&plan(t0, straight()), [10.0, 0.0]);
        let p = f
            .follow(
                &map,
                [0.6, 0.05],
                [10.0, 0.0],
                t0 + Duration::from_millis(67),
            )
            .expect("clear path, within the period");
        assert_eq!(p.path[0], [0.6, 0.05]);
        assert_eq!(p.path[1], [0.75, 0.0]);
        let c = p.carrot.expect("a carrot");
        assert!((c[0] - 1.25).abs() < 1e-9, "carrot {c:?}");
        assert!(p.cost < 5.0 && p.cost > 4.0, "cost {}", p.cost);
        assert!(
            f.follow(
                &map,
                [0.6, 0.0],
                [10.0, 0.0],
                t0 + Duration::from_millis(200)
            )
            .is_none()
        );
    }

    #[test]
    fn an_obstacle_near_the_path_a_new_goal_or_leaving_the_path_searches() {
        let mut map = LocalMap::new(0.05, 200);
        let mut f = follow();
        let t0 = Stamp::now();
        let t = t0 + Duration::from_millis(67);
        f.searched(&plan(t0, straight()), [10.0, 0.0]);
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.5], t).is_none(),
            "new goal"
        );
        assert!(
            f.follow(&map, [1.0, 0.3], [10.0, 0.0], t).is_none(),
            "off the path"
        );
        // Beside the path but farther than the inflation radius: still clear.
        map.set_at(2.0, 0.3, CellState::Occupied);
        assert!(f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_some());
        // Within the inflation radius of the path ahead.
        map.set_at(3.0, 0.2, CellState::Occupied);
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_none(),
            "blocked"
        );
    }

    #[test]
    fn a_path_ending_short_of_the_goal_or_no_path_searches() {
        let map = LocalMap::new(0.05, 200);
        let mut f = follow();
        let t0 = Stamp::now();
        let t = t0 + Duration::from_millis(67);
        f.searched(&plan(t0, straight()), [10.0, 0.0]);
        assert!(f.follow(&map, [4.8, 0.0], [10.0, 0.0], t).is_none());
        // The same place, but the path ends at the goal: followed to the end.
        f.searched(&plan(t0, straight()), [5.0, 0.0]);
        assert!(f.follow(&map, [4.8, 0.0], [5.0, 0.0], t).is_some());
        f.searched(
            &Plan::without_path(t0, PlanState::NoPath { reason: "x".into() }),
            [5.0, 0.0],
        );
        assert!(f.follow(&map, [0.0, 0.0], [5.0, 0.0], t).is_none());
        // A period of 0 searches on every scan.
        let mut every = Follow::new(0.0, 0.05, 25, 0.5);
        every.searched(&plan(t0, straight()), [10.0, 0.0]);
        assert!(every.follow(&map, [0.0, 0.0], [10.0, 0.0], t0).is_none());
    }
}
