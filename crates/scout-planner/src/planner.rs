//! The planner's facade: the map, the cost grid and the search behind `observe` and `plan`.

use crate::costmap::{CostGrid, CostParams};
use crate::follow::Follow;
use crate::map::{LocalMap, MAX_COORD_M};
use crate::search::{LineCost, Outcome, Search};
use scout_types::config::PlannerParams;
use scout_types::config::RobotParams;
use scout_types::plan::{MapImage, OdomPose, Plan, PlanState};
use scout_types::{Scan, Stamp};

/// A kept route's end may lie this far inside the window's border (or from the goal), m.
const ROUTE_END_SLACK_M: f64 = 1.0;
/// How far beyond the search window, toward the goal, a way out must be clear of known
/// walls, m.
const EXIT_LOOK_M: f64 = 3.0;
/// A goal whose own cell is lethal (next to a wall) counts as reached this close, m.
const LETHAL_GOAL_TOL_M: f64 = 0.5;

/// The local planner: a rolling map built from every scan, and a search on it.
#[derive(Debug, Clone)]
pub struct Planner {
    params: PlannerParams,
    laser: [f64; 2],
    inflation_m: f64,
    map: LocalMap,
    grid: CostGrid,
    search: Search,
    /// Scratch: the raw path in window cells, start first.
    cells: Vec<(usize, usize)>,
    /// Scratch: the thinned path in window cells.
    thinned: Vec<(usize, usize)>,
    /// The last plan's raw path (cell centres, odometry frame): the route the robot is on.
    route: Vec<[f64; 2]>,
    /// Window cells on or beside `route`, which the search prefers (see `mark_route`).
    prefer: Vec<bool>,
    /// The cells set in `prefer`, to clear them cheaply.
    marked: Vec<usize>,
    /// When to search, and the plan between searches.
    follow: Follow,
    /// Whether the last plan followed the last path instead of searching.
    followed: bool,
    /// The leg's line of the plan being made (line tracking), which the search keeps near.
    line: Option<LineCost>,
}

impl Planner {
    /// A planner with an unknown map. Parameters that do not check are replaced by the
    /// defaults (the config layer reports them).
    pub fn new(params: &PlannerParams, robot: &RobotParams) -> Self {
        let params = params.or_default();
        let cell = params.cell_m;
        let n_map = (params.map_size_m / cell).round() as usize;
        let n_search = ((params.search_size_m / cell).round() as usize).min(n_map);
        let half_width = if robot.width_m.is_finite() && robot.width_m > 0.0 {
            robot.width_m / 2.0
        } else {
            RobotParams::default().width_m / 2.0
        };
        let inflation_m = (half_width + params.inflation_margin_m).max(0.0);
        let finite_or_zero = |v: f64| if v.is_finite() { v } else { 0.0 };
        let grid = CostGrid::new(
            n_search,
            cell,
            CostParams {
                lethal_m: inflation_m,
                soft_band_m: params.soft_band_m,
                soft_cost: params.soft_cost,
                unknown_cost: params.unknown_cost,
            },
        );
        let n_search = grid.side();
        let follow = Follow::new(
            params.replan_period_s,
            cell,
            (inflation_m, params.soft_band_m),
            params.carrot_m,
        );
        Self {
            laser: [
                finite_or_zero(robot.laser_x_m),
                finite_or_zero(robot.laser_y_m),
            ],
            inflation_m,
            map: LocalMap::new(cell, n_map),
            grid,
            search: Search::new(n_search),
            cells: Vec::with_capacity(4 * n_search),
            thinned: Vec::with_capacity(4 * n_search),
            route: Vec::with_capacity(4 * n_search),
            prefer: vec![false; n_search * n_search],
            marked: Vec::with_capacity(40 * n_search),
            follow,
            followed: false,
            line: None,
            params,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// The inflation radius, m: the robot's half width plus the margin.
    pub fn inflation_m(&self) -> f64 {
        self.inflation_m
    }

    /// The rolling map.
    pub fn map(&self) -> &LocalMap {
        &self.map
    }

    /// The rolling map, for tests and tools that draw worlds into it.
    pub fn map_mut(&mut self) -> &mut LocalMap {
        &mut self.map
    }

    /// Cells the last plan's search expanded (0 when it followed the last path).
    pub fn expanded(&self) -> usize {
        if self.followed {
            0
        } else {
            self.search.expanded
        }
    }

    /// Whether the last plan followed the last searched path instead of searching.
    pub fn followed(&self) -> bool {
        self.followed
    }

    /// The cost grid of the last plan.
    pub fn grid(&self) -> &CostGrid {
        &self.grid
    }

    /// Takes a scan taken with the robot at `pose` (odometry frame): hits mark cells occupied,
    /// the free space along each beam clears cells, a beam without echo clears to max range.
    /// A pose that is not finite or absurdly far is ignored.
    pub fn observe(&mut self, scan: &Scan, pose: OdomPose) {
        if !usable(pose) {
            return;
        }
        self.map.recentre(pose.x, pose.y);
        let (s, c) = pose.theta.sin_cos();
        let laser = [
            pose.x + c * self.laser[0] - s * self.laser[1],
            pose.y + s * self.laser[0] + c * self.laser[1],
        ];
        // Beams stay inside the map: it is centred on the robot.
        let clear_max = 0.5 * self.map.side() as f64 * self.map.cell() - 2.0 * self.map.cell();
        self.map.take_scan(scan, laser, pose.theta, clear_max);
    }

    /// Marks a disc of the map lethal for good (a stall's spot, which the scanner looks over):
    /// see [`LocalMap::mark_lethal_disc`](crate::map::LocalMap::mark_lethal_disc).
    pub fn mark_lethal_disc(&mut self, centre: [f64; 2], radius: f64) {
        self.map.mark_lethal_disc(centre, radius);
    }

    /// Plans from `pose` to the goal `goal_rel` rad (robot frame) and `goal_dist` m away.
    pub fn plan(&mut self, pose: OdomPose, goal_rel: f64, goal_dist: f64, stamp: Stamp) -> Plan {
        if !(goal_rel.is_finite() && goal_dist.is_finite() && goal_dist >= 0.0) {
            return Plan::without_path(stamp, PlanState::NoGoal);
        }
        let bearing = pose.theta + goal_rel;
        let dist = goal_dist.min(MAX_COORD_M);
        let goal = [pose.x + dist * bearing.cos(), pose.y + dist * bearing.sin()];
        self.plan_to(pose, goal, stamp)
    }

    /// Plans from `pose` to the goal at `goal_xy` in the odometry frame (as the arbiter's
    /// `DeadReckoning` gives it): follows the last path while it holds (see
    /// [`crate::follow`]), else searches.
    pub fn plan_to(&mut self, pose: OdomPose, goal_xy: [f64; 2], stamp: Stamp) -> Plan {
        self.plan_along(pose, goal_xy, None, stamp)
    }

    /// [`Planner::plan_to`] with line tracking: the search also pays `line`'s cost per metre
    /// (see [`LineCost`]), so the path keeps to the leg's line, goes round an obstacle on it
    /// and rejoins it after; the goal is the leg's waypoint. `None`: as `plan_to`.
    pub fn plan_along(
        &mut self,
        pose: OdomPose,
        goal_xy: [f64; 2],
        line: Option<LineCost>,
        stamp: Stamp,
    ) -> Plan {
        self.line = line;
        self.followed = false;
        if !(goal_xy[0].is_finite() && goal_xy[1].is_finite()) {
            self.follow.forget();
            return Plan::without_path(stamp, PlanState::NoGoal);
        }
        if usable(pose) {
            self.map.recentre(pose.x, pose.y);
            if let Some(plan) = self
                .follow
                .follow(&self.map, [pose.x, pose.y], goal_xy, stamp)
            {
                self.followed = true;
                return plan;
            }
        }
        let plan = self.search(pose, goal_xy, stamp);
        self.follow.searched(&plan, goal_xy, [pose.x, pose.y]);
        plan
    }

    /// Searches a plan from `pose` to `goal_xy` on the map as it is.
    fn search(&mut self, pose: OdomPose, goal_xy: [f64; 2], stamp: Stamp) -> Plan {
        if !usable(pose) {
            return no_path(
                stamp,
                "the robot's pose is not finite or out of range".into(),
            );
        }
        // A goal absurdly far keeps its direction, at a distance the grid can take.
        let (dx, dy) = (goal_xy[0] - pose.x, goal_xy[1] - pose.y);
        let far = dx.hypot(dy) / MAX_COORD_M;
        let goal_xy = if far > 1.0 {
            [pose.x + dx / far, pose.y + dy / far]
        } else {
            goal_xy
        };
        let Some(centre) = self.map.index_of(pose.x, pose.y) else {
            return no_path(stamp, "the robot's pose is out of range".into());
        };
        self.grid.build(&self.map, centre);
        let Some(start) = self.grid.cell_of([pose.x, pose.y]) else {
            return no_path(stamp, "the robot is outside its own search window".into());
        };
        let goal = self.grid.to_grid(goal_xy);
        let goal_tol = if self.grid.lethal_at(goal_xy) {
            LETHAL_GOAL_TOL_M / self.grid.cell()
        } else {
            0.75
        };
        self.mark_route();
        let (map, grid, r) = (&self.map, &self.grid, self.inflation_m);
        // Leaving the window costs the straight distance to the goal, as if nothing stood in
        // the way; where the map knows a wall just beyond the border (a dead end's far side
        // 5 m away), that way out is not taken.
        let exit_ok = |x: usize, y: usize| {
            let from = grid.centre(x, y);
            let (dx, dy) = (goal_xy[0] - from[0], goal_xy[1] - from[1]);
            let d = dx.hypot(dy);
            if d.is_nan() || d <= 0.0 {
                return true;
            }
            let steps = (EXIT_LOOK_M.min(d) / grid.cell()) as usize;
            (1..=steps).all(|k| {
                let t = k as f64 * grid.cell() / d;
                let (x, y) = (from[0] + t * dx, from[1] + t * dy);
                // Any echo counts here, not only a confirmed wall (a wall's corner seen from
                // afar is often a cell or two with one hit each), and the line must pass an
                // echo by the robot's inflation radius, as a path would.
                [(0.0, 0.0), (r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r)]
                    .iter()
                    .all(|&(ox, oy)| map.log_odds_at(x + ox, y + oy) <= 0)
            })
        };
        let outcome = self.search.run(
            grid,
            start,
            (goal, goal_tol),
            self.params.max_expansions as usize,
            (&self.prefer, 1.0 - self.params.route_preference as f32),
            self.line.as_ref(),
            exit_ok,
        );
        let (end, cost) = match outcome {
            Outcome::Found { end, cost } => (end, cost),
            Outcome::Enclosed { searched } => {
                return no_path(
                    stamp,
                    format!(
                        "enclosed: no free or unknown cell leads toward the goal \
                         ({searched} cells searched)"
                    ),
                );
            }
            Outcome::Wedged => {
                return no_path(
                    stamp,
                    format!(
                        "wedged: the robot stands within {:.2} m of obstacles on every side",
                        self.inflation_m
                    ),
                );
            }
            Outcome::Budget { searched } => {
                return no_path(
                    stamp,
                    format!("search budget spent ({searched} cells) before reaching the goal"),
                );
            }
        };
        self.trace_back(end);
        let mut cost = cost;
        if let Some(kept) = self.kept_route_cost([pose.x, pose.y], goal_xy)
            && kept <= cost * (1.0 + self.params.route_preference)
        {
            // The route the robot is on is still free and not clearly dearer: stay on it.
            cost = kept;
            self.cells_from_route([pose.x, pose.y]);
        } else {
            self.route.clear();
            self.route
                .extend(self.cells.iter().map(|&(x, y)| self.grid.centre(x, y)));
        }
        let mut thinned = std::mem::take(&mut self.thinned);
        thinned.clear();
        self.thin(&mut thinned);
        let carrot = self.carrot(&thinned);
        let plan = Plan {
            stamp,
            state: PlanState::Ok,
            path: thinned
                .iter()
                .map(|&(x, y)| self.grid.centre(x, y))
                .collect(),
            carrot: Some(self.grid.centre(carrot.0, carrot.1)),
            cost,
        };
        self.thinned = thinned;
        plan
    }

    /// The cost of going on along the last route from its point nearest `at`: what its cells
    /// cost now (with their line cost, as the search counts it), and the straight distance to the goal from where it leaves the window (or
    /// ends). `None` when there is no route, the robot has left it, or a cell of it has
    /// turned lethal.
    fn kept_route_cost(&self, at: [f64; 2], goal: [f64; 2]) -> Option<f64> {
        let k = self.nearest_on_route(at)?;
        let n = self.grid.side();
        let mut cost = (self.route[k][0] - at[0]).hypot(self.route[k][1] - at[1]);
        let mut last = self.route[k];
        let mut last_c = None::<f32>;
        let mut left_window = false;
        for &p in &self.route[k..] {
            let Some((x, y)) = self.grid.cell_of(p) else {
                left_window = true;
                break;
            };
            let c = self.grid.cost(y * n + x);
            if c.is_infinite() {
                return None;
            }
            let c = c + self.line.as_ref().map_or(0.0, |l| l.per_m(p));
            let len = (p[0] - last[0]).hypot(p[1] - last[1]);
            cost += len * f64::from(0.5 * (c + last_c.unwrap_or(c)));
            last = p;
            last_c = Some(c);
        }
        // A route that ended at the window's border of its time ends inside the window now
        // that the robot has moved on; kept for as long as its end lies near the border (or
        // at the goal), after that a new search carries it on.
        let to_goal = (goal[0] - last[0]).hypot(goal[1] - last[1]);
        let (x, y) = self.grid.cell_of(last)?;
        let from_border = x.min(y).min(n - 1 - x).min(n - 1 - y) as f64 * self.grid.cell();
        if !(left_window || from_border <= ROUTE_END_SLACK_M || to_goal <= ROUTE_END_SLACK_M) {
            return None;
        }
        Some(cost + to_goal)
    }

    /// The index of the last route's point nearest `at`, if the robot is still on the route
    /// (within two cells and a half of it).
    fn nearest_on_route(&self, at: [f64; 2]) -> Option<usize> {
        let (k, d) = self
            .route
            .iter()
            .enumerate()
            .map(|(k, p)| (k, (p[0] - at[0]).hypot(p[1] - at[1])))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        (d <= 2.5 * self.grid.cell() + self.params.cell_m).then_some(k)
    }

    /// Fills `self.cells` with the last route from its point nearest `at` (the robot's cell
    /// first), as far as it lies in the window.
    fn cells_from_route(&mut self, at: [f64; 2]) {
        let Some(k) = self.nearest_on_route(at) else {
            return;
        };
        let start = self.cells.first().copied();
        self.cells.clear();
        self.cells.extend(start);
        for &p in &self.route[k..] {
            match self.grid.cell_of(p) {
                Some(c) if self.cells.last() != Some(&c) => self.cells.push(c),
                Some(_) => {}
                None => break,
            }
        }
        self.route.drain(..k);
    }

    /// Marks the window cells on and beside the last route as preferred. Two ways round an
    /// obstacle often cost about the same, and what the robot sees as it moves tips the
    /// cheaper one from side to side; a route that costs a little less because the robot is
    /// on it keeps the plan on one way until the other is clearly better.
    fn mark_route(&mut self) {
        for &i in &self.marked {
            self.prefer[i] = false;
        }
        self.marked.clear();
        if self.params.route_preference <= 0.0 {
            return;
        }
        let n = self.grid.side();
        for &p in &self.route {
            let Some((x, y)) = self.grid.cell_of(p) else {
                continue;
            };
            for (dx, dy) in (-1i64..=1).flat_map(|dx| (-1i64..=1).map(move |dy| (dx, dy))) {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= n as i64 || ny >= n as i64 {
                    continue;
                }
                let i = ny as usize * n + nx as usize;
                if !self.prefer[i] {
                    self.prefer[i] = true;
                    self.marked.push(i);
                }
            }
        }
    }

    /// The map for display: see [`MapImage`] for the encoding.
    pub fn map_image(&self) -> MapImage {
        self.map.image()
    }

    /// Fills `self.cells` with the path from the start to window cell `end`.
    fn trace_back(&mut self, end: usize) {
        let n = self.grid.side();
        self.cells.clear();
        let mut i = end;
        // A parent chain is at most the window's cells long.
        for _ in 0..n * n {
            self.cells.push((i % n, i / n));
            let p = self.search.parent(i);
            if p == i {
                break;
            }
            i = p;
        }
        self.cells.reverse();
    }

    /// The squared distance a straight line of this path may not go below: the inflation
    /// radius, or the start's own clearance when the robot stands inside it.
    fn floor(&self) -> u16 {
        let (x, y) = self.cells.first().copied().unwrap_or((0, 0));
        self.grid.lethal_d().min(self.grid.dist(x, y))
    }

    /// Thins the raw path: from each kept point, the next is the farthest one within the
    /// spacing whose straight line from it crosses no lethal cell, so the thinned path cuts
    /// no corner the raw path went round.
    fn thin(&self, out: &mut Vec<(usize, usize)>) {
        let floor = self.floor();
        let spacing = self.params.path_spacing_m / self.grid.cell();
        let Some(&first) = self.cells.first() else {
            return;
        };
        out.push(first);
        let mut last = 0;
        let mut arc = 0.0;
        for j in 1..self.cells.len() {
            let (a, b) = (self.cells[j - 1], self.cells[j]);
            let step =
                (((a.0 as f64 - b.0 as f64).powi(2)) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt();
            arc += step;
            if j - 1 > last
                && (arc > spacing + 1e-9 || !self.grid.segment_clear(self.cells[last], b, floor))
            {
                last = j - 1;
                out.push(a);
                arc = step;
            }
        }
        if let Some(&end) = self.cells.last()
            && self.cells.len() > 1
        {
            out.push(end);
        }
    }

    /// The first path point at least the carrot distance along the path (or the last), moved
    /// back along the path while the straight line from the start to it is not clear.
    fn carrot(&self, path: &[(usize, usize)]) -> (usize, usize) {
        let want = self.params.carrot_m / self.grid.cell();
        let mut arc = 0.0;
        let mut k = path.len().saturating_sub(1);
        for j in 1..path.len() {
            let (a, b) = (path[j - 1], path[j]);
            arc += ((a.0 as f64 - b.0 as f64).powi(2) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt();
            if arc >= want {
                k = j;
                break;
            }
        }
        let floor = self.floor();
        while k > 1 && !self.grid.segment_clear(path[0], path[k], floor) {
            k -= 1;
        }
        path.get(k).copied().unwrap_or((0, 0))
    }
}

fn usable(pose: OdomPose) -> bool {
    pose.x.abs() <= MAX_COORD_M && pose.y.abs() <= MAX_COORD_M && pose.theta.is_finite()
}

fn no_path(stamp: Stamp, reason: String) -> Plan {
    Plan::without_path(stamp, PlanState::NoPath { reason })
}
