//! BARN-like worlds from a seed, so the benchmark also runs on a fresh clone without the
//! fixtures, and on worlds nobody has tuned for.
//!
//! As in the BARN generator (Perille et al. 2020, `jackal-map-creation`): a random fill of the
//! 28 × 30 interior of the obstacle field, smoothed by a cellular automaton (a cell becomes an
//! obstacle with more than 4 occupied cells in its 3 × 3 neighbourhood, free with fewer than
//! 4, else stays), then kept only if a robot of the given size can pass: a shortest-path
//! search over the cells that keep the BARN clearance from every cylinder (3 cells,
//! Chebyshev, for the Jackal-sized robot) from the start to the far side of the field.
//! Twelve parameter sets (fill 30–45 % × 1–3 smoothing steps; dense fills that come out
//! blocked are thinned until passable) are cycled, as BARN cycles its 12; the field densities
//! match BARN's (about 110 interior cylinders in the middle, a test checks). The layout, its
//! constants and the path search are [`crate::barn`]'s.

use crate::barn::{self, BARN_CELL, BARN_COLS, BARN_ROWS, FIELD_ROW0};
use crate::world::{Origin, World};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FILLS: [f64; 4] = [0.30, 0.35, 0.40, 0.45];
const SMOOTHS: [usize; 3] = [1, 2, 3];

/// `n` BARN-like worlds for `seed` (world `i` depends only on `seed` and `i`), each passable
/// for a robot of the default footprint, 0.50 × 0.43 m; [`generate_for`] takes another one.
pub fn generate(n: usize, seed: u64) -> Vec<World> {
    generate_for(n, seed, 0.50, 0.43)
}

/// [`generate`] for a robot of the given footprint.
pub fn generate_for(n: usize, seed: u64, length: f64, width: f64) -> Vec<World> {
    let k = clearance_cells(length, width);
    (0..n)
        .map(|i| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let fill = FILLS[i % FILLS.len()];
            let smooth = SMOOTHS[(i / FILLS.len()) % SMOOTHS.len()];
            let mut occ = Vec::new();
            // Dense fills are often blocked: after every 10 blocked attempts thin the fill a
            // little (an empty field, reached at the end, is always passable).
            for attempt in 0..400 {
                let f = (fill - 0.01 * (attempt / 10) as f64).max(0.0);
                let cand = layout(&field(&mut rng, f, smooth));
                if passable(&cand, k) {
                    occ = cand;
                    break;
                }
            }
            if occ.is_empty() {
                occ = layout(&vec![false; (BARN_COLS - 2) * 30]);
            }
            let occ = hollow(&occ);
            barn::world_from_cells(
                &format!("gen_{seed}_{i}"),
                Origin::Generated { seed, index: i },
                &occ,
            )
        })
        .collect()
}

/// Clearance in cells (Chebyshev, centre to cylinder centre) a robot of this size needs.
fn clearance_cells(length: f64, width: f64) -> usize {
    ((length.max(width) / 2.0 + BARN_CELL / 2.0) / BARN_CELL).ceil() as usize
}

/// The 28 × 30 field interior: random fill, then `smooth` automaton steps.
fn field(rng: &mut ChaCha8Rng, fill: f64, smooth: usize) -> Vec<bool> {
    let (w, h) = (BARN_COLS - 2, 30usize);
    let mut g: Vec<bool> = (0..w * h).map(|_| rng.random_bool(fill)).collect();
    for _ in 0..smooth {
        let mut next = g.clone();
        for y in 0..h {
            for x in 0..w {
                let mut n = 0;
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                        if xx >= 0
                            && yy >= 0
                            && (xx as usize) < w
                            && (yy as usize) < h
                            && g[yy as usize * w + xx as usize]
                        {
                            n += 1;
                        }
                    }
                }
                if n > 4 {
                    next[y * w + x] = true;
                } else if n < 4 {
                    next[y * w + x] = false;
                }
            }
        }
        g = next;
    }
    g
}

/// The full 30 × 64 layout: side walls, back wall, empty corridor, the field on top.
fn layout(field: &[bool]) -> Vec<bool> {
    let mut occ = vec![false; BARN_COLS * BARN_ROWS];
    for j in 0..BARN_ROWS {
        occ[j * BARN_COLS] = true;
        occ[j * BARN_COLS + BARN_COLS - 1] = true;
    }
    for c in occ.iter_mut().take(BARN_COLS) {
        *c = true;
    }
    let w = BARN_COLS - 2;
    for (k, &f) in field.iter().enumerate() {
        let (x, y) = (k % w, k / w);
        occ[(FIELD_ROW0 + y) * BARN_COLS + x + 1] = f;
    }
    occ
}

/// Drops cylinders whose 8 neighbours are all occupied, as BARN's world writer does.
fn hollow(occ: &[bool]) -> Vec<bool> {
    let at = |i: i32, j: i32| {
        i >= 0
            && j >= 0
            && (i as usize) < BARN_COLS
            && (j as usize) < BARN_ROWS
            && occ[j as usize * BARN_COLS + i as usize]
    };
    let mut out = occ.to_vec();
    for j in 0..BARN_ROWS as i32 {
        for i in 0..BARN_COLS as i32 {
            if at(i, j) && (-1..=1).all(|dj| (-1..=1).all(|di| at(i + di, j + dj))) {
                out[j as usize * BARN_COLS + i as usize] = false;
            }
        }
    }
    out
}

/// Whether a robot needing `k` cells of clearance gets from the start beyond the field.
fn passable(occ: &[bool], k: usize) -> bool {
    barn::shortest(occ, k).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Footprint;

    #[test]
    fn generated_worlds_are_deterministic_passable_and_varied() {
        let a = generate(12, 7);
        let b = generate(12, 7);
        let fp = Footprint {
            length: 0.5,
            width: 0.43,
            offset_x: 0.0,
        };
        let mut counts = Vec::new();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.obstacles, y.obstacles);
            let r = x.reference_path_m.expect("passable");
            assert!((9.5..20.0).contains(&r), "{r}");
            assert!(!x.collides(&fp.at(&x.start)));
            counts.push(x.obstacles.len());
        }
        counts.sort_unstable();
        assert!(counts[0] < counts[11], "{counts:?}");
        assert_ne!(generate(1, 8)[0].obstacles, a[0].obstacles);
    }

    #[test]
    fn generated_fields_are_as_dense_as_barn() {
        // BARN's 300 worlds hold 25 to 209 cylinders in the field interior (after hollowing),
        // about 110 in the middle.
        let mut n: Vec<usize> = generate(36, 11)
            .iter()
            .map(|w| w.obstacles.len() - (2 * BARN_ROWS + BARN_COLS - 2))
            .collect();
        n.sort_unstable();
        eprintln!("{n:?}");
        let median = n[n.len() / 2];
        assert!((60..=160).contains(&median), "median {median}: {n:?}");
        assert!(n[0] >= 10 && n[n.len() - 1] <= 260, "{n:?}");
    }

    #[test]
    fn a_blocked_field_is_not_passable() {
        let mut f = vec![false; 28 * 30];
        for x in 0..28 {
            f[10 * 28 + x] = true;
        }
        assert!(!passable(&layout(&f), 3));
        assert!(passable(&layout(&vec![false; 28 * 30]), 3));
    }
}
