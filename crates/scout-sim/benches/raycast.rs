//! Ray casting cost: one TiM310 scan (271 beams, 1°, 4 m) in a BARN world.
//! `cargo bench -p scout-sim --bench raycast`

use scout_sim::devices::LaserModel;
use scout_sim::geom::{Pose, yaw_from_heading_deg};
use scout_sim::world::World;
use scout_types::config::{RobotParams, SimParams};

fn main() {
    divan::main();
}

fn barn_world() -> World {
    let path = scout_types::fixtures::root().join("barn/worlds/world_1.txt");
    World::load(&path).unwrap_or_else(|_| scout_sim::generate(1, 1).remove(0))
}

/// Poses inside the obstacle field (the worst case: many cells, many cylinders).
fn poses() -> Vec<Pose> {
    (0..16)
        .map(|k| {
            Pose::new(
                -2.25 + 0.05 * k as f64,
                5.5 + 0.2 * k as f64,
                yaw_from_heading_deg(k as f64 * 22.5),
            )
        })
        .collect()
}

#[divan::bench]
fn scan_271_beams_barn(b: divan::Bencher) {
    let world = barn_world();
    let laser = LaserModel::tim310(&RobotParams::default(), &SimParams::default(), false);
    let poses = poses();
    let mut out = Vec::with_capacity(271);
    let mut k = 0;
    b.bench_local(|| {
        k = (k + 1) % poses.len();
        laser.trace(divan::black_box(&world), &poses[k], &mut out);
        divan::black_box(&out);
    });
}

#[divan::bench]
fn scan_271_beams_default_world(b: divan::Bencher) {
    let world = World::default_world();
    let laser = LaserModel::tim310(&RobotParams::default(), &SimParams::default(), false);
    let mut out = Vec::with_capacity(271);
    let pose = Pose::new(0.5, 23.0, yaw_from_heading_deg(10.0));
    b.bench_local(|| {
        laser.trace(divan::black_box(&world), &pose, &mut out);
        divan::black_box(&out);
    });
}
