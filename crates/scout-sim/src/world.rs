//! The simulated world: obstacles, start, goal, the GPS datum; loaded from a TOML world file
//! or a BARN grid file, or built in code (the default world, the generator).

use crate::geo::Datum;
use crate::geom::{Footprint, Obb, Pose, Vec2, point_in_polygon, yaw_from_heading_deg};
use crate::index::{Grid, Prim};
use serde::Deserialize;
use std::path::Path;
use toml::Spanned;

/// One obstacle, as written in the world file.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacle {
    Circle {
        c: Vec2,
        r: f64,
    },
    /// A closed polygon (a box becomes one).
    Polygon {
        points: Vec<Vec2>,
    },
    /// An open polyline without thickness.
    Wall {
        points: Vec<Vec2>,
    },
}

impl Obstacle {
    fn prims(&self, out: &mut Vec<Prim>) {
        match self {
            Obstacle::Circle { c, r } => out.push(Prim::Circle { c: *c, r: *r }),
            Obstacle::Polygon { points } => {
                for (i, a) in points.iter().enumerate() {
                    let b = points[(i + 1) % points.len()];
                    out.push(Prim::Segment { a: *a, b });
                }
            }
            Obstacle::Wall { points } => {
                for w in points.windows(2) {
                    out.push(Prim::Segment { a: w[0], b: w[1] });
                }
            }
        }
    }
}

/// Where a world came from, for the bench's scoring and the pictures.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    Builtin,
    File(String),
    /// A BARN grid (index from the file name `world_<i>.txt`, if it has one).
    Barn {
        index: Option<u32>,
    },
    Generated {
        seed: u64,
        index: usize,
    },
}

/// A world ready to simulate.
#[derive(Debug, Clone)]
pub struct World {
    pub name: String,
    pub origin: Origin,
    pub datum: Datum,
    pub start: Pose,
    pub goal: Vec2,
    /// The run counts as reached when the robot's centre comes within this of the goal, m.
    pub goal_radius: f64,
    pub obstacles: Vec<Obstacle>,
    /// For BARN and generated worlds: the reference path length (A* on the grid), m.
    pub reference_path_m: Option<f64>,
    grid: Grid,
}

/// Why a world could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// Bad TOML or a bad value; `line` is 1-based.
    #[error("{path}:{line}: {message}")]
    Invalid {
        path: String,
        line: usize,
        message: String,
    },
    /// A BARN grid file of the wrong shape.
    #[error("{path}:{line}: {message}")]
    BadGrid {
        path: String,
        line: usize,
        message: String,
    },
}

/// Goal radius of a TOML world without `goal_radius`, m: the stack stops within
/// `gps.arrival_radius_m` (1.5 m) of where its GPS says the goal is, and a receiver is off by a
/// metre or two.
pub const DEFAULT_GOAL_RADIUS_M: f64 = 3.0;

/// The default world's file, embedded in the binary.
pub const DEFAULT_WORLD_TOML: &str = include_str!("../worlds/default.toml");

impl World {
    /// Builds a world (and its ray-cast index) from its parts.
    pub fn new(
        name: impl Into<String>,
        origin: Origin,
        datum: Datum,
        start: Pose,
        goal: Vec2,
        goal_radius: f64,
        obstacles: Vec<Obstacle>,
    ) -> Self {
        Self::with_cell(
            name,
            origin,
            datum,
            start,
            goal,
            goal_radius,
            obstacles,
            0.25,
            Vec2::default(),
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn with_cell(
        name: impl Into<String>,
        origin: Origin,
        datum: Datum,
        start: Pose,
        goal: Vec2,
        goal_radius: f64,
        obstacles: Vec<Obstacle>,
        cell: f64,
        align: Vec2,
    ) -> Self {
        let mut prims = Vec::new();
        for o in &obstacles {
            o.prims(&mut prims);
        }
        let grid = Grid::build(&prims, cell, align);
        Self {
            name: name.into(),
            origin,
            datum,
            start,
            goal,
            goal_radius,
            obstacles,
            reference_path_m: None,
            grid,
        }
    }

    /// The default world (an open field with scattered obstacles and a wall with a gap).
    pub fn default_world() -> Self {
        // The embedded file is checked by a unit test; a failure here is a build defect.
        match Self::from_toml(DEFAULT_WORLD_TOML, "<default world>") {
            Ok(w) => w,
            Err(e) => {
                tracing::error!("embedded default world is invalid: {e}");
                Self::new(
                    "empty",
                    Origin::Builtin,
                    Datum::new(51.0, 7.0),
                    Pose::new(0.0, 0.0, yaw_from_heading_deg(0.0)),
                    Vec2::new(0.0, 40.0),
                    2.0,
                    Vec::new(),
                )
            }
        }
        .with_origin(Origin::Builtin)
    }

    fn with_origin(mut self, origin: Origin) -> Self {
        self.origin = origin;
        self
    }

    /// Loads a world file: TOML (`.toml`) or a BARN grid (anything else made of `#`/`.` lines).
    pub fn load(path: &Path) -> Result<Self, WorldError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| WorldError::Io {
            path: name.clone(),
            message: e.to_string(),
        })?;
        let is_toml = path.extension().is_some_and(|e| e == "toml");
        if is_toml {
            Ok(Self::from_toml(&text, &name)?.with_origin(Origin::File(name)))
        } else {
            let index = path
                .file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| s.strip_prefix("world_"))
                .and_then(|s| s.parse().ok());
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("barn")
                .to_owned();
            Self::from_barn_grid(&text, &name, &stem, index)
        }
    }

    /// Parses a TOML world (see `docs/simulator.md`). `path` names the source in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, WorldError> {
        let invalid = |span: Option<std::ops::Range<usize>>, message: String| WorldError::Invalid {
            path: path.to_owned(),
            line: span.map_or(1, |s| line_of(text, s.start)),
            message,
        };
        let file: WorldFile =
            toml::from_str(text).map_err(|e| invalid(e.span(), e.message().to_owned()))?;
        let datum_lat = file.datum.as_ref().map_or(51.0, |d| d.get_ref().lat);
        let datum_lon = file.datum.as_ref().map_or(7.0, |d| d.get_ref().lon);
        if let Some(d) = &file.datum
            && (!(-89.0..=89.0).contains(&datum_lat) || !(-180.0..=180.0).contains(&datum_lon))
        {
            return Err(invalid(
                Some(d.span()),
                format!(
                    "datum {datum_lat}, {datum_lon} is not a valid WGS84 position (|lat| ≤ 89)"
                ),
            ));
        }
        file.check_numbers().map_err(|(span, m)| invalid(span, m))?;
        let datum = Datum::new(datum_lat, datum_lon);
        let start = file.start.as_ref().map_or(
            StartSpec {
                x: 0.0,
                y: 0.0,
                heading_deg: 0.0,
            },
            |s| *s.get_ref(),
        );
        let goal_span = file.goal.span();
        let g = file.goal.get_ref();
        let goal = match (g.x, g.y, g.lat, g.lon) {
            (Some(x), Some(y), None, None) => Vec2::new(x, y),
            (None, None, Some(lat), Some(lon)) => {
                if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                    return Err(invalid(
                        Some(goal_span),
                        format!("goal {lat}, {lon} is not a valid WGS84 position"),
                    ));
                }
                datum.to_local(lat, lon)
            }
            _ => {
                return Err(invalid(
                    Some(goal_span),
                    "goal needs either x and y (metres) or lat and lon (degrees)".into(),
                ));
            }
        };
        let mut obstacles = Vec::new();
        let mut spans = Vec::new();
        for c in &file.circle {
            let v = c.get_ref();
            if !(v.r > 0.0 && v.r.is_finite() && v.x.is_finite() && v.y.is_finite()) {
                return Err(invalid(
                    Some(c.span()),
                    format!("circle radius must be positive, got {}", v.r),
                ));
            }
            obstacles.push(Obstacle::Circle {
                c: Vec2::new(v.x, v.y),
                r: v.r,
            });
            spans.push(c.span());
        }
        for b in &file.r#box {
            let v = b.get_ref();
            if !(v.w > 0.0 && v.h > 0.0 && v.w.is_finite() && v.h.is_finite()) {
                return Err(invalid(
                    Some(b.span()),
                    format!("box needs w > 0 and h > 0, got w = {}, h = {}", v.w, v.h),
                ));
            }
            let yaw = v.yaw_deg.to_radians();
            let (s, c) = yaw.sin_cos();
            let (hw, hh) = (v.w / 2.0, v.h / 2.0);
            let points = [(hw, hh), (-hw, hh), (-hw, -hh), (hw, -hh)]
                .map(|(x, y)| Vec2::new(v.x, v.y) + Vec2::new(x, y).rotate_sc(s, c))
                .to_vec();
            obstacles.push(Obstacle::Polygon { points });
            spans.push(b.span());
        }
        for p in &file.polygon {
            let v = p.get_ref();
            if v.thickness.is_some() {
                return Err(invalid(
                    Some(p.span()),
                    "a polygon has no thickness (walls do)".into(),
                ));
            }
            if v.points.len() < 3 {
                return Err(invalid(
                    Some(p.span()),
                    format!("a polygon needs at least 3 points, got {}", v.points.len()),
                ));
            }
            obstacles.push(Obstacle::Polygon {
                points: v.points.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
            });
            spans.push(p.span());
        }
        for w in &file.wall {
            let v = w.get_ref();
            if v.points.len() < 2 {
                return Err(invalid(
                    Some(w.span()),
                    format!("a wall needs at least 2 points, got {}", v.points.len()),
                ));
            }
            let points: Vec<Vec2> = v.points.iter().map(|p| Vec2::new(p[0], p[1])).collect();
            match v.thickness {
                None | Some(0.0) => {
                    obstacles.push(Obstacle::Wall { points });
                    spans.push(w.span());
                }
                Some(t) if t > 0.0 && t.is_finite() => {
                    // One box per segment, each extended by half the thickness so the joints
                    // have no notches.
                    for seg in points.windows(2) {
                        let (a, b) = (seg[0], seg[1]);
                        let len = a.dist(b);
                        if len == 0.0 {
                            continue;
                        }
                        let u = (b - a) * (1.0 / len);
                        let n = Vec2::new(-u.y, u.x) * (t / 2.0);
                        let (a, b) = (a - u * (t / 2.0), b + u * (t / 2.0));
                        obstacles.push(Obstacle::Polygon {
                            points: vec![a - n, b - n, b + n, a + n],
                        });
                        spans.push(w.span());
                    }
                }
                Some(t) => {
                    return Err(invalid(
                        Some(w.span()),
                        format!("wall thickness must be 0 or more, got {t}"),
                    ));
                }
            }
        }
        let goal_radius = file.goal_radius.unwrap_or(DEFAULT_GOAL_RADIUS_M);
        if !(goal_radius > 0.0 && goal_radius.is_finite()) {
            return Err(invalid(
                None,
                format!("goal_radius must be positive, got {goal_radius}"),
            ));
        }
        let world = Self::new(
            file.name.clone().unwrap_or_else(|| "unnamed".into()),
            Origin::File(path.to_owned()),
            datum,
            Pose::new(start.x, start.y, yaw_from_heading_deg(start.heading_deg)),
            goal,
            goal_radius,
            obstacles,
        );
        // The start must be free for a robot of the default size; the real footprint is
        // checked again when the simulation starts.
        let fp = Footprint::from_config(&scout_types::config::RobotParams::default());
        if let Some(i) = world.first_collision(&fp.at(&world.start)) {
            return Err(invalid(
                spans
                    .get(i)
                    .cloned()
                    .or(file.start.as_ref().map(|s| s.span())),
                "the robot's start position overlaps this obstacle".into(),
            ));
        }
        Ok(world)
    }

    /// Parses a BARN grid file (64 lines × 30 of `#`/`.`, top line = largest y; see
    /// `docs/simulator.md` and `../shared/fixtures/barn/README.md`).
    pub fn from_barn_grid(
        text: &str,
        path: &str,
        name: &str,
        index: Option<u32>,
    ) -> Result<Self, WorldError> {
        let bad = |line: usize, message: String| WorldError::BadGrid {
            path: path.to_owned(),
            line,
            message,
        };
        let lines: Vec<&str> = text
            .lines()
            .map(str::trim_end)
            .filter(|l| !l.is_empty())
            .collect();
        if lines.len() != BARN_ROWS {
            return Err(bad(
                lines.len().min(BARN_ROWS) + 1,
                format!(
                    "a BARN grid has {BARN_ROWS} lines of {BARN_COLS} characters, this has {} lines",
                    lines.len()
                ),
            ));
        }
        let mut occ = vec![false; BARN_ROWS * BARN_COLS];
        for (k, l) in lines.iter().enumerate() {
            if l.chars().count() != BARN_COLS {
                return Err(bad(
                    k + 1,
                    format!("expected {BARN_COLS} characters, got {}", l.chars().count()),
                ));
            }
            let j = BARN_ROWS - 1 - k;
            for (i, ch) in l.chars().enumerate() {
                match ch {
                    '#' => occ[j * BARN_COLS + i] = true,
                    '.' => {}
                    other => {
                        return Err(bad(
                            k + 1,
                            format!("column {}: expected '#' or '.', got {other:?}", i + 1),
                        ));
                    }
                }
            }
        }
        Ok(Self::barn_from_cells(name, Origin::Barn { index }, &occ))
    }

    /// A BARN-layout world from its 30 × 64 occupancy (row-major, row 0 = smallest y).
    pub(crate) fn barn_from_cells(name: &str, origin: Origin, occ: &[bool]) -> Self {
        let obstacles = occ
            .iter()
            .enumerate()
            .filter(|(_, o)| **o)
            .map(|(k, _)| {
                let (i, j) = (k % BARN_COLS, k / BARN_COLS);
                Obstacle::Circle {
                    c: barn_cell_centre(i, j),
                    r: BARN_CELL / 2.0,
                }
            })
            .collect();
        let mut w = Self::with_cell(
            name,
            origin,
            Datum::new(51.0, 7.0),
            Pose::new(BARN_START.x, BARN_START.y, yaw_from_heading_deg(0.0)),
            BARN_GOAL,
            1.0,
            obstacles,
            BARN_CELL,
            Vec2::new(BARN_X0, 0.0),
        );
        w.reference_path_m = crate::generate::reference_path(occ);
        w
    }

    /// Whether the rectangle touches any obstacle.
    pub fn collides(&self, obb: &Obb) -> bool {
        let mut hit = false;
        self.grid
            .near(obb.centre, obb.radius(), |p| hit = hit || p.hits(obb));
        hit || self.inside_polygon(obb)
    }

    /// The index of the first obstacle the rectangle touches (slow; for error messages).
    fn first_collision(&self, obb: &Obb) -> Option<usize> {
        self.obstacles.iter().position(|o| {
            let mut prims = Vec::new();
            o.prims(&mut prims);
            prims.iter().any(|p| p.hits(obb))
                || matches!(o, Obstacle::Polygon { points } if point_in_polygon(obb.centre, points))
        })
    }

    fn inside_polygon(&self, obb: &Obb) -> bool {
        // Edges are tested above; this catches a footprint wholly inside a polygon.
        self.obstacles.iter().any(|o| match o {
            Obstacle::Polygon { points } => point_in_polygon(obb.centre, points),
            _ => false,
        })
    }

    /// Distance from the rectangle to the nearest obstacle, looking no farther than `cap`.
    pub fn clearance(&self, obb: &Obb, cap: f64) -> f64 {
        let mut d = cap;
        self.grid
            .near(obb.centre, obb.radius() + cap, |p| d = d.min(p.dist(obb)));
        if self.inside_polygon(obb) { 0.0 } else { d }
    }

    /// First hit along a ray, within `max_range`.
    #[inline]
    pub fn ray(&self, o: Vec2, d: Vec2, max_range: f64) -> Option<f64> {
        self.grid.ray(o, d, max_range)
    }

    /// A fan of rays from one origin (a laser scan): see [`Grid::fan`].
    pub fn fan(
        &self,
        o: Vec2,
        a0: f64,
        step: f64,
        n: usize,
        max_range: f64,
        out: &mut Vec<Option<f64>>,
    ) {
        self.grid.fan(o, a0, step, n, max_range, out);
    }

    /// Bounding box of obstacles, start and goal, for pictures: (min, max).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let mut lo = self.start.pos();
        let mut hi = lo;
        let mut add = |p: Vec2, r: f64| {
            lo = Vec2::new(lo.x.min(p.x - r), lo.y.min(p.y - r));
            hi = Vec2::new(hi.x.max(p.x + r), hi.y.max(p.y + r));
        };
        add(self.goal, self.goal_radius);
        for o in &self.obstacles {
            match o {
                Obstacle::Circle { c, r } => add(*c, *r),
                Obstacle::Polygon { points } | Obstacle::Wall { points } => {
                    points.iter().for_each(|p| add(*p, 0.0))
                }
            }
        }
        (lo, hi)
    }
}

/// Cell size of BARN grids, m.
pub const BARN_CELL: f64 = 0.15;
/// Columns (x) of a BARN grid.
pub const BARN_COLS: usize = 30;
/// Rows (y) of a BARN grid.
pub const BARN_ROWS: usize = 64;
/// x of the grid's left edge.
pub const BARN_X0: f64 = -4.5;
/// Start of a BARN run (2024+ rule), facing +y.
pub const BARN_START: Vec2 = Vec2::new(-2.25, 3.0);
/// Goal of a BARN run.
pub const BARN_GOAL: Vec2 = Vec2::new(-2.25, 13.0);

/// Centre of BARN cell (column i, row j).
pub fn barn_cell_centre(i: usize, j: usize) -> Vec2 {
    Vec2::new(
        BARN_X0 + BARN_CELL * (i as f64 + 0.5),
        BARN_CELL * (j as f64 + 0.5),
    )
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(offset.min(text.len()))
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

// ---- the file format ------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    name: Option<String>,
    datum: Option<Spanned<DatumSpec>>,
    start: Option<Spanned<StartSpec>>,
    goal: Spanned<GoalSpec>,
    goal_radius: Option<f64>,
    #[serde(default)]
    circle: Vec<Spanned<CircleSpec>>,
    #[serde(default)]
    r#box: Vec<Spanned<BoxSpec>>,
    #[serde(default)]
    polygon: Vec<Spanned<PointsSpec>>,
    #[serde(default)]
    wall: Vec<Spanned<PointsSpec>>,
}

/// Coordinates beyond this are refused, m (a world is a field, not a continent).
const MAX_COORD_M: f64 = 1.0e5;

impl WorldFile {
    /// Every coordinate finite and within ±[`MAX_COORD_M`] (TOML allows `nan` and `inf`).
    fn check_numbers(&self) -> Result<(), (Option<std::ops::Range<usize>>, String)> {
        let ok = |v: f64| v.is_finite() && v.abs() <= MAX_COORD_M;
        let bad = |span: std::ops::Range<usize>, what: &str, v: f64| {
            Err((
                Some(span),
                format!("{what} {v} is not a coordinate within ±{MAX_COORD_M} m"),
            ))
        };
        if let Some(s) = &self.start {
            for v in [s.get_ref().x, s.get_ref().y, s.get_ref().heading_deg] {
                if !ok(v) {
                    return bad(s.span(), "start value", v);
                }
            }
        }
        let g = self.goal.get_ref();
        for v in [g.x, g.y].into_iter().flatten() {
            if !ok(v) {
                return bad(self.goal.span(), "goal value", v);
            }
        }
        for c in &self.circle {
            for v in [c.get_ref().x, c.get_ref().y, c.get_ref().r] {
                if !ok(v) {
                    return bad(c.span(), "circle value", v);
                }
            }
        }
        for b in &self.r#box {
            let v = b.get_ref();
            for x in [v.x, v.y, v.w, v.h, v.yaw_deg] {
                if !ok(x) {
                    return bad(b.span(), "box value", x);
                }
            }
        }
        for p in self.polygon.iter().chain(&self.wall) {
            for x in p
                .get_ref()
                .points
                .iter()
                .flatten()
                .chain(&p.get_ref().thickness)
            {
                if !ok(*x) {
                    return bad(p.span(), "point", *x);
                }
            }
        }
        Ok(())
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DatumSpec {
    lat: f64,
    lon: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartSpec {
    x: f64,
    y: f64,
    #[serde(default)]
    heading_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalSpec {
    x: Option<f64>,
    y: Option<f64>,
    lat: Option<f64>,
    lon: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CircleSpec {
    x: f64,
    y: f64,
    r: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSpec {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
    #[serde(default)]
    yaw_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointsSpec {
    points: Vec<[f64; 2]>,
    /// Walls only: thickness in m (0 or absent: a line).
    thickness: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const MEADOW: &str = r#"
name = "meadow"
datum = { lat = 51.0, lon = 7.0 }
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }   # heading clockwise from north
goal = { x = 0.0, y = 40.0 }                       # or { lat = …, lon = … }
circle = [ { x = 1.0, y = 10.0, r = 0.5 } ]
box = [ { x = -3.0, y = 20.0, w = 4.0, h = 0.3, yaw_deg = 0.0 } ]
polygon = [ { points = [[5.0, 5.0], [6.0, 5.0], [5.5, 7.0]] } ]
"#;

    #[test]
    fn the_issue_example_parses() {
        let w = World::from_toml(MEADOW, "meadow.toml").unwrap();
        assert_eq!(w.name, "meadow");
        assert_eq!(w.obstacles.len(), 3);
        assert_eq!(w.goal, Vec2::new(0.0, 40.0));
        // Facing north: a ray north from (1, 8) hits the circle at y = 9.5.
        let t = w
            .ray(Vec2::new(1.0, 8.0), Vec2::new(0.0, 1.0), 4.0)
            .unwrap();
        assert!((t - 1.5).abs() < 1e-9);
        // The box spans x -5..-1, y 19.85..20.15.
        let t = w
            .ray(Vec2::new(-3.0, 18.0), Vec2::new(0.0, 1.0), 4.0)
            .unwrap();
        assert!((t - 1.85).abs() < 1e-9);
    }

    #[test]
    fn a_goal_in_lat_lon_lands_where_it_should() {
        let text = MEADOW.replace(
            "goal = { x = 0.0, y = 40.0 }",
            "goal = { lat = 51.0003, lon = 7.0 }",
        );
        let w = World::from_toml(&text, "m.toml").unwrap();
        assert!(w.goal.x.abs() < 1e-6);
        assert!((w.goal.y - 33.37).abs() < 0.05, "{:?}", w.goal);
    }

    #[test]
    fn bad_files_name_the_line_and_the_problem() {
        let text = MEADOW.replace("r = 0.5", "r = -0.5");
        let e = World::from_toml(&text, "m.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("m.toml:6: circle radius must be positive"),
            "{e}"
        );
        let text = MEADOW.replace("w = 4.0,", "width = 4.0,");
        let e = World::from_toml(&text, "m.toml").unwrap_err().to_string();
        assert!(e.starts_with("m.toml:7:") && e.contains("width"), "{e}");
        let text = MEADOW.replace("[5.5, 7.0]]", "]");
        let e = World::from_toml(&text, "m.toml").unwrap_err().to_string();
        assert!(
            e.contains("at least 3 points") && e.starts_with("m.toml:8:"),
            "{e}"
        );
        let text = MEADOW.replace("goal = { x = 0.0, y = 40.0 }", "goal = { x = 0.0 }");
        let e = World::from_toml(&text, "m.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("m.toml:5:") && e.contains("lat and lon"),
            "{e}"
        );
        let text = MEADOW.replace("x = 1.0, y = 10.0", "x = 0.0, y = 0.3");
        let e = World::from_toml(&text, "m.toml").unwrap_err().to_string();
        assert!(e.starts_with("m.toml:6:") && e.contains("start"), "{e}");
        let e = World::from_toml("goal = [", "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.toml:1:"), "{e}");
    }

    #[test]
    fn the_default_world_is_valid_and_its_goal_is_40_to_60_m_away() {
        let w = World::default_world();
        assert_eq!(w.origin, Origin::Builtin);
        let d = w.goal.dist(w.start.pos());
        assert!((40.0..=60.0).contains(&d), "{d}");
        assert!(
            w.obstacles
                .iter()
                .any(|o| matches!(o, Obstacle::Wall { .. }))
        );
    }

    #[test]
    fn every_shipped_world_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/worlds");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            World::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
        assert!(n >= 3, "{n} worlds in {}", dir.display());
    }

    proptest::proptest! {
        /// Damaged world files are refused, never a panic.
        #[test]
        fn damaged_files_never_panic(pos in 0usize..400, junk in "[-0-9a-z.=,\\[\\]{} \n]{0,12}") {
            let mut text = MEADOW.to_owned();
            let at = text.char_indices().map(|(i, _)| i).nth(pos % MEADOW.chars().count()).unwrap_or(0);
            text.insert_str(at, &junk);
            let _ = World::from_toml(&text, "m.toml");
            let _ = World::from_barn_grid(&text, "m.txt", "m", None);
        }
    }

    #[test]
    fn a_thick_wall_is_a_chain_of_boxes() {
        let w = World::from_toml(
            "goal = { x = 0.0, y = 9.0 }\nwall = [ { points = [[-2.0, 5.0], [2.0, 5.0], [2.0, 8.0]], thickness = 0.2 } ]\n",
            "w.toml",
        )
        .unwrap();
        assert_eq!(w.obstacles.len(), 2);
        let t = w
            .ray(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 10.0)
            .unwrap();
        assert!((t - 4.9).abs() < 1e-9, "{t}");
        // The far end is closed too: from beyond the corner, looking back west.
        let t = w
            .ray(Vec2::new(4.0, 5.0), Vec2::new(-1.0, 0.0), 10.0)
            .unwrap();
        assert!((t - 1.9).abs() < 1e-9, "{t}");
        let e = World::from_toml("goal = { x = 0.0, y = 9.0 }\nwall = [ { points = [[0.0, 5.0], [1.0, 5.0]], thickness = -1.0 } ]\n", "w.toml").unwrap_err();
        assert!(e.to_string().starts_with("w.toml:2: wall thickness"), "{e}");
    }

    #[test]
    fn collision_against_box_is_exact() {
        let w = World::from_toml(MEADOW, "m.toml").unwrap();
        let fp = Footprint {
            length: 0.5,
            width: 0.4,
            offset_x: 0.0,
        };
        // Facing north just below the box (lower face at y = 19.85).
        let yaw = yaw_from_heading_deg(0.0);
        assert!(!w.collides(&fp.at(&Pose::new(-3.0, 19.85 - 0.2501, yaw))));
        assert!(w.collides(&fp.at(&Pose::new(-3.0, 19.85 - 0.2499, yaw))));
        let c = w.clearance(&fp.at(&Pose::new(-3.0, 19.0, yaw)), 5.0);
        assert!((c - 0.6).abs() < 1e-9, "{c}");
    }

    #[test]
    fn barn_grid_layout() {
        let mut rows = vec![String::from("#") + &".".repeat(28) + "#"; BARN_ROWS];
        rows[BARN_ROWS - 1] = "#".repeat(30); // row 0 = back wall = last line
        rows[0] = String::from("#") + &".".repeat(13) + "#" + &".".repeat(14) + "#"; // top row, col 14
        let text = rows.join("\n");
        let w = World::from_barn_grid(&text, "world_7.txt", "world_7", Some(7)).unwrap();
        assert_eq!(w.start, Pose::new(-2.25, 3.0, yaw_from_heading_deg(0.0)));
        assert_eq!(w.goal_radius, 1.0);
        // The cylinder in column 14 of the top row (j = 63): centre (-2.325, 9.525).
        let t = w
            .ray(Vec2::new(-2.325, 5.0), Vec2::new(0.0, 1.0), 10.0)
            .unwrap();
        assert!((t - (9.525 - 0.075 - 5.0)).abs() < 1e-9, "{t}");
        // The back wall: from the start straight back.
        let t = w
            .ray(Vec2::new(-2.325, 3.0), Vec2::new(0.0, -1.0), 10.0)
            .unwrap();
        assert!((t - (3.0 - 0.15)).abs() < 1e-9, "{t}");
        let e = World::from_barn_grid("#..\n", "x.txt", "x", None).unwrap_err();
        assert!(e.to_string().contains("64 lines"), "{e}");
        let bad = text.replacen('.', "x", 1);
        let e = World::from_barn_grid(&bad, "x.txt", "x", None).unwrap_err();
        assert!(e.to_string().starts_with("x.txt:1: column 2"), "{e}");
    }

    #[test]
    fn barn_fixtures_load() {
        let Some(dir) = scout_types::fixtures::dir("barn/worlds") else {
            return;
        };
        let w = World::load(&dir.join("world_1.txt")).unwrap();
        assert_eq!(w.origin, Origin::Barn { index: Some(1) });
        assert!(w.obstacles.len() > 100);
        let fp = Footprint::from_config(&scout_types::config::RobotParams::default());
        assert!(!w.collides(&fp.at(&w.start)));
        let r = w.reference_path_m.unwrap();
        assert!((9.0..16.0).contains(&r), "{r}");
    }
}
