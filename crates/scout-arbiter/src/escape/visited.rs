//! The ground the robot has been on since the current waypoint was set: a coarse grid in
//! the odometry frame (drift over a few minutes is far below a cell), each cell with the
//! time it was first entered.

use scout_types::Stamp;
use std::collections::HashMap;
use std::time::Duration;

#[derive(Debug, Clone, Default)]
pub struct Visited {
    cells: HashMap<(i32, i32), Stamp>,
}

impl Visited {
    /// A cell's side, m.
    const CELL_M: f64 = 0.5;
    /// Cells entered this recently are the robot's own track, not ground it comes back to.
    const RECENT_S: f64 = 5.0;
    /// Bound on memory over a very long mission leg (200 000 cells of 0.25 m², 5 ha, a few
    /// MB); past it the grid starts again.
    const MAX_CELLS: usize = 200_000;

    /// Marks the cell under (`x`, `y`); whether it is new ground: no cell of its 3×3
    /// neighbourhood (±0.75 m) was entered before the last few seconds. A boundary followed
    /// onward keeps reaching new ground; a lap round the same obstacle does not, even when
    /// it runs a few decimetres beside the last one.
    pub fn visit(&mut self, x: f64, y: f64, now: Stamp) -> bool {
        if !(x.is_finite() && y.is_finite()) {
            return false;
        }
        if self.cells.len() >= Self::MAX_CELLS {
            self.cells.clear();
        }
        let cell = |v: f64| {
            (v / Self::CELL_M)
                .floor()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        };
        let (cx, cy) = (cell(x), cell(y));
        let recent = Duration::from_secs_f64(Self::RECENT_S);
        let been_before = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                self.cells
                    .get(&(cx.saturating_add(dx), cy.saturating_add(dy)))
                    .is_some_and(|&t| now.saturating_duration_since(t) > recent)
            })
        });
        self.cells.entry((cx, cy)).or_insert(now);
        !been_before
    }

    pub fn clear(&mut self) {
        self.cells.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::Visited;
    use std::time::Duration;

    #[test]
    fn new_ground_is_ground_not_entered_before_the_last_seconds() {
        let t0 = scout_types::Stamp::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut v = Visited::default();
        // Driving on: each cell is new, the own track just behind does not count.
        for i in 0..20 {
            assert!(v.visit(0.2 * i as f64, 0.0, at(0.4 * i as f64)), "step {i}");
        }
        // Back along the same line a minute later: nothing is new, also 0.4 m beside it.
        assert!(!v.visit(2.0, 0.0, at(60.0)));
        assert!(!v.visit(1.0, 0.4, at(61.0)));
        // 2 m beside it is.
        assert!(v.visit(1.0, 2.0, at(62.0)));
        assert!(!v.visit(f64::NAN, 0.0, at(63.0)));
        v.clear();
        assert!(v.visit(2.0, 0.0, at(64.0)));
    }
}
