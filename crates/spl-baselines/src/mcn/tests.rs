//! Unit tests of MCN: the codes, the activity kernels against per-frame
//! counts, the column choice, the projections, the random streams and the
//! parameter checks.

use super::activity::{activities_with, choose, column_activity, Block, Tables};
use super::rng::splitmix_mix;
use super::*;
use crate::simd::{GROUP, LANES};
use ndarray::{array, Array2};
use spl_core::Matcher;

#[test]
fn slsbh_sets_the_largest_then_the_smallest_projections() {
    // Identity projection: y = x. m = 4, s = 0.5 → n = 2.
    let p = Array2::from_shape_fn((4, 4), |(i, j)| (i == j) as u8 as f32);
    let x = array![[0.3f32, -1.0, 2.0, 0.1], [5.0, 4.0, 3.0, 2.0]];
    let c = slsbh(x.view(), p.view(), 0.5).unwrap().to_dense();
    assert_eq!(c.row(0).to_vec(), vec![1, 0, 1, 0, 0, 1, 0, 1]);
    assert_eq!(c.row(1).to_vec(), vec![1, 1, 0, 0, 0, 0, 1, 1]);
}

#[test]
fn slsbh_breaks_ties_towards_the_lower_index() {
    let p = Array2::from_shape_fn((4, 4), |(i, j)| (i == j) as u8 as f32);
    let x = array![[1.0f32, 1.0, 1.0, 1.0]];
    let c = slsbh(x.view(), p.view(), 0.25).unwrap().to_dense();
    assert_eq!(c.row(0).to_vec(), vec![1, 0, 0, 0, 1, 0, 0, 0]);
}

/// The active columns by brute force over all activities `act` (the
/// definition [`Block::candidates`] and [`choose`] must reproduce).
fn select_all(act: &[u16], k: usize, ties: McnTies, min: u32) -> Vec<u32> {
    let mut kept: Vec<(u16, u32)> = act
        .iter()
        .enumerate()
        .filter(|(_, &a)| a as u32 >= min)
        .map(|(c, &a)| (a, c as u32))
        .collect();
    if kept.len() > k {
        let mut by = kept.clone();
        by.sort_by_key(|x| std::cmp::Reverse(x.0));
        let kth = by[k - 1].0;
        let above = by.iter().filter(|x| x.0 > kth).count();
        let mut tied: Vec<u32> = by.iter().filter(|x| x.0 == kth).map(|x| x.1).collect();
        tied.sort();
        let take = match ties {
            McnTies::Include => tied.len(),
            McnTies::Truncate => k - above,
        };
        let keep_tied: Vec<u32> = tied[tied.len() - take..].to_vec();
        kept.retain(|x| x.0 > kth || (x.0 == kth && keep_tied.contains(&x.1)));
    }
    kept.sort();
    kept.into_iter().map(|x| x.1).collect()
}

#[test]
fn choose_keeps_ties_or_truncates_to_the_higher_index() {
    let c = |act: &[u16]| -> Vec<(u16, u32)> {
        act.iter()
            .enumerate()
            .map(|(i, &a)| (a, i as u32))
            .collect()
    };
    let act = [3u16, 5, 5, 1, 5, 4];
    assert_eq!(choose(c(&act), 2, McnTies::Include), vec![1, 2, 4]);
    assert_eq!(choose(c(&act), 2, McnTies::Truncate), vec![2, 4]);
    // Increasing activity, then index.
    assert_eq!(choose(c(&act), 4, McnTies::Truncate), vec![5, 1, 2, 4]);
    assert_eq!(
        choose(c(&act), 10, McnTies::Include),
        vec![3, 0, 5, 1, 2, 4]
    );
    assert!(choose(Vec::new(), 3, McnTies::Include).is_empty());
    for ties in [McnTies::Include, McnTies::Truncate] {
        for k in 1..8 {
            assert_eq!(
                choose(c(&act), k, ties),
                select_all(&act, k, ties, 0),
                "{ties:?} k {k}"
            );
        }
    }
}

#[test]
fn candidates_then_choose_equal_the_selection_over_all_columns() {
    // Many columns with few distinct activities (many ties), over chunk
    // boundaries, with and without a floor.
    let columns = 3000;
    let lanes = 2 * LANES;
    let mut rng = McnRng::new(11);
    let act: Vec<u16> = (0..columns * lanes).map(|_| rng.below(40) as u16).collect();
    let block = Block {
        act: act.clone(),
        lanes,
    };
    for (k, floor) in [
        (1usize, 0u32),
        (7, 0),
        (100, 0),
        (100, 37),
        (5000, 0),
        (3, 41),
    ] {
        let min = vec![floor; lanes];
        let cands = block.candidates(&min, k);
        for ties in [McnTies::Include, McnTies::Truncate] {
            for j in [0, 5, LANES + 3, lanes - 1] {
                let column: Vec<u16> = (0..columns).map(|c| act[c * lanes + j]).collect();
                assert_eq!(
                    choose(cands[j].clone(), k, ties),
                    select_all(&column, k, ties, floor),
                    "k {k}, floor {floor}, {ties:?}, frame {j}"
                );
            }
        }
    }
}

#[test]
fn block_activities_equal_per_frame_counts_in_both_kernels() {
    let x = Array2::from_shape_fn((80, 16), |(i, j)| {
        (splitmix_mix((i * 16 + j) as u64) >> 40) as f32 - 8.0e6
    });
    let p = gaussian_projection(128, 16, 1);
    let codes = slsbh(x.view(), p.view(), 0.25).unwrap();
    let mut rng = McnRng::new(5);
    // Two blocks, the second partial; 300 connections overflow a byte.
    let frames = 3..3 + LANES + 20;
    let mut kernels = vec![("bytes", Tables::bytes as fn(&Codes, _) -> Tables)];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        kernels.push(("masks", Tables::masks));
    }
    for n_con in [200usize, 300] {
        let ff: Vec<u16> = (0..7 * n_con).map(|_| rng.below(256) as u16).collect();
        for (name, make) in &kernels {
            let block = activities_with(&ff, n_con, &make(&codes, frames.clone()));
            assert_eq!(block.lanes, 2 * LANES);
            for c in 0..7 {
                for j in 0..block.lanes {
                    let want = if j < frames.len() {
                        column_activity(&ff[c * n_con..(c + 1) * n_con], codes.row(3 + j))
                    } else {
                        0
                    };
                    assert_eq!(
                        block.act[c * block.lanes + j],
                        want,
                        "{name}, n_con {n_con}, column {c}, frame {j}"
                    );
                }
            }
        }
    }
}

#[test]
fn bit_sliced_group_activities_equal_per_frame_counts() {
    if !Tables::sliced_ok(255) {
        eprintln!("no AVX2: the bit-sliced kernel does not run on this CPU");
        return;
    }
    let x = Array2::from_shape_fn((300, 16), |(i, j)| {
        (splitmix_mix((i * 16 + j) as u64 + 99) >> 40) as f32 - 8.0e6
    });
    let p = gaussian_projection(128, 16, 2);
    let codes = slsbh(x.view(), p.view(), 0.25).unwrap();
    let mut rng = McnRng::new(8);
    // A full group and a partial one; 255 connections fill all 8 planes.
    // Columns 0 and 1 connect only to bit 0 and 1 (counts of 0 or n_con: the
    // top planes), the others at random.
    for (frames, n_con) in [(3..3 + GROUP, 200usize), (250..300, 255), (0..GROUP, 1)] {
        let ff: Vec<u16> = (0..9 * n_con)
            .map(|i| match i / n_con {
                c @ (0 | 1) => c as u16,
                _ => rng.below(256) as u16,
            })
            .collect();
        let block = activities_with(&ff, n_con, &Tables::wide(&codes, frames.clone()));
        assert_eq!(block.lanes, GROUP);
        for c in 0..9 {
            for j in 0..GROUP {
                let want = if j < frames.len() {
                    column_activity(&ff[c * n_con..(c + 1) * n_con], codes.row(frames.start + j))
                } else {
                    0
                };
                assert_eq!(
                    block.act[c * GROUP + j],
                    want,
                    "n_con {n_con}, column {c}, frame {j}"
                );
            }
        }
    }
}

#[test]
fn hadamard_projections_are_unit_orthogonal_and_seeded() {
    // Rows of the identity give the projection matrix's columns; with
    // dim 24 (padded to 32) and m 40 (two rotations, the second cut).
    let dim = 24;
    let eye = Array2::from_shape_fn((dim, dim), |(i, j)| (i == j) as u8 as f32);
    let y = hadamard_project(eye.view(), 40, 3);
    // A full rotation (dim 32) is orthonormal.
    let full = Array2::from_shape_fn((32, 32), |(i, j)| (i == j) as u8 as f32);
    let r = hadamard_project(full.view(), 32, 3);
    let gram = r.t().dot(&r);
    for i in 0..32 {
        for j in 0..32 {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!(
                (gram[[i, j]] - want).abs() < 1e-5,
                "gram[{i},{j}] = {}",
                gram[[i, j]]
            );
        }
    }
    assert_eq!(y, hadamard_project(eye.view(), 40, 3));
    assert_ne!(y, hadamard_project(eye.view(), 40, 4));
    // The codes are those of the projections (inputs without ties).
    let x = Array2::from_shape_fn((5, dim), |(i, j)| {
        (splitmix_mix((i * dim + j) as u64) >> 11) as f32 / (1u64 << 53) as f32 - 0.5
    });
    let codes = slsbh_hadamard(x.view(), 40, 0.25, 3);
    let by_matrix = slsbh(x.view(), hadamard_matrix(40, dim, 3).view(), 0.25).unwrap();
    assert_eq!(codes, by_matrix);
    assert_eq!(codes.frames(), 5);
}

/// The `[m × dim]` matrix of the Hadamard projection (its rows: the
/// projections of the unit vectors, transposed).
fn hadamard_matrix(m: usize, dim: usize, seed: u64) -> Array2<f32> {
    let eye = Array2::from_shape_fn((dim, dim), |(i, j)| (i == j) as u8 as f32);
    hadamard_project(eye.view(), m, seed).t().to_owned()
}

#[test]
fn rng_is_splitmix64() {
    // The first outputs of SplitMix64 seeded with 0 (reference values of the algorithm).
    let mut r = McnRng::new(0);
    assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
    assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    assert!((0..1000).all(|_| r.below(7) < 7));
}

#[test]
fn gaussian_projection_has_unit_rows_and_depends_on_the_seed() {
    let p = gaussian_projection(8, 50, 3);
    for row in p.outer_iter() {
        let n: f32 = row.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-5);
    }
    assert_eq!(p, gaussian_projection(8, 50, 3));
    assert_ne!(p, gaussian_projection(8, 50, 4));
}

/// A hand-followed run: two reference frames with disjoint codes, one
/// column per pattern, one connection, two cells.
#[test]
fn learns_a_transition_and_replays_it() {
    let params = McnParams::new()
        .cells_per_column(2)
        .connections_per_column(1)
        .columns_per_pattern(1)
        .max_active_columns(1)
        .min_column_activity(0.5)
        .prob_additional_connection(0.0);
    let m = params.check().unwrap();
    // Frame 0 sets bit 0 only, frame 1 bit 1 only.
    let r = Codes::from_dense(array![[1u8, 0], [0, 1]].view());
    let run = m.run_codes(&r, &r).unwrap();
    // Learning: frame 0 creates column 0 (its one connection must be bit 0),
    // which bursts with one of its two cells; frame 1 creates column 1.
    assert_eq!(run.columns, 2);
    let w0 = run.reference_winners[0][0];
    let w1 = run.reference_winners[1][0];
    assert_eq!((w0 / 2, w1 / 2), (0, 1));
    // Inference, frame 0: column 0 bursts; its winners are the cells with
    // outgoing connections, i.e. w0 (which learned w0 → w1).
    assert_eq!(run.query_winners[0], vec![w0]);
    // Frame 1: column 1 was predicted through w0 → w1, so w1 wins.
    assert_eq!(run.query_winners[1], vec![w1]);
    assert_eq!(run.similarity, array![[1.0f32, 0.0], [0.0, 1.0]]);
}

#[test]
fn matches_a_traversal_against_itself() {
    let x = Array2::from_shape_fn((30, 24), |(i, j)| {
        (splitmix_mix((i * 24 + j) as u64) >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    });
    let m = McnParams::new()
        .projection_dim(64)
        .columns_per_pattern(8)
        .max_active_columns(16)
        .connections_per_column(20)
        .check()
        .unwrap();
    let out = m.match_traversals(x.view(), x.view()).unwrap();
    for j in 0..30 {
        assert_eq!(out.matches.best[j].unwrap().reference, j, "query {j}");
    }
    assert!(out.scores.scores.iter().all(|&v| (0.0..=1.0).contains(&v)));
}

#[test]
fn rejects_bad_parameters_naming_them() {
    for (p, needle) in [
        (McnParams::new().sparsity(0.0), "sparsity = 0"),
        (McnParams::new().sparsity(1.5), "sparsity = 1.5"),
        (
            McnParams::new().projection_dim(2).sparsity(0.2),
            "sparsity = 0.2",
        ),
        (McnParams::new().cells_per_column(0), "cells_per_column = 0"),
        (
            McnParams::new().connections_per_column(0),
            "connections_per_column = 0",
        ),
        (
            McnParams::new().connections_per_column(70000),
            "connections_per_column = 70000",
        ),
        (
            McnParams::new().min_column_activity(1.2),
            "min_column_activity = 1.2",
        ),
        (
            McnParams::new().prob_additional_connection(-0.1),
            "prob_additional_connection = -0.1",
        ),
        (
            McnParams::new().max_active_columns(0),
            "max_active_columns = 0",
        ),
        (
            McnParams::new().columns_per_pattern(0),
            "columns_per_pattern = 0",
        ),
        (
            McnParams::new().min_column_activity(f64::NAN),
            "min_column_activity = NaN",
        ),
    ] {
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn rejects_meaningless_and_unbounded_settings_naming_them() {
    let e = |p: McnParams| p.check().unwrap_err().to_string();
    // Every bit set: every code identical (also when s·m rounds up to m).
    let err = e(McnParams::new().sparsity(1.0));
    assert!(
        err.contains("sparsity = 1:") && err.contains("every code is the same"),
        "{err}"
    );
    let err = e(McnParams::new().projection_dim(3).sparsity(0.9));
    assert!(
        err.contains("sparsity = 0.9") && err.contains("3 bits"),
        "{err}"
    );
    // k_min above k_max.
    let err = e(McnParams::new().columns_per_pattern(101));
    assert!(
        err.contains("columns_per_pattern = 101") && err.contains("max_active_columns = 100"),
        "{err}"
    );
    // A billion cells per column: 50 new columns of one frame alone are 1.4 TiB.
    let err = e(McnParams::new().cells_per_column(1_000_000_000));
    assert!(
        err.contains("cells_per_column = 1000000000") && err.contains("32-bit cell indices"),
        "{err}"
    );
    let err = e(McnParams::new().cells_per_column(50_000_000));
    assert!(
        err.contains("cells_per_column = 50000000") && err.contains("more than the 8 GiB"),
        "{err}"
    );
    // Allowed for one frame, too much for the traversals: refused when
    // matching, before any work.
    let p = McnParams::new().cells_per_column(20_000);
    let m = p.check().unwrap();
    let err = p.check_memory(3576, 3576).unwrap_err().to_string();
    assert!(
        err.contains("cells_per_column = 20000")
            && err.contains("on 3576 reference and 3576 query frame(s)"),
        "{err}"
    );
    let x = Array2::from_shape_fn((3000, 4), |(t, k)| ((t * 4 + k) as f32).sin() + 2.0);
    let t = std::time::Instant::now();
    let err = m
        .match_traversals(x.view(), x.view())
        .unwrap_err()
        .to_string();
    assert!(err.contains("cells_per_column = 20000"), "{err}");
    assert!(t.elapsed().as_secs_f64() < 5.0, "refused before the work");
    // Winner cells of many active columns dominate: named as max_active_columns.
    let err = McnParams::new()
        .max_active_columns(1_000_000)
        .check_memory(100_000, 100_000)
        .unwrap_err()
        .to_string();
    assert!(err.contains("max_active_columns = 1000000"), "{err}");
    McnParams::new().check_memory(3576, 3576).unwrap();
}

#[test]
fn rejects_a_projection_of_the_wrong_width() {
    let m = McnParams::new()
        .check()
        .unwrap()
        .with_projection(Array2::ones((8, 3)))
        .unwrap();
    let x = Array2::<f32>::ones((4, 5));
    let err = m
        .match_traversals(x.view(), x.view())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("projection") && err.contains("[8, 3]"),
        "{err}"
    );
}
