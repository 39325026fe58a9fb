//! `nav avoid` on the real decoded TiM3xx scans of pysicktim (271 distances in mm per file,
//! Python list syntax), checked for sanity and against a second, deliberately naive
//! implementation of the formulas written straight from `docs/navigation.md`.

use scout_fuzzy::avoid_cli::{AvoidSummary, avoid_stream};
use scout_types::config::Config;
use std::path::PathBuf;

fn scan_files() -> Option<Vec<PathBuf>> {
    let dir =
        scout_types::fixtures::dir("sick")?.join("pysicktim/original/SICK_TIM_3xx_measurements");
    let list = |d: &std::path::Path| -> Vec<PathBuf> {
        std::fs::read_dir(d)
            .map(|it| it.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default()
    };
    let mut files: Vec<PathBuf> = list(&dir)
        .into_iter()
        .filter(|p| p.is_dir())
        .flat_map(|sub| list(&sub))
        .collect();
    files.sort();
    Some(files)
}

/// The formulas of `docs/navigation.md` written out with nothing precomputed: (γ°, v, rotate, dto) for distances in mm.
fn naive(mm: &[f64], c: &Config) -> (f64, f64, Option<&'static str>, Option<f64>) {
    let n = mm.len();
    let (mut x, mut y) = (0.0, 0.0);
    let mut dto: Option<f64> = None;
    for (i, &d) in mm.iter().enumerate() {
        let deg = -135.0 + i as f64 * 270.0 / (n - 1) as f64;
        let phi = deg.to_radians();
        if deg.abs() <= c.fuzzy.fov_deg / 2.0 {
            let x_mm = if d == 0.0 {
                c.laser.max_range_m * 1000.0
            } else {
                d
            };
            let mu_a = (1.0 - c.fuzzy.k_a * phi * phi).max(0.0);
            let mu_b = (c.fuzzy.k_b * (x_mm - c.fuzzy.d_mm)).atan() / std::f64::consts::PI + 0.5;
            x += phi.sin() * mu_a * mu_b;
            y += phi.cos() * mu_a * mu_b;
        }
        let r = d / 1000.0;
        if d > 0.0 && deg.abs() < 90.0 && (r * phi.sin()).abs() < c.speed.street_width_m / 2.0 {
            let along = r * phi.cos();
            dto = Some(dto.map_or(along, |m: f64| m.min(along)));
        }
    }
    let gamma = x.atan2(y);
    let s = &c.speed;
    match dto {
        Some(d) if d < s.dto_min_m => (
            gamma.to_degrees(),
            0.0,
            Some(if gamma < 0.0 { "right" } else { "left" }),
            dto,
        ),
        Some(d) => (
            gamma.to_degrees(),
            s.v_max_mps * (d / s.dto_max_m).min(1.0),
            None,
            dto,
        ),
        None => (gamma.to_degrees(), s.v_max_mps, None, None),
    }
}

#[test]
fn real_tim3xx_scans_give_sane_answers_that_match_the_formulas() {
    let Some(files) = scan_files() else { return };
    assert_eq!(files.len(), 8, "the pysicktim set has 8 scans");
    let config = Config::default();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let mut out = Vec::new();
        let summary = avoid_stream(text.as_bytes(), &mut out, &config, || false).unwrap();
        assert_eq!(
            summary,
            AvoidSummary {
                scans: 1,
                errors: 0,
                blank: 0
            },
            "{}",
            file.display()
        );
        let rec: serde_json::Value = serde_json::from_slice(&out).unwrap();
        let gamma = rec["gamma_deg"].as_f64().unwrap();
        let speed = rec["speed_mps"].as_f64().unwrap();
        let dto = rec["dto_m"].as_f64();
        println!("{}: {rec}", file.file_name().unwrap().to_string_lossy());
        assert!((-90.0..=90.0).contains(&gamma));
        assert!((0.0..=config.speed.v_max_mps).contains(&speed));
        if let Some(d) = dto {
            assert!(d > 0.0 && d <= config.laser.max_range_m);
            assert_eq!(rec["rotate"].is_null(), d >= config.speed.dto_min_m);
        }

        let mm: Vec<f64> = text
            .trim()
            .trim_matches(['[', ']'])
            .split(',')
            .map(|v| v.trim().parse().unwrap())
            .collect();
        assert_eq!(mm.len(), 271);
        let (g, v, rot, d) = naive(&mm, &config);
        assert!(
            (gamma - g).abs() < 1e-6,
            "{}: γ {gamma} vs {g}",
            file.display()
        );
        assert!((speed - v).abs() < 1e-6);
        assert_eq!(rec["rotate"].as_str(), rot);
        assert_eq!(dto.is_some(), d.is_some());
        if let (Some(a), Some(b)) = (dto, d) {
            assert!((a - b).abs() < 1e-6);
        }
    }
}

#[test]
fn all_scans_in_one_file_one_line_each() {
    let Some(files) = scan_files() else { return };
    let mut input = String::new();
    for f in &files {
        input.push_str(std::fs::read_to_string(f).unwrap().trim());
        input.push('\n');
    }
    let mut out = Vec::new();
    let s = avoid_stream(input.as_bytes(), &mut out, &Config::default(), || false).unwrap();
    assert_eq!(s.scans, files.len());
    assert_eq!(String::from_utf8(out).unwrap().lines().count(), files.len());
}
