//! The results of a BARN run: per world, the summary, the score and the printed table.

use serde::Serialize;

/// One world's result.
#[derive(Debug, Clone, Serialize)]
pub struct WorldResult {
    pub world: String,
    pub result: &'static str,
    /// The BARN clock (from the first 0.1 m of motion), s.
    pub time_s: Option<f64>,
    pub optimal_time_s: Option<f64>,
    pub score: f64,
    pub score_4ot: f64,
    pub path_m: f64,
    pub min_clearance_m: f64,
    pub distance_to_goal_m: f64,
    /// Stalls the stack's detector declared (docs/stall.md). A BARN world has no stumps, so
    /// each is a false alarm or a real hold the laser missed.
    pub stalls_detected: u32,
}

/// The summary.
#[derive(Debug, Clone, Serialize)]
pub struct BarnSummary {
    pub worlds: usize,
    pub success: f64,
    pub collision: f64,
    pub timeout: f64,
    pub mean_time_s: Option<f64>,
    pub score: f64,
    pub score_4ot: f64,
    /// Stalls detected over every world.
    pub stalls_detected: u32,
    pub per_world: Vec<WorldResult>,
}

impl BarnSummary {
    /// The rates and means over `per_world` (in the worlds' order).
    pub(super) fn of(per_world: Vec<WorldResult>) -> Self {
        let n = per_world.len().max(1) as f64;
        let count = |r: &str| per_world.iter().filter(|w| w.result == r).count() as f64 / n;
        let times: Vec<f64> = per_world
            .iter()
            .filter(|w| w.result == "reached")
            .filter_map(|w| w.time_s)
            .collect();
        BarnSummary {
            worlds: per_world.len(),
            success: count("reached"),
            collision: count("collision"),
            timeout: count("timeout"),
            mean_time_s: (!times.is_empty())
                .then(|| times.iter().sum::<f64>() / times.len() as f64),
            score: per_world.iter().map(|w| w.score).sum::<f64>() / n,
            score_4ot: per_world.iter().map(|w| w.score_4ot).sum::<f64>() / n,
            stalls_detected: per_world.iter().map(|w| w.stalls_detected).sum(),
            per_world,
        }
    }
}

/// Score of one run: success · OT / clip(T, k·OT, 8·OT).
pub fn score(success: bool, t: f64, ot: f64, k: f64) -> f64 {
    if !success || ot <= 0.0 {
        return 0.0;
    }
    ot / t.clamp(k * ot, 8.0 * ot)
}

/// The readable table: a line per world and the summary, which says the run took
/// `elapsed_s` of wall time.
pub fn table(summary: &BarnSummary, elapsed_s: f64) -> String {
    let mut lines = vec![format!(
        "{:<14} {:<10} {:>8} {:>7} {:>7} {:>8}",
        "world", "result", "time_s", "OT_s", "score", "path_m"
    )];
    for w in &summary.per_world {
        lines.push(format!(
            "{:<14} {:<10} {:>8} {:>7} {:>7.3} {:>8.2}",
            w.world,
            w.result,
            w.time_s.map_or("-".into(), |t| format!("{t:.1}")),
            w.optimal_time_s.map_or("-".into(), |t| format!("{t:.2}")),
            w.score,
            w.path_m
        ));
    }
    lines.push(format!(
        "{} worlds in {:.1} s: success {:.3}, collision {:.3}, timeout {:.3}, mean time {}, score {:.3} (2·OT clip), {:.3} (4·OT clip), {} stalls detected",
        summary.worlds,
        elapsed_s,
        summary.success,
        summary.collision,
        summary.timeout,
        summary
            .mean_time_s
            .map_or("-".into(), |t| format!("{t:.1} s")),
        summary.score,
        summary.score_4ot,
        summary.stalls_detected
    ));
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn score_clips() {
        assert_eq!(score(false, 10.0, 5.0, 2.0), 0.0);
        assert_eq!(score(true, 5.0, 5.0, 2.0), 0.5);
        assert_eq!(score(true, 20.0, 5.0, 2.0), 0.25);
        assert_eq!(score(true, 100.0, 5.0, 2.0), 0.125);
        assert_eq!(score(true, 10.0, 5.0, 4.0), 0.25);
    }

    #[test]
    fn the_summary_counts_the_stalls_of_every_world() {
        let world = |name: &str, result: &'static str, stalls| WorldResult {
            world: name.into(),
            result,
            time_s: Some(10.0),
            optimal_time_s: Some(5.0),
            score: 0.5,
            score_4ot: 0.25,
            path_m: 10.0,
            min_clearance_m: 0.2,
            distance_to_goal_m: 0.1,
            stalls_detected: stalls,
        };
        let s = BarnSummary::of(vec![
            world("world_0", "reached", 1),
            world("world_1", "timeout", 2),
            world("world_2", "reached", 0),
        ]);
        assert_eq!(s.stalls_detected, 3);
        assert!((s.success - 2.0 / 3.0).abs() < 1e-12);
        let last = table(&s, 1.0);
        assert!(last.ends_with("3 stalls detected"), "{last}");
    }
}
