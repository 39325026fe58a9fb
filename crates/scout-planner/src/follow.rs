//! Between two searches: the robot follows the last plan's path for as long as every new
//! scan leaves it clear with room to spare.
//!
//! A search costs from a fraction of a millisecond to a few (a dead end the robot must go
//! round floods the whole window), and between two scans 67 ms apart the world rarely
//! changes enough to change the answer. So a full search runs at most every
//! `replan_period_s` of scan time while the path holds. In between, the plan is the last
//! path from the robot's place on it onward, checked on the fresh map: no occupied cell
//! within the inflation radius of any cell the path passes, and over its first
//! [`NEAR_M`], the part the robot drives before the next search, within the inflation
//! radius plus the soft band. So the robot follows a path only where it has room; near
//! obstacles, where what the next scan shows decides which way through a gap is safe, every
//! scan is searched as before. Whatever could change the answer searches at once: a new
//! goal, the robot off the path, an obstacle seen on or near the path, or a path that runs
//! short of the goal.
//!
//! A search that found no way is repeated at the same period, not on every scan: an
//! enclosed robot's search floods every cell it can reach, the reactive layers drive it
//! meanwhile, and a way out that opens is found within the period. A robot that has moved
//! [`NO_PATH_MOVED_M`] since, or a new goal, searches at once.

use crate::map::LocalMap;
use scout_types::Stamp;
use scout_types::plan::{Plan, PlanState};
use std::time::Duration;

/// The robot counts as on the path within this many cells of it (as the kept route).
const ON_PATH_CELLS: f64 = 3.5;
/// Over this much of the path from the robot, m, a followed path keeps the soft band
/// clear as well as the inflation radius: the part it drives in the next scans, each of
/// which checks again (1.5 m/s for 0.5 s is 0.75 m).
pub const NEAR_M: f64 = 1.0;
/// The goal may move by this much of its distance (a bearing change of about 1°) before a
/// search takes the new one.
const GOAL_BEARING_TOL_RAD: f64 = 0.02;
/// After a search without a path, a robot that moved this far searches again at once, m.
pub const NO_PATH_MOVED_M: f64 = 0.25;
/// A path whose end lies this close to the goal ends at the goal, m.
const END_AT_GOAL_M: f64 = 1.0;

/// The last searched plan and what it was searched for.
#[derive(Debug, Clone)]
struct Searched {
    at: Stamp,
    goal: [f64; 2],
    /// Where the robot was.
    from: [f64; 2],
    /// Why the search found no path; `None` for a path.
    no_path: Option<String>,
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
    /// The cells closer than the inflation radius to a cell centre, as the half width of
    /// each row: kept clear along the whole path.
    far: Vec<i64>,
    /// The same for the inflation radius plus the soft band: kept clear near the robot.
    near: Vec<i64>,
    last: Option<Searched>,
}

impl Follow {
    /// `period_s` of scan time between searches (0: search on every scan); a followed path
    /// keeps `inflation_m` from every occupied cell centre, and `inflation_m + soft_band_m`
    /// over its first [`NEAR_M`].
    pub fn new(
        period_s: f64,
        cell: f64,
        (inflation_m, soft_band_m): (f64, f64),
        carrot_m: f64,
    ) -> Self {
        Self {
            period: Duration::try_from_secs_f64(period_s).unwrap_or(Duration::ZERO),
            cell,
            carrot_m,
            far: disc(inflation_m / cell),
            near: disc((inflation_m + soft_band_m.max(0.0)) / cell),
            last: None,
        }
    }

    /// Forgets the last search: the next plan searches.
    pub fn forget(&mut self) {
        self.last = None;
    }

    /// Remembers the plan a search made for `goal` with the robot at `from`: a path to
    /// follow, or the reason there was none.
    pub fn searched(&mut self, plan: &Plan, goal: [f64; 2], from: [f64; 2]) {
        let no_path = match &plan.state {
            PlanState::Ok if plan.path.len() >= 2 => None,
            PlanState::NoPath { reason } => Some(reason.clone()),
            _ => {
                self.last = None;
                return;
            }
        };
        self.last = Some(Searched {
            at: plan.stamp,
            goal,
            from,
            no_path,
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
        // A goal beyond the window matters by its direction, one inside it by its cell: a
        // fix that moves a goal 100 m away by half a metre changes nothing worth a search.
        let moved = (goal[0] - last.goal[0]).hypot(goal[1] - last.goal[1]);
        let distance = (goal[0] - at[0]).hypot(goal[1] - at[1]);
        if moved > cell.max(GOAL_BEARING_TOL_RAD * distance) || moved.is_nan() {
            return None;
        }
        if let Some(reason) = &last.no_path {
            let moved = (at[0] - last.from[0]).hypot(at[1] - last.from[1]);
            return (moved <= NO_PATH_MOVED_M).then(|| {
                Plan::without_path(
                    stamp,
                    PlanState::NoPath {
                        reason: reason.clone(),
                    },
                )
            });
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
        let near = |a: [f64; 2], b: [f64; 2]| segment_clear(map, &self.near, a, b);
        let mut along = 0.0;
        for w in path.windows(2) {
            let disc = if along < NEAR_M {
                &self.near
            } else {
                &self.far
            };
            if !segment_clear(map, disc, w[0], w[1]) {
                return None;
            }
            along += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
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
        while k > 1 && !near(at, path[k]) {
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

/// The cells whose centres lie closer than `r_cells` to a cell's centre, as the half width
/// of each row from dy = −r to r (−1 for a row with none).
fn disc(r_cells: f64) -> Vec<i64> {
    let r_cells = if r_cells.is_finite() {
        r_cells.clamp(0.0, 1000.0)
    } else {
        0.0
    };
    let r = r_cells.ceil() as i64;
    let r2 = r_cells * r_cells;
    (-r..=r)
        .map(|dy| {
            (0..=r)
                .take_while(|dx| ((dx * dx + dy * dy) as f64) < r2)
                .last()
                .unwrap_or(-1)
        })
        .collect()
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

/// Whether every cell the straight line from `a` to `b` passes keeps the clearance (the
/// rows of `disc`) from every occupied cell. The line is sampled every half cell, which
/// visits each cell it crosses but for corners it merely touches.
fn segment_clear(map: &LocalMap, disc: &[i64], a: [f64; 2], b: [f64; 2]) -> bool {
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
        if map.occupied_in(c, disc) {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::CellState;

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

    /// An inflation of 5 cells at 5 cm and a soft band of 2 more, a 0.2 s period, carrot
    /// 0.5 m.
    fn follow() -> Follow {
        Follow::new(0.2, 0.05, (0.25, 0.1), 0.5)
    }

    #[test]
    fn a_disc_is_its_rows_half_widths_and_finds_what_lies_in_it() {
        assert_eq!(disc(2.0), [-1, 1, 1, 1, -1]);
        assert_eq!(disc(0.0), [-1]);
        let mut map = LocalMap::new(0.05, 40);
        let rows = disc(3.0);
        // Around cell (10, 10): (12, 12) is 2.83 cells off, inside; (13, 10) is 3 off, not.
        map.set_at(13.0 * 0.05 + 0.01, 10.0 * 0.05 + 0.01, CellState::Occupied);
        assert!(!map.occupied_in((10, 10), &rows));
        map.set_at(12.0 * 0.05 + 0.01, 12.0 * 0.05 + 0.01, CellState::Occupied);
        assert!(map.occupied_in((10, 10), &rows));
        // Read across the torus's seam: the same answer as cell by cell.
        map.recentre(1.0, 1.0);
        for gx in 0..40 {
            for gy in 0..40 {
                let by_cell = (-3i64..=3).any(|dy| {
                    let w = rows[(dy + 3) as usize];
                    (-w..=w).any(|dx| {
                        CellState::of(map.log_odds(gx + dx, gy + dy)) == CellState::Occupied
                    })
                });
                assert_eq!(map.occupied_in((gx, gy), &rows), by_cell, "({gx}, {gy})");
            }
        }
    }

    #[test]
    fn follows_the_path_from_the_robot_until_the_period_is_over() {
        let map = LocalMap::new(0.05, 200);
        let mut f = follow();
        let t0 = Stamp::now();
        f.searched(&plan(t0, straight()), [10.0, 0.0], [0.0, 0.0]);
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
        f.searched(&plan(t0, straight()), [10.0, 0.0], [0.0, 0.0]);
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.5], t).is_none(),
            "new goal"
        );
        // 10 m away, a goal that moved by 15 cm (under 1°) is the same goal.
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.15], t).is_some(),
            "same goal"
        );
        assert!(
            f.follow(&map, [1.0, 0.3], [10.0, 0.0], t).is_none(),
            "off the path"
        );
        // Beside the path, farther than the inflation radius but within the soft band:
        // clear beyond the first metre, not within it.
        map.set_at(2.0, 0.3, CellState::Occupied);
        assert!(f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_some());
        map.set_at(0.7, 0.3, CellState::Occupied);
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_none(),
            "no room near"
        );
        map.set_at(0.7, 0.3, CellState::Free);
        assert!(f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_some());
        // Within the inflation radius of the path farther ahead.
        map.set_at(3.0, 0.2, CellState::Occupied);
        assert!(
            f.follow(&map, [0.0, 0.0], [10.0, 0.0], t).is_none(),
            "blocked"
        );
    }

    #[test]
    fn a_path_ending_short_of_the_goal_searches_and_no_path_waits_for_the_period() {
        let map = LocalMap::new(0.05, 200);
        let mut f = follow();
        let t0 = Stamp::now();
        let t = t0 + Duration::from_millis(67);
        f.searched(&plan(t0, straight()), [10.0, 0.0], [0.0, 0.0]);
        assert!(f.follow(&map, [4.8, 0.0], [10.0, 0.0], t).is_none());
        // The same place, but the path ends at the goal: followed to the end.
        f.searched(&plan(t0, straight()), [5.0, 0.0], [0.0, 0.0]);
        assert!(f.follow(&map, [4.8, 0.0], [5.0, 0.0], t).is_some());
        // No path: the same answer until the period is over, or the robot has moved, or
        // the goal.
        let enclosed = PlanState::NoPath {
            reason: "enclosed".into(),
        };
        f.searched(
            &Plan::without_path(t0, enclosed.clone()),
            [5.0, 0.0],
            [0.0, 0.0],
        );
        let again = f
            .follow(&map, [0.1, 0.0], [5.0, 0.0], t)
            .expect("within the period");
        assert_eq!(
            (again.state, again.stamp, again.path.len()),
            (enclosed, t, 0)
        );
        assert!(f.follow(&map, [0.3, 0.0], [5.0, 0.0], t).is_none(), "moved");
        assert!(
            f.follow(&map, [0.0, 0.0], [5.0, 1.0], t).is_none(),
            "new goal"
        );
        let later = t0 + Duration::from_millis(200);
        assert!(
            f.follow(&map, [0.0, 0.0], [5.0, 0.0], later).is_none(),
            "period over"
        );
        // No goal: nothing to keep.
        f.searched(
            &Plan::without_path(t0, PlanState::NoGoal),
            [5.0, 0.0],
            [0.0, 0.0],
        );
        assert!(f.follow(&map, [0.0, 0.0], [5.0, 0.0], t).is_none());
        // A period of 0 searches on every scan.
        let mut every = Follow::new(0.0, 0.05, (0.25, 0.1), 0.5);
        every.searched(&plan(t0, straight()), [10.0, 0.0], [0.0, 0.0]);
        assert!(every.follow(&map, [0.0, 0.0], [10.0, 0.0], t0).is_none());
    }
}
