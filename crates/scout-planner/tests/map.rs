//! The map as `observe` builds it from scans: rays clear, hits stay, what left the view is
//! remembered, and recentring keeps cells.

mod common;

use common::{World, empty_scan, planner, pose};
use scout_planner::CellState;
use scout_types::Stamp;

const LASER: [f64; 2] = [0.12, 0.0];

fn wall_ahead() -> World {
    World::default().wall([2.02, -3.0], [2.02, 3.0])
}

#[test]
fn a_scan_clears_up_to_the_wall_and_marks_it() {
    let mut p = planner();
    let at = pose(0.0, 0.0, 0.0);
    p.observe(&wall_ahead().scan(at, LASER, Stamp::now()), at);
    let m = p.map();
    assert_eq!(m.state_at(1.0, 0.0), CellState::Free);
    assert_eq!(m.state_at(1.0, 1.0), CellState::Free);
    assert_eq!(m.state_at(2.02, 0.0), CellState::Occupied);
    assert_eq!(m.state_at(2.02, 1.0), CellState::Occupied);
    assert_eq!(m.state_at(2.5, 0.0), CellState::Unknown, "behind the wall");
    // Beams without echo clear to 4 m from the laser.
    assert_eq!(
        m.state_at(-3.0, 0.0),
        CellState::Unknown,
        "behind the scanner"
    );
    assert_eq!(m.state_at(0.12, 3.9), CellState::Free);
    assert_eq!(m.state_at(0.12, 4.2), CellState::Unknown);
}

#[test]
fn hits_stay_over_many_scans() {
    let mut p = planner();
    let world = World {
        posts: vec![(1.5, 0.3, 0.075)],
        ..World::default()
    };
    for k in 0..60 {
        let at = pose(0.01 * k as f64, 0.0, 0.01 * (k % 7) as f64);
        p.observe(&world.scan(at, LASER, Stamp::now()), at);
    }
    // The post's near side, as seen from the origin.
    assert_eq!(p.map().state_at(1.43, 0.28), CellState::Occupied);
}

#[test]
fn what_left_the_view_is_remembered() {
    let mut p = planner();
    let at = pose(0.0, 0.0, 0.0);
    p.observe(&wall_ahead().scan(at, LASER, Stamp::now()), at);
    // Turned round: the wall is in the blind sector behind; nothing else in view.
    let back = pose(0.0, 0.0, std::f64::consts::PI);
    for _ in 0..30 {
        p.observe(&empty_scan(vec![0.0; 271], Stamp::now()), back);
    }
    assert_eq!(p.map().state_at(2.02, 0.0), CellState::Occupied);
    // ... and after driving 3 m away from it, which rolls the map by 60 cells.
    let away = pose(-3.0, -1.0, std::f64::consts::PI);
    for _ in 0..30 {
        p.observe(&empty_scan(vec![0.0; 271], Stamp::now()), away);
    }
    assert_eq!(p.map().state_at(2.02, 0.0), CellState::Occupied);
    assert_eq!(p.map().state_at(1.0, 0.0), CellState::Free);
}

#[test]
fn the_map_image_shows_the_wall() {
    let mut p = planner();
    let at = pose(0.3, -0.2, 0.0);
    p.observe(&wall_ahead().scan(at, LASER, Stamp::now()), at);
    let img = p.map_image();
    assert_eq!((img.width, img.height), (400, 400));
    assert_eq!(img.cells.len(), 400 * 400);
    let at_xy = |x: f64, y: f64| {
        let col = ((x - img.origin[0]) / img.cell_m) as usize;
        let row = ((y - img.origin[1]) / img.cell_m) as usize;
        img.cells[row * img.width as usize + col]
    };
    assert!(at_xy(2.02, 0.0) > 150, "one hit: above the unknown grey");
    assert!(at_xy(1.0, 0.0) < 128);
    assert_eq!(at_xy(-5.0, 0.0), scout_planner::MapImage::UNKNOWN);
}
