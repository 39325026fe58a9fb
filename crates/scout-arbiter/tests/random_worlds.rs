//! Random BARN-like fields of posts, closed loop at core level: the full mode must never
//! touch anything. (Success rates over many worlds are the system's figure:
//! `scout bench barn --generate N`, with `--only NAME --trace-every S` for one world.)

mod common;

use common::*;
use proptest::prelude::*;
use scout_arbiter::geometry::{Point, Pose};
use scout_types::config::NavMode;

/// A 4.5 m wide field from x = 1 to 9 m with `n` random posts (radius 0.05–0.2 m), side walls,
/// start at the origin facing the goal 10 m ahead; a clear zone around start and goal.
fn world(seed: u64, n: usize) -> Vec<Post> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut posts = Vec::new();
    for _ in 0..n {
        let x = 1.0 + 8.0 * rnd();
        let y = -2.0 + 4.0 * rnd();
        let r = 0.05 + 0.15 * rnd();
        posts.push(Post { x, y, r });
    }
    for i in 0..=60 {
        let x = -1.0 + i as f64 * 0.2;
        posts.push(Post { x, y: 2.3, r: 0.06 });
        posts.push(Post {
            x,
            y: -2.3,
            r: 0.06,
        });
    }
    posts
}

fn run_world(mode: NavMode, posts: &[Post]) -> Outcome {
    let c = config(mode);
    closed_loop(&c, posts, Pose::default(), Point::new(10.0, 0.0), 100.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn full_mode_never_touches_a_post(seed in any::<u64>(), n in 5usize..30) {
        let posts = world(seed, n);
        let o = run_world(NavMode::Reactive, &posts);
        prop_assert!(o.min_clearance > 0.0, "collision: {o:?}");
    }
}

/// A world the property test once found, where an escape's rear corner swung into a post
/// seen only on its far side (at the scan's edge): it must stay clear.
#[test]
fn the_post_at_the_scans_edge_is_not_touched() {
    let o = run_world(NavMode::Reactive, &world(18114010030549563664, 22));
    assert!(o.min_clearance > 0.0, "collision: {o:?}");
}
