//! The drape against analytic answers: a hanging chain's static elongation, a sheet at rest
//! staying at rest, no energy growth, strain control, CG against a dense solve, and
//! thread-count independence.
mod common;

use common::*;
use rand::Rng;
use redress_core::drape::{drape, DrapeModel, DrapeOptions};
use redress_core::pcg::{pcg, BlockMatrix};
use redress_core::surface::Surface;
use redress_core::{DVec3, TriMesh};

/// A body far away so it never touches the cloth.
fn far_body() -> Surface {
    Surface::new(sphere(DVec3::new(100.0, 100.0, 100.0), 0.1, 6, 8))
}

fn opts() -> DrapeOptions {
    DrapeOptions {
        gravity: [0.0, 0.0, 0.0],
        friction: 0.0,
        compression: 0.99,
        compression_stiffness: 1.0,
        ..DrapeOptions::woven()
    }
}

/// Vertex area (m²), fabric density (kg/m²), gravity (m/s²) and stretch stiffness (N/m)
/// of the hanging chains.
const AREA: f64 = 0.01;
const DENSITY: f64 = 0.2;
const G: f64 = 9.81;
const K: f64 = 20.0;

/// Hang a vertical chain with springs of rest lengths `rest` from its top vertex until it
/// is static; returns the positions `(n, 3)` and the model.
fn hang(rest: &[f64]) -> (Vec<DVec3>, DrapeModel) {
    let n = rest.len() + 1;
    let springs: Vec<([u32; 2], f64, u8)> = (0..n - 1)
        .map(|i| ([i as u32, i as u32 + 1], rest[i], 0))
        .collect();
    let mut model = DrapeModel::from_springs(vec![AREA; n], &springs);
    let mut x = vec![DVec3::ZERO; n];
    for i in 1..n {
        x[i] = x[i - 1] - DVec3::Y * rest[i - 1];
    }
    let mut v = vec![DVec3::ZERO; n];
    let mut pinned = vec![false; n];
    pinned[0] = true;
    let o = DrapeOptions {
        steps: 3000,
        dt: 0.01,
        density: DENSITY,
        stretch_stiffness: K,
        damping: 0.05,
        gravity: [0.0, -G, 0.0],
        cg_iterations: 200,
        cg_tolerance: 1e-12,
        ..opts()
    };
    let mut hints = vec![0; n];
    drape(
        &mut model,
        &far_body(),
        &mut x,
        &mut v,
        &mut hints,
        &pinned,
        0.002,
        10.0,
        &o,
    );
    (x, model)
}

#[test]
fn hanging_chain_reaches_static_elongation() {
    let (n, l0) = (8, 0.05);
    let (x, _) = hang(&vec![l0; n - 1]);
    let m = AREA * DENSITY;
    for j in 0..n - 1 {
        let below = (n - 1 - j) as f64;
        let expect = l0 + below * m * G / K;
        let l = (x[j + 1] - x[j]).length();
        assert!((l - expect).abs() < 1e-6, "spring {j}: {l} vs {expect}");
    }
}

#[test]
fn springs_of_different_lengths_stretch_as_one_material() {
    // Rest lengths alternate l0 and 3 l0: each spring's stiffness is k L̄ / L_e, so under
    // the tension T of the masses below, every spring takes the strain T / (k L̄).
    let (n, l0) = (7, 0.04);
    let rest: Vec<f64> = (0..n - 1)
        .map(|i| if i % 2 == 0 { l0 } else { 3.0 * l0 })
        .collect();
    let mean = rest.iter().sum::<f64>() / rest.len() as f64;
    let (x, model) = hang(&rest);
    for (s, &l) in model.springs.iter().zip(&rest) {
        assert!((s.stiffness_scale * l - mean).abs() < 1e-12);
    }
    let m = AREA * DENSITY;
    for j in 0..n - 1 {
        let below = (n - 1 - j) as f64;
        let strain = (x[j + 1] - x[j]).length() / rest[j] - 1.0;
        let expect = below * m * G / (K * mean);
        assert!(
            (strain - expect).abs() < 1e-6,
            "spring {j}: {strain} vs {expect}"
        );
    }
}

fn sheet(nx: usize, ny: usize, h: f64) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            v.push(DVec3::new(i as f64 * h, 0.0, j as f64 * h));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
        }
    }
    TriMesh::new(v, f, "sheet").expect("valid sheet")
}

fn sheet_model(m: &TriMesh) -> DrapeModel {
    let edges = redress_core::mesh::unique_edges(&m.faces);
    let springs = redress_core::position_adjust::Springs {
        rest: redress_core::mesh::edge_lengths(&m.positions, &edges),
        edges,
    };
    DrapeModel::new(&m.positions, &m.faces, &springs)
}

#[test]
fn flat_sheet_at_rest_stays_at_rest() {
    let m = sheet(10, 10, 0.02);
    let mut model = sheet_model(&m);
    let mut x = m.positions.clone();
    let mut v = vec![DVec3::ZERO; x.len()];
    let mut hints = vec![0; x.len()];
    let o = DrapeOptions {
        steps: 100,
        ..opts()
    };
    drape(
        &mut model,
        &far_body(),
        &mut x,
        &mut v,
        &mut hints,
        &vec![false; m.positions.len()],
        0.002,
        0.01,
        &o,
    );
    for (a, b) in x.iter().zip(&m.positions) {
        assert!((*a - *b).length() < 1e-12);
    }
    assert!(v.iter().all(|u| u.length() < 1e-12));
}

#[test]
fn energy_of_a_free_sheet_does_not_grow() {
    let m = sheet(8, 8, 0.02);
    let mut model = sheet_model(&m);
    let mut g = rng(4);
    let mut x: Vec<DVec3> = m
        .positions
        .iter()
        .map(|p| {
            *p + DVec3::new(
                g.gen_range(-2e-3..2e-3),
                g.gen_range(-2e-3..2e-3),
                g.gen_range(-2e-3..2e-3),
            )
        })
        .collect();
    let mut v: Vec<DVec3> = (0..x.len())
        .map(|_| {
            DVec3::new(
                g.gen_range(-0.1..0.1),
                g.gen_range(-0.1..0.1),
                g.gen_range(-0.1..0.1),
            )
        })
        .collect();
    let o = DrapeOptions {
        steps: 1,
        cg_tolerance: 1e-12,
        cg_iterations: 500,
        ..opts()
    };
    let mut hints = vec![0; x.len()];
    let pinned = vec![false; x.len()];
    let mut e = model.energy(&x, &v, &o);
    let e0 = e;
    for step in 0..1000 {
        drape(
            &mut model,
            &far_body(),
            &mut x,
            &mut v,
            &mut hints,
            &pinned,
            0.002,
            10.0,
            &o,
        );
        let e1 = model.energy(&x, &v, &o);
        assert!(
            e1 <= e * (1.0 + 1e-9) + 1e-15,
            "energy grew at step {step}: {e} -> {e1}"
        );
        e = e1;
    }
    assert!(e < 0.5 * e0, "backward Euler should dissipate");
}

#[test]
fn strain_control_holds_a_spring_pulled_apart_hard() {
    let springs = vec![([0u32, 1u32], 0.05, 0u8)];
    let mut model = DrapeModel::from_springs(vec![0.01; 2], &springs);
    let mut x = vec![DVec3::ZERO, DVec3::new(0.05, 0.0, 0.0)];
    let mut v = vec![DVec3::new(-20.0, 0.0, 0.0), DVec3::new(20.0, 3.0, 0.0)];
    let mut hints = vec![0; 2];
    let o = DrapeOptions { steps: 1, ..opts() };
    for _ in 0..20 {
        drape(
            &mut model,
            &far_body(),
            &mut x,
            &mut v,
            &mut hints,
            &[false, false],
            0.002,
            0.01,
            &o,
        );
        let l = (x[1] - x[0]).length();
        assert!(
            (l / 0.05 - 1.0).abs() <= 0.01 + 1e-6,
            "strain {}",
            l / 0.05 - 1.0
        );
    }
}

#[test]
fn cg_matches_a_dense_solve() {
    // A random SPD block matrix: diagonally dominant symmetric blocks on a ring.
    let n = 12;
    let mut g = rng(9);
    let pairs: Vec<[u32; 2]> = (0..n).map(|i| [i as u32, ((i + 1) % n) as u32]).collect();
    let mut a = BlockMatrix::with_pattern(n, &pairs);
    let mut dense = vec![vec![0.0; 3 * n]; 3 * n];
    for p in &pairs {
        let b = glam::DMat3::from_cols_array(&std::array::from_fn(|_| g.gen_range(-1.0..1.0)));
        let (i, j) = (p[0], p[1]);
        let sij = a.slot(i, j).unwrap();
        let sji = a.slot(j, i).unwrap();
        a.vals[sij] = b;
        a.vals[sji] = b.transpose();
        for r in 0..3 {
            for c in 0..3 {
                dense[3 * i as usize + r][3 * j as usize + c] = b.col(c)[r];
                dense[3 * j as usize + c][3 * i as usize + r] = b.col(c)[r];
            }
        }
    }
    for i in 0..n {
        let m = glam::DMat3::from_cols_array(&std::array::from_fn(|_| g.gen_range(-0.5..0.5)));
        let d = m + m.transpose() + glam::DMat3::from_diagonal(DVec3::splat(12.0));
        a.diag[i] = d;
        for r in 0..3 {
            for c in 0..3 {
                dense[3 * i + r][3 * i + c] = d.col(c)[r];
            }
        }
    }
    let b: Vec<DVec3> = random_points(10, n, -1.0, 1.0);
    let mut x = vec![DVec3::ZERO; n];
    pcg(&a, &b, &mut x, &vec![true; n], 200, 1e-14);
    // Dense Gaussian elimination with partial pivoting.
    let mut m: Vec<Vec<f64>> = dense.clone();
    let mut rhs: Vec<f64> = b.iter().flat_map(|p| p.to_array()).collect();
    let k = 3 * n;
    for c in 0..k {
        let p = (c..k)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap();
        m.swap(c, p);
        rhs.swap(c, p);
        for r in c + 1..k {
            let f = m[r][c] / m[c][c];
            let pivot = m[c].clone();
            for (x, p) in m[r][c..k].iter_mut().zip(&pivot[c..k]) {
                *x -= f * p;
            }
            rhs[r] -= f * rhs[c];
        }
    }
    let mut sol = vec![0.0; k];
    for r in (0..k).rev() {
        let s: f64 = (r + 1..k).map(|c| m[r][c] * sol[c]).sum();
        sol[r] = (rhs[r] - s) / m[r][r];
    }
    for i in 0..n {
        for c in 0..3 {
            assert!((x[i][c] - sol[3 * i + c]).abs() < 1e-8);
        }
    }
}

#[test]
fn drape_is_bit_identical_across_thread_counts() {
    let m = sheet(20, 20, 0.01);
    let body = Surface::new(sphere(DVec3::new(0.1, -0.1, 0.1), 0.1, 16, 24));
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut model = sheet_model(&m);
            let mut x = m.positions.clone();
            let mut v = vec![DVec3::ZERO; x.len()];
            let mut hints = vec![0; x.len()];
            let o = DrapeOptions {
                steps: 10,
                ..DrapeOptions::woven()
            };
            drape(
                &mut model,
                &body,
                &mut x,
                &mut v,
                &mut hints,
                &vec![false; m.positions.len()],
                0.002,
                0.01,
                &o,
            );
            x
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.iter().zip(&b).all(|(p, q)| p.to_array() == q.to_array()));
}
