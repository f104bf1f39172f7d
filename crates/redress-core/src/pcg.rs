//! Block-sparse symmetric matrices of 3×3 blocks and a preconditioned conjugate gradient
//! with a block-Jacobi preconditioner and a constraint filter (Baraff & Witkin 1998).
//!
//! Every reduction is summed in fixed-size chunks in a fixed order, so results are
//! bit-identical whatever the number of threads.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

const CHUNK: usize = 512;
/// Below this many rows the thread hand-off costs more than the work (measured: 40 CG
/// iterations on 1.8k rows took 10 ms on 2 threads, 6 ms on 1).
const SERIAL_BELOW: usize = 16_384;

/// A square block matrix: `diag` `(n,)` plus off-diagonal blocks in compressed rows.
#[derive(Debug, Clone)]
pub struct BlockMatrix {
    /// Diagonal blocks.
    pub diag: Vec<DMat3>,
    /// Row `i`'s off-diagonal blocks are `vals[offsets[i]..offsets[i + 1]]`.
    pub offsets: Vec<u32>,
    /// Column of each off-diagonal block.
    pub cols: Vec<u32>,
    /// Off-diagonal blocks.
    pub vals: Vec<DMat3>,
}

/// What [`pcg`] needs of a symmetric positive definite matrix acting on `(n, 3)` arrays.
pub trait Operator {
    /// `y = A x`.
    fn mul(&self, x: &[DVec3], y: &mut [DVec3]);
    /// The inverse of each row's 3×3 diagonal block (the Jacobi preconditioner) `(n,)`.
    fn jacobi(&self) -> Vec<DMat3>;
}

/// Compressed rows `(offsets (n + 1,), columns)` of the symmetric pairs `pairs` (i ≠ j),
/// each row's columns sorted and unique.
pub fn symmetric_pattern(n: usize, pairs: &[[u32; 2]]) -> (Vec<u32>, Vec<u32>) {
    let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
    for p in pairs {
        rows[p[0] as usize].push(p[1]);
        rows[p[1] as usize].push(p[0]);
    }
    let mut offsets = Vec::with_capacity(n + 1);
    let mut cols = Vec::new();
    offsets.push(0);
    for r in &mut rows {
        r.sort_unstable();
        r.dedup();
        cols.extend_from_slice(r);
        offsets.push(cols.len() as u32);
    }
    (offsets, cols)
}

/// `y = A x` row by row, `row(i)` giving row `i`, for `(n, 3)` arrays: on one thread below
/// 16k rows and in parallel chunks above (each row on its own: deterministic).
pub fn rows_mul(y: &mut [DVec3], row: impl Fn(usize) -> DVec3 + Sync) {
    let chunk = |(c, ys): (usize, &mut [DVec3])| {
        for (k, yi) in ys.iter_mut().enumerate() {
            *yi = row(c * CHUNK + k);
        }
    };
    if y.len() < SERIAL_BELOW {
        y.chunks_mut(CHUNK).enumerate().for_each(chunk);
    } else {
        y.par_chunks_mut(CHUNK).enumerate().for_each(chunk);
    }
}

impl BlockMatrix {
    /// An all-zero matrix with the sparsity of the symmetric pairs `pairs` (i ≠ j).
    pub fn with_pattern(n: usize, pairs: &[[u32; 2]]) -> Self {
        let (offsets, cols) = symmetric_pattern(n, pairs);
        let nnz = cols.len();
        Self {
            diag: vec![DMat3::ZERO; n],
            offsets,
            cols,
            vals: vec![DMat3::ZERO; nnz],
        }
    }

    /// Slot of block `(i, j)` in `vals`.
    pub fn slot(&self, i: u32, j: u32) -> Option<usize> {
        let (s, e) = (
            self.offsets[i as usize] as usize,
            self.offsets[i as usize + 1] as usize,
        );
        self.cols[s..e].binary_search(&j).ok().map(|k| s + k)
    }

    /// Zero every block.
    pub fn clear(&mut self) {
        self.diag.iter_mut().for_each(|b| *b = DMat3::ZERO);
        self.vals.iter_mut().for_each(|b| *b = DMat3::ZERO);
    }

    /// `y = A x`.
    pub fn mul(&self, x: &[DVec3], y: &mut [DVec3]) {
        rows_mul(y, |i| {
            let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
            let mut acc = self.diag[i] * x[i];
            for (&c, v) in self.cols[r.clone()].iter().zip(&self.vals[r]) {
                acc += *v * x[c as usize];
            }
            acc
        });
    }
}

impl Operator for BlockMatrix {
    fn mul(&self, x: &[DVec3], y: &mut [DVec3]) {
        BlockMatrix::mul(self, x, y)
    }

    fn jacobi(&self) -> Vec<DMat3> {
        self.diag
            .iter()
            .map(|d| {
                if d.determinant().abs() > 1e-300 {
                    d.inverse()
                } else {
                    DMat3::IDENTITY
                }
            })
            .collect()
    }
}

/// Deterministic parallel dot product of two `(n, 3)` arrays.
pub fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    let chunk =
        |(x, y): (&[DVec3], &[DVec3])| -> f64 { x.iter().zip(y).map(|(p, q)| p.dot(*q)).sum() };
    let partial: Vec<f64> = if a.len() < SERIAL_BELOW {
        a.chunks(CHUNK).zip(b.chunks(CHUNK)).map(chunk).collect()
    } else {
        a.par_chunks(CHUNK)
            .zip(b.par_chunks(CHUNK))
            .map(chunk)
            .collect()
    };
    partial.iter().sum()
}

/// What a solve did.
#[derive(Debug, Clone, Copy, Default)]
pub struct CgReport {
    /// Iterations made.
    pub iterations: usize,
    /// Final residual norm relative to the right-hand side's.
    pub relative_residual: f64,
}

/// Solve `A x = b` for `x` (start from `x` as given) with block-Jacobi preconditioned CG.
/// Entries with `free[i] == false` are held at their start value (the constraint filter).
/// Stops after `max_iter` iterations or once the residual is within `tol` of `|b|` (0: run
/// them all).
pub fn pcg<A: Operator>(
    a: &A,
    b: &[DVec3],
    x: &mut [DVec3],
    free: &[bool],
    max_iter: usize,
    tol: f64,
) -> CgReport {
    let n = b.len();
    let filter = |v: &mut [DVec3]| {
        v.iter_mut().zip(free).for_each(|(vi, &f)| {
            if !f {
                *vi = DVec3::ZERO
            }
        })
    };
    let precond = a.jacobi();
    let mut r = vec![DVec3::ZERO; n];
    a.mul(x, &mut r);
    r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = *bi - *ri);
    filter(&mut r);
    let mut bf = b.to_vec();
    filter(&mut bf);
    let bnorm = dot(&bf, &bf).sqrt().max(1e-300);
    let mut z: Vec<DVec3> = r.iter().zip(&precond).map(|(ri, p)| *p * *ri).collect();
    filter(&mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut q = vec![DVec3::ZERO; n];
    let mut report = CgReport {
        iterations: 0,
        relative_residual: dot(&r, &r).sqrt() / bnorm,
    };
    for it in 0..max_iter {
        if report.relative_residual <= tol || rz.abs() < 1e-300 {
            break;
        }
        a.mul(&p, &mut q);
        filter(&mut q);
        let pq = dot(&p, &q);
        if pq.abs() < 1e-300 {
            break;
        }
        let alpha = rz / pq;
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += *pi * alpha);
        r.iter_mut().zip(&q).for_each(|(ri, qi)| *ri -= *qi * alpha);
        z.iter_mut()
            .zip(r.iter().zip(&precond))
            .for_each(|(zi, (ri, m))| *zi = *m * *ri);
        filter(&mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.iter_mut()
            .zip(&z)
            .for_each(|(pi, zi)| *pi = *zi + *pi * beta);
        report = CgReport {
            iterations: it + 1,
            relative_residual: dot(&r, &r).sqrt() / bnorm,
        };
    }
    report
}
