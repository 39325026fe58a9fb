//! Random BARN-like fields of posts, closed loop at core level: the full mode must never
//! touch anything. `cargo test -p scout-arbiter --release --test random_worlds -- --ignored
//! --nocapture` prints success and collision rates of both modes over 100 worlds.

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
    let mut c = config(mode);
    // Tuning aid: ARBITER_SET="safety.escape_timeout_s=15,safety.no_progress_s=6".
    if let Ok(set) = std::env::var("ARBITER_SET") {
        for kv in set.split(',').filter(|kv| !kv.is_empty()) {
            if let Some((k, v)) = kv.split_once('=')
                && let Ok(v) = v.parse::<f64>()
                && let Ok(next) = c.with_param(k, &serde_json::Value::from(v))
            {
                c = next;
            }
        }
    }
    closed_loop(&c, posts, Pose::default(), Point::new(10.0, 0.0), 100.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn full_mode_never_touches_a_post(seed in any::<u64>(), n in 5usize..30) {
        let posts = world(seed, n);
        let o = run_world(NavMode::Full, &posts);
        prop_assert!(o.min_clearance > 0.0, "collision: {o:?}");
    }
}

#[test]
#[ignore = "statistics; run in release with --ignored --nocapture"]
fn statistics_over_100_worlds() {
    for mode in [NavMode::Seed, NavMode::Full] {
        let (mut ok, mut hit, mut time) = (0, 0, 0.0);
        let mut failures = Vec::new();
        for seed in 0..100u64 {
            let posts = world(seed, 10 + (seed as usize % 25));
            let o = run_world(mode, &posts);
            if o.min_clearance <= 0.0 {
                hit += 1;
                failures.push((seed, "collision", o.last_reason.clone()));
            } else if o.reached {
                ok += 1;
                time += o.time_s;
            } else {
                failures.push((seed, "timeout", o.last_reason.clone()));
            }
        }
        println!(
            "{mode:?}: success {ok}/100, collisions {hit}/100, mean time {:.1} s",
            time / f64::from(ok.max(1))
        );
        for f in failures
            .iter()
            .filter(|f| f.1 == "collision")
            .chain(failures.iter().filter(|f| f.1 != "collision").take(8))
        {
            println!("  seed {} {}: {}", f.0, f.1, f.2);
        }
    }
}

#[test]
#[ignore = "debugging aid: ARBITER_DEBUG=1 SEED=13 N=..."]
fn one_world() {
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(13);
    let n = 10 + (seed as usize % 25);
    let o = run_world(NavMode::Full, &world(seed, n));
    println!(
        "reached={} t={:.1} min_clear={:.3} pose={:?} last={}",
        o.reached, o.time_s, o.min_clearance, o.pose, o.last_reason
    );
}
