//! Global strain relaxation: a projective-dynamics solve (Bouaziz et al. 2014) that spreads
//! the stretch a pose forces on the garment over the whole mesh, inside the collision
//! half-spaces of its vertices and edge middles.
//!
//! Position adjustment is local: each Gauss–Seidel correction moves two vertices, so a
//! stretch forced by the body (a shoulder bulging under LBS) stays where it is, piled on a
//! few edges. Here every iteration projects each constraint on its own (the local step:
//! an edge to its length band, a vertex and an edge middle to their half-spaces), then
//! solves one sparse linear system for the positions closest to all projections at once
//! (the global step). The system matrix depends only on the garment and is built once.
//! Its vertex terms make it well conditioned (condition number below ~10), so a few
//! warm-started conjugate-gradient iterations solve the global step: cost linear in the
//! garment's size; the iterations are Anderson-accelerated ([`ANDERSON_DEPTH`]; Chebyshev
//! ([`CHEBYSHEV_RHO`]) for a garment over layers and for the rest fit). A sparse
//! Cholesky factorization (`faer`) was measured first: 1.9 ms
//! per iteration on an 8.4k-vertex garment and 64 ms on 110k (plus 0.5 s to factor),
//! against the CG figures in the bench notes; it also grew faster than linearly.
//!
//! Energy: `Σ_e w_e |x_i − x_j − d_e|² + W_v Σ_i |x_i − p_i|² + W_m Σ_e |(x_i + x_j)/2 − q_e|²`
//! with `w_e = 1 / L_e²`, so that every edge's strain weighs the same whatever its length
//! (the stretch figures are percentiles over edges; with `1 / L_e`, a uniform material,
//! the short edges took the strain: 85–90% of the most stretched 1% of edges were in the
//! shortest quarter, and the stretch p99 mean over the 20 shared cases was 0.200 against
//! 0.187), `d_e` the edge clamped to
//! `[lo, hi]·L_e`, `p_i`, `q_e` the vertex and middle projected into their half-spaces
//! (themselves when already inside), `W = weight · mean(w_e)`. The vertex terms double as
//! the proximal term that keeps the matrix positive definite. One more term keeps the
//! relaxed mesh from folding at its own scale (cusps): a limit on each vertex's Laplacian
//! (its discrete curvature) at 1.2 times its rest value. (Cross springs between the
//! vertices opposite each interior edge did that too while the edges weighed `1 / L_e`;
//! beside edges weighted by strain they changed nothing measurable — stretch p99 mean
//! 0.174 with them, 0.175 without, cusp share 1.54% both — and were dropped.)

use crate::error::{Error, Result};
use crate::pcg::{dot, pcg, rows_mul, symmetric_pattern, Operator};
use crate::position_adjust::{Plane, Springs};
use glam::{DMat3, DVec3};

/// Weight of the vertex half-space terms, relative to the mean spring weight. With the
/// springs weighted by strain (`1 / L_e²`) the mean weight is set by the short edges, and
/// the half-space terms of 5 (chosen with `1 / L_e`) held the garment too hard; measured
/// on the 20 shared cases (vertex / middle weight: stretch p99 mean, cusp share mean,
/// edges crossing outside self-contact in all, then again with the clearance 1e-5 m
/// larger): 5 / 5: 0.175, 1.54%, 5 | 0.175, 1.54%, 4; 2.5 / 2.5: 0.173, 1.46%, 2 |
/// 0.169, 1.46%, 5; 1.25 / 1.25: 0.164, 1.42%, 2 | 0.166, 1.44%, 5; 0.6 / 1.25: 0.163,
/// 1.41%, 4 | 0.163, 1.42%, 5; 0.6 / 0.6: 0.162, 1.38%, 11 | 0.161, 1.36%, 9. The
/// global step stays well conditioned: 5 CG iterations give the figures of 10.
pub const VERTEX_WEIGHT: f64 = 0.6;
/// Weight of the edge-middle half-space terms, relative to the mean spring weight (see
/// [`VERTEX_WEIGHT`]: lower, more edges are left for the closing pushes).
pub const MIDDLE_WEIGHT: f64 = 1.25;

/// The relaxation system of one garment (built once per binding).
#[derive(Clone)]
pub struct RelaxModel {
    edges: Vec<[u32; 2]>,
    rest: Vec<f64>,
    weight: Vec<f64>,
    vertex_weight: f64,
    middle_weight: f64,
    matrix: ScalarMatrix,
    bend: Option<Bend>,
    n: usize,
    acceleration: Acceleration,
}

/// How the relaxation's local–global iterations are accelerated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Acceleration {
    /// Plain iterations.
    None,
    /// Chebyshev semi-iterative extrapolation assuming this spectral radius (see
    /// [`CHEBYSHEV_RHO`]).
    Chebyshev(f64),
    /// Anderson acceleration over this many past iterates (see [`ANDERSON_DEPTH`]). Under
    /// an inertia pull ([`Inertia`]) it converges further toward the anchor than the
    /// Chebyshev iterations do, so a sequence's warm frames take half the pull (see
    /// `redress.Binding.dress_sequence`).
    Anderson(usize),
}

/// The curvature limit: the uniform Laplacian `L x_i = x_i − mean of its neighbours` of
/// each vertex may not grow beyond [`BEND_SLACK`] times its length in the shape given to
/// [`RelaxModel::new`]; `weight` is `BEND_WEIGHT · mean(w_e)`.
#[derive(Debug, Clone)]
struct Bend {
    offsets: Vec<u32>,
    nbrs: Vec<u32>,
    rest: Vec<f64>,
    weight: f64,
}

/// Weight of the curvature limit, relative to the mean spring weight. Measured on the 20
/// shared cases (medians): without it the cusp share is 1.63%; weight 0.5 / 1 / 2 with slack
/// 1.5 give 1.06 / 1.00 / 0.95%, weight 1 with slack 1.2 gives 0.90% with the stretch p99
/// unchanged (0.183 → 0.185) and 12/20 cases still free of crossing edges.
pub const BEND_WEIGHT: f64 = 1.0;
/// How much a vertex's Laplacian may grow over its rest length before it is pulled back.
pub const BEND_SLACK: f64 = 1.2;

/// A symmetric sparse matrix `A` applied to `(n, 3)` arrays as `A ⊗ I₃` (the same
/// coefficients for x, y and z): a third of the work of the drape's 3×3 blocks (measured on
/// an 8.4k-vertex garment: 40 relaxation iterations in 31 ms against 61 ms with blocks).
#[derive(Debug, Clone)]
struct ScalarMatrix {
    diag: Vec<f64>,
    offsets: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

impl ScalarMatrix {
    fn with_pattern(n: usize, pairs: &[[u32; 2]]) -> Self {
        let (offsets, cols) = symmetric_pattern(n, pairs);
        let vals = vec![0.0; cols.len()];
        Self {
            diag: vec![0.0; n],
            offsets,
            cols,
            vals,
        }
    }

    /// Add `v` at `(i, j)` and `(j, i)` (once on the diagonal).
    fn add(&mut self, i: u32, j: u32, v: f64) {
        if i == j {
            self.diag[i as usize] += v;
            return;
        }
        for (r, c) in [(i, j), (j, i)] {
            let (s, e) = (
                self.offsets[r as usize] as usize,
                self.offsets[r as usize + 1] as usize,
            );
            if let Ok(k) = self.cols[s..e].binary_search(&c) {
                self.vals[s + k] += v;
            }
        }
    }
}

impl Operator for ScalarMatrix {
    fn mul(&self, x: &[DVec3], y: &mut [DVec3]) {
        rows_mul(y, |i| {
            let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
            let mut acc = x[i] * self.diag[i];
            for (&c, &v) in self.cols[r.clone()].iter().zip(&self.vals[r]) {
                acc += x[c as usize] * v;
            }
            acc
        });
    }

    fn jacobi(&self) -> Vec<DMat3> {
        self.diag
            .iter()
            .map(|&d| DMat3::from_diagonal(DVec3::splat(if d > 0.0 { 1.0 / d } else { 0.0 })))
            .collect()
    }
}

/// `d` scaled to a length within `[lo, hi]` times `rest` (unchanged if zero).
#[inline]
fn into_band(d: DVec3, rest: f64, lo: f64, hi: f64) -> DVec3 {
    let l = d.length();
    if l > 0.0 {
        d * (l.clamp(lo * rest, hi * rest) / l)
    } else {
        d
    }
}

/// Conjugate-gradient iterations per global step (warm-started from the last positions).
/// Always this many: a stop on a residual relative to the right-hand side would depend on
/// where the garment is in space, and dressing must commute with moving the body rigidly.
/// Five reach the quality of a converged solve on the 20 shared cases (three do not; ten
/// give the same figures).
const CG_ITERATIONS: usize = 5;

/// Spectral radius assumed by the Chebyshev semi-iterative acceleration of the iterations
/// (Wang 2015, "A Chebyshev semi-iterative approach for accelerating projective and
/// position-based dynamics"): after [`CHEBYSHEV_DELAY`] plain iterations each new iterate
/// is extrapolated from the one two iterations back, `x ← x₋₂ + ω (x − x₋₂)`, with
/// `ω = 2 / (2 − ρ²)` then `ω ← 4 / (4 − ρ² ω)`. Measured on the 20 shared cases (stretch p99
/// mean, crossing edges outside self-contact in all, cusp share mean; then with the clearance
/// 1e-5 m larger): plain 40 iterations 0.1645, 1, 1.42% | 0.1648, 2, 1.42%; ρ 0.95 over 25
/// iterations 0.1586, 1, 1.32% | 0.1591, 4, 1.33% (ρ 0.9 over 20: 0.1610, 2, 1.39%; ρ 0.95
/// over 40: 0.1565, 6, 1.30%; ρ 0.98 over 20: 0.1598, 9, 1.30%).
pub const CHEBYSHEV_RHO: f64 = 0.95;

/// Past iterates mixed by the Anderson acceleration of the iterations (Peng et al. 2018,
/// "Anderson acceleration for geometry optimization and physics simulation"; type II,
/// Walker & Ni 2011): each new iterate is the combination of the last global steps whose
/// fixed-point residuals cancel best in least squares, kept only if it does not raise the
/// energy (else the plain global step, which never does, and the history restarts).
/// Measured on the 20 shared cases at 25 iterations (`bench/figures.py`: stretch p99
/// mean, cases ≤ 10%, crossing edges outside self-contact in all, cusp share mean, stretch
/// max median): Chebyshev ρ 0.95 0.1566, 6, 0, 0.82%, 0.346 (it needs 100 iterations for
/// 0.1504); Anderson 5 with [`ANDERSON_CG_ITERATIONS`] 0.1524, 7, 0, 0.82%, 0.357. Depths
/// compared with five CG steps and an Anderson rest fit: 3 0.1501 with 2 crossing edges,
/// 5 0.1509 with none, 8 0.1522 with none. The larger maxima are edges in self-contact
/// zones, which the stretch cap cannot shorten. On the 32 held-out poses of
/// `bench/heldout.py`: stretch p99 mean 0.2144 → 0.2129, max median 1.22 → 1.08.
/// Over an inner layer the outer garment keeps the Chebyshev iterations: converged further
/// within its fixed half-spaces it slides through the inner layer's folds (shared pairs
/// × 5 poses: edges through the inner layer worst 0.140% → 0.202%).
pub const ANDERSON_DEPTH: usize = 5;

/// Conjugate-gradient iterations per global step under Anderson acceleration (see
/// [`CG_ITERATIONS`] for why a fixed count). The mixing makes up for the less exact
/// steps: on the 20 shared cases 3, 4, 5 and 8 give stretch p99 mean 0.1524, 0.1520,
/// 0.1521, 0.1520, crossing edges 0 in all, cusp share mean 0.81–0.82%; on the 32
/// held-out poses 3 and 5 give 0.2129 and 0.2126. Three take the relaxation stage of
/// female_sportsuit01 × run01 from 27.0 to 22.2 ms (best of 15, one thread, interleaved).
pub const ANDERSON_CG_ITERATIONS: usize = 3;

/// Plain iterations before the Chebyshev extrapolation starts (see [`CHEBYSHEV_RHO`]).
pub const CHEBYSHEV_DELAY: usize = 5;

/// The Chebyshev weight of iteration `k` given the last one, `omega` (see
/// [`CHEBYSHEV_RHO`]); 1 = no extrapolation.
fn chebyshev_weight(k: usize, omega: f64, rho: f64) -> f64 {
    if rho <= 0.0 || k < CHEBYSHEV_DELAY {
        1.0
    } else if k == CHEBYSHEV_DELAY {
        2.0 / (2.0 - rho * rho)
    } else {
        4.0 / (4.0 - rho * rho * omega)
    }
}

impl std::fmt::Debug for RelaxModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RelaxModel")
            .field("vertices", &self.n)
            .field("edges", &self.edges.len())
            .finish()
    }
}

/// A pull of the relaxation toward earlier positions: each vertex term's target is moved
/// `share` (in [0, 1]) of the way from the current iterate to `anchor` `(n, 3)` (empty =
/// none). In a sequence the anchor is the previous frame carried over the new pose, and
/// the pull is the inertia that keeps the garment from slipping over the body from one
/// frame to the next.
#[derive(Debug, Clone, Copy)]
pub struct Inertia<'a> {
    /// Positions `(n, 3)` to pull toward, metres.
    pub anchor: &'a [DVec3],
    /// How far toward them each vertex target moves, in [0, 1].
    pub share: f64,
}

impl Inertia<'static> {
    /// No pull.
    pub const NONE: Self = Inertia {
        anchor: &[],
        share: 0.0,
    };
}

/// What one relaxation did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RelaxReport {
    /// Projective-dynamics iterations run.
    pub iterations: usize,
    /// Conjugate-gradient iterations over all of them.
    pub cg_iterations: usize,
    /// Residual of the last global step relative to its right-hand side.
    pub cg_residual: f64,
    /// Anderson iterates refused for raising the energy (each restarts the history).
    pub restarts: usize,
}

impl RelaxModel {
    /// Build the system for `n` vertices, the edge `springs` (rest lengths `L_e`, metres)
    /// and the curvature limit taken on `shape` `(n, 3)` (the garment at rest; empty = no
    /// limit).
    pub fn new(n: usize, springs: &Springs, shape: &[DVec3]) -> Result<Self> {
        let bad = |m: String| Error::InvalidMesh(m);
        if n == 0 || springs.edges.is_empty() {
            return Err(bad("strain relaxation needs a garment with edges".into()));
        }
        let weight: Vec<f64> = springs
            .rest
            .iter()
            .map(|&l| if l > 0.0 { 1.0 / (l * l) } else { 0.0 })
            .collect();
        let mean = weight.iter().sum::<f64>() / weight.len() as f64;
        if !(mean.is_finite() && mean > 0.0) {
            return Err(bad("garment edges have no length".into()));
        }
        let (vertex_weight, middle_weight) = (VERTEX_WEIGHT * mean, MIDDLE_WEIGHT * mean);
        if let Some(e) = springs
            .edges
            .iter()
            .find(|e| e[0] as usize >= n || e[1] as usize >= n || e[0] == e[1])
        {
            return Err(bad(format!(
                "edge ({}, {}) is not a pair of {n} vertices",
                e[0], e[1]
            )));
        }
        let mut pairs: Vec<[u32; 2]> = springs.edges.clone();
        let (offsets, nbrs) = symmetric_pattern(n, &springs.edges);
        let bw = BEND_WEIGHT * mean;
        let bend = (bw > 0.0 && shape.len() == n).then(|| {
            let rest = (0..n)
                .map(|i| {
                    let nb = &nbrs[offsets[i] as usize..offsets[i + 1] as usize];
                    let m = nb.iter().map(|&j| shape[j as usize]).sum::<DVec3>()
                        / nb.len().max(1) as f64;
                    (shape[i] - m).length()
                })
                .collect();
            Bend {
                offsets: offsets.clone(),
                nbrs: nbrs.clone(),
                rest,
                weight: bw,
            }
        });
        if bend.is_some() {
            for i in 0..n {
                let nb = &nbrs[offsets[i] as usize..offsets[i + 1] as usize];
                for (a, &j) in nb.iter().enumerate() {
                    for &k in &nb[a + 1..] {
                        pairs.push([j.min(k), j.max(k)]);
                    }
                }
            }
        }
        let mut matrix = ScalarMatrix::with_pattern(n, &pairs);
        let mut add = |i: u32, j: u32, v: f64| matrix.add(i, j, v);
        for i in 0..n as u32 {
            add(i, i, vertex_weight);
        }
        // Spring (e_i − e_j)(e_i − e_j)ᵀ w and middle ¼(e_i + e_j)(e_i + e_j)ᵀ W_m.
        let m = 0.25 * middle_weight;
        for (e, &w) in springs.edges.iter().zip(&weight) {
            add(e[0], e[0], w + m);
            add(e[1], e[1], w + m);
            add(e[0], e[1], m - w);
        }
        if let Some(bd) = &bend {
            for i in 0..n {
                let nb = &bd.nbrs[bd.offsets[i] as usize..bd.offsets[i + 1] as usize];
                if nb.is_empty() {
                    continue;
                }
                let d = nb.len() as f64;
                let w = bd.weight;
                add(i as u32, i as u32, w);
                for (a, &j) in nb.iter().enumerate() {
                    add(i as u32, j, -w / d);
                    add(j, j, w / (d * d));
                    for &k in &nb[a + 1..] {
                        add(j, k, w / (d * d));
                    }
                }
            }
        }
        Ok(Self {
            edges: springs.edges.clone(),
            rest: springs.rest.clone(),
            weight,
            vertex_weight,
            middle_weight,
            matrix,
            bend,
            n,
            acceleration: Acceleration::Anderson(ANDERSON_DEPTH),
        })
    }

    /// The model with the given acceleration (the default is
    /// `Acceleration::Anderson(ANDERSON_DEPTH)`); a Chebyshev radius is clamped to
    /// [0, 0.999] (not finite: plain iterations), an Anderson depth of 0 is plain.
    pub fn with_acceleration(mut self, acceleration: Acceleration) -> Self {
        self.acceleration = match acceleration {
            Acceleration::Chebyshev(rho) if rho.is_finite() && rho > 0.0 => {
                Acceleration::Chebyshev(rho.min(0.999))
            }
            Acceleration::Anderson(m) if m > 0 => Acceleration::Anderson(m),
            _ => Acceleration::None,
        };
        self
    }

    /// Number of vertices the model was built for.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the model has no vertex (never: [`RelaxModel::new`] refuses that).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Relax `x` `(n, 3)` in place for `iterations` iterations. `vertex_planes` `(n,)` and
    /// `middle_planes` `(e,)` (edge order of the springs; either may be empty) are the
    /// half-spaces to stay in; each edge is held to `[lo, hi]` times its rest length.
    /// Pinned vertices `(n,)` do not move. Each vertex term is pulled toward
    /// `inertia.anchor` (see [`Inertia`]; [`Inertia::NONE`] for none).
    #[allow(clippy::too_many_arguments)]
    pub fn relax(
        &self,
        x: &mut [DVec3],
        vertex_planes: &[Option<Plane>],
        middle_planes: &[Option<Plane>],
        pinned: &[bool],
        band: (f64, f64),
        iterations: usize,
        inertia: Inertia<'_>,
    ) -> RelaxReport {
        let n = self.n;
        let anchor = (inertia.anchor.len() == n && inertia.share > 0.0).then_some(inertia.anchor);
        if x.len() != n || iterations == 0 {
            return RelaxReport::default();
        }
        let free: Vec<bool> = (0..n)
            .map(|i| !pinned.get(i).copied().unwrap_or(false))
            .collect();
        let terms = Terms {
            vertex_planes,
            middle_planes,
            band,
            anchor: anchor.map(|a| (a, inertia.share)),
        };
        match self.acceleration {
            Acceleration::Anderson(m) => self.relax_anderson(x, &terms, &free, iterations, m),
            Acceleration::Chebyshev(rho) => self.relax_chebyshev(x, &terms, &free, iterations, rho),
            Acceleration::None => self.relax_chebyshev(x, &terms, &free, iterations, 0.0),
        }
    }

    /// The iterations with Chebyshev extrapolation from the iterate two back (`rho` 0 =
    /// plain iterations).
    fn relax_chebyshev(
        &self,
        x: &mut [DVec3],
        terms: &Terms<'_>,
        free: &[bool],
        iterations: usize,
        rho: f64,
    ) -> RelaxReport {
        let mut report = RelaxReport::default();
        // Iterates two back and one back, for the Chebyshev extrapolation.
        let mut previous = x.to_vec();
        let mut current = x.to_vec();
        let mut omega = 1.0;
        for k in 0..iterations {
            current.copy_from_slice(x);
            let (b, _) = self.local(x, terms);
            // tol 0: always CG_ITERATIONS (see there).
            let cg = pcg(&self.matrix, &b, x, free, CG_ITERATIONS, 0.0);
            omega = chebyshev_weight(k, omega, rho);
            if omega != 1.0 {
                for ((xi, p), &f) in x.iter_mut().zip(&previous).zip(free) {
                    if f {
                        *xi = *p + (*xi - *p) * omega;
                    }
                }
            }
            std::mem::swap(&mut previous, &mut current);
            report.iterations += 1;
            report.cg_iterations += cg.iterations;
            report.cg_residual = cg.relative_residual;
        }
        report
    }

    /// The iterations with Anderson acceleration over `depth` past iterates (see
    /// [`ANDERSON_DEPTH`]). The plain global step never raises the energy (its conjugate
    /// gradients start at the iterate and only lower the quadratic whose minimum it
    /// seeks), so falling back on it keeps the energy going down.
    fn relax_anderson(
        &self,
        x: &mut [DVec3],
        terms: &Terms<'_>,
        free: &[bool],
        iterations: usize,
        depth: usize,
    ) -> RelaxReport {
        let n = self.n;
        let mut report = RelaxReport::default();
        let (mut b, mut energy) = self.local(x, terms);
        let mut history = AndersonHistory::new(n, depth);
        let mut g = vec![DVec3::ZERO; n];
        let mut f = vec![DVec3::ZERO; n];
        for _ in 0..iterations {
            g.copy_from_slice(x);
            // tol 0: always this many (see CG_ITERATIONS).
            let cg = pcg(&self.matrix, &b, &mut g, free, ANDERSON_CG_ITERATIONS, 0.0);
            report.iterations += 1;
            report.cg_iterations += cg.iterations;
            report.cg_residual = cg.relative_residual;
            for ((fi, gi), xi) in f.iter_mut().zip(&g).zip(x.iter()) {
                *fi = *gi - *xi;
            }
            history.push(&g, &f);
            let mixed = history.mix(&g, &f, x);
            let (nb, ne) = self.local(x, terms);
            // (A mix that overflowed has a NaN energy: refused too.)
            if mixed && (ne.is_nan() || ne > energy) {
                x.copy_from_slice(&g);
                history.restart();
                report.restarts += 1;
                (b, energy) = self.local(x, terms);
            } else {
                (b, energy) = (nb, ne);
            }
        }
        report
    }

    /// The local step at `x`: every constraint projected on its own, gathered into the
    /// right-hand side of the global step `(n, 3)`, and the energy (the weighted squared
    /// distances to those projections).
    fn local(&self, x: &[DVec3], terms: &Terms<'_>) -> (Vec<DVec3>, f64) {
        let n = self.n;
        let (lo, hi) = terms.band;
        let mut energy = 0.0;
        let mut b = vec![DVec3::ZERO; n];
        for (i, xi) in x.iter().enumerate() {
            let p = terms.vertex_planes.get(i).copied().flatten();
            let y = match terms.anchor {
                Some((a, share)) => *xi + (a[i] - *xi) * share,
                None => *xi,
            };
            let t = into_half_space(y, p);
            energy += self.vertex_weight * (*xi - t).length_squared();
            b[i] += t * self.vertex_weight;
        }
        for (k, (e, (&l0, &w))) in self
            .edges
            .iter()
            .zip(self.rest.iter().zip(&self.weight))
            .enumerate()
        {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let d = x[i] - x[j];
            let target = into_band(d, l0, lo, hi);
            energy += w * (d - target).length_squared();
            b[i] += target * w;
            b[j] -= target * w;
            let mid = 0.5 * (x[i] + x[j]);
            let q = into_half_space(mid, terms.middle_planes.get(k).copied().flatten());
            energy += self.middle_weight * (mid - q).length_squared();
            let m = q * (0.5 * self.middle_weight);
            b[i] += m;
            b[j] += m;
        }
        if let Some(bd) = &self.bend {
            let slack = BEND_SLACK;
            for i in 0..n {
                let nb = &bd.nbrs[bd.offsets[i] as usize..bd.offsets[i + 1] as usize];
                if nb.is_empty() {
                    continue;
                }
                let d = nb.len() as f64;
                let m = nb.iter().map(|&j| x[j as usize]).sum::<DVec3>() / d;
                let lx = x[i] - m;
                let cap = bd.rest[i] * slack;
                let l = lx.length();
                let c = if l > cap && l > 0.0 {
                    lx * (cap / l)
                } else {
                    lx
                };
                energy += bd.weight * (lx - c).length_squared();
                b[i] += c * bd.weight;
                for &j in nb {
                    b[j as usize] -= c * (bd.weight / d);
                }
            }
        }
        (b, energy)
    }
}

/// What the local step projects onto: the half-spaces, the length band, the inertia.
struct Terms<'a> {
    vertex_planes: &'a [Option<Plane>],
    middle_planes: &'a [Option<Plane>],
    band: (f64, f64),
    anchor: Option<(&'a [DVec3], f64)>,
}

/// The last global steps and their fixed-point residuals, as differences of consecutive
/// ones (a ring of `depth` slots), with the Gram matrix of the residual differences.
struct AndersonHistory {
    depth: usize,
    dg: Vec<Vec<DVec3>>,
    df: Vec<Vec<DVec3>>,
    gram: Vec<f64>,
    /// Slots filled, and the next slot to write.
    len: usize,
    next: usize,
    last: Option<(Vec<DVec3>, Vec<DVec3>)>,
}

impl AndersonHistory {
    fn new(n: usize, depth: usize) -> Self {
        Self {
            depth,
            dg: vec![vec![DVec3::ZERO; n]; depth],
            df: vec![vec![DVec3::ZERO; n]; depth],
            gram: vec![0.0; depth * depth],
            len: 0,
            next: 0,
            last: None,
        }
    }

    /// Forget every past iterate.
    fn restart(&mut self) {
        self.len = 0;
        self.next = 0;
        self.last = None;
    }

    /// Record the global step `g` and its residual `f` (differences with the last ones).
    fn push(&mut self, g: &[DVec3], f: &[DVec3]) {
        let Some((gl, fl)) = self.last.as_mut() else {
            self.last = Some((g.to_vec(), f.to_vec()));
            return;
        };
        let s = self.next;
        for ((d, a), c) in self.dg[s].iter_mut().zip(g).zip(gl.iter()) {
            *d = *a - *c;
        }
        for ((d, a), c) in self.df[s].iter_mut().zip(f).zip(fl.iter()) {
            *d = *a - *c;
        }
        gl.copy_from_slice(g);
        fl.copy_from_slice(f);
        self.len = (self.len + 1).min(self.depth);
        self.next = (s + 1) % self.depth;
        for q in 0..self.len {
            let v = dot(&self.df[s], &self.df[q]);
            self.gram[s * self.depth + q] = v;
            self.gram[q * self.depth + s] = v;
        }
    }

    /// Write into `x` the combination `g − Σ θ_p Δg_p` with `θ` the least-squares
    /// coefficients of `f ≈ Σ θ_p Δf_p`; `g` itself when there is no history or the
    /// system is singular. Returns whether a combination was taken.
    fn mix(&self, g: &[DVec3], f: &[DVec3], x: &mut [DVec3]) -> bool {
        x.copy_from_slice(g);
        let k = self.len;
        if k == 0 {
            return false;
        }
        let m = self.depth;
        let mut a: Vec<f64> = (0..k * k).map(|t| self.gram[(t / k) * m + t % k]).collect();
        let mut r: Vec<f64> = (0..k).map(|p| dot(&self.df[p], f)).collect();
        // A relative ridge keeps nearly parallel residual differences solvable.
        let scale = (0..k).map(|p| a[p * k + p]).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return false;
        }
        for p in 0..k {
            a[p * k + p] += 1e-10 * scale;
        }
        let Some(theta) = solve_dense(&mut a, &mut r, k) else {
            return false;
        };
        for (t, d) in theta.iter().zip(&self.dg) {
            for (xi, di) in x.iter_mut().zip(d) {
                *xi -= *di * *t;
            }
        }
        true
    }
}

/// `θ` `(k,)` with `a θ = r` for the small dense `a` `(k, k)`, row-major (Gaussian
/// elimination with partial pivoting; `a` and `r` are overwritten); `None` when singular.
fn solve_dense(a: &mut [f64], r: &mut [f64], k: usize) -> Option<Vec<f64>> {
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| a[i * k + c].abs().total_cmp(&a[j * k + c].abs()))?;
        let pivot = a[p * k + c].abs();
        if pivot == 0.0 || pivot.is_nan() {
            return None;
        }
        if p != c {
            for j in 0..k {
                a.swap(p * k + j, c * k + j);
            }
            r.swap(p, c);
        }
        for i in c + 1..k {
            let f = a[i * k + c] / a[c * k + c];
            for j in c..k {
                a[i * k + j] -= f * a[c * k + j];
            }
            r[i] -= f * r[c];
        }
    }
    let mut t = vec![0.0; k];
    for c in (0..k).rev() {
        let s: f64 = (c + 1..k).map(|j| a[c * k + j] * t[j]).sum();
        t[c] = (r[c] - s) / a[c * k + c];
    }
    t.iter().all(|v| v.is_finite()).then_some(t)
}

/// `p` projected into the half-space `(y − point) · normal ≥ offset` (unchanged if none).
#[inline]
fn into_half_space(p: DVec3, plane: Option<Plane>) -> DVec3 {
    match plane {
        Some(pl) => {
            let h = (p - pl.point).dot(pl.normal);
            if h < pl.offset {
                p + pl.normal * (pl.offset - h)
            } else {
                p
            }
        }
        None => p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::position_adjust::tests::strip;

    #[test]
    fn a_strip_within_its_band_is_a_fixed_point() {
        let (x0, springs) = strip(10, 1.0);
        let model = RelaxModel::new(x0.len(), &springs, &[]).unwrap();
        let mut x = x0.clone();
        model.relax(&mut x, &[], &[], &[], (0.7, 1.01), 20, Inertia::NONE);
        for (a, b) in x.iter().zip(&x0) {
            assert!((*a - *b).length() < 1e-9, "{a} vs {b}");
        }
    }

    /// A strip of 10 unit quads with its two end pairs pinned 30% apart and all the stretch
    /// on the last edge (+300%): positions, springs, pinned.
    fn forced_strip() -> (Vec<DVec3>, Springs, Vec<bool>) {
        let (mut x, springs) = strip(10, 1.0);
        let n = x.len();
        for p in x.iter_mut().skip(n - 2) {
            p.x += 3.0;
        }
        let mut pinned = vec![false; n];
        for k in [0, 1, n - 2, n - 1] {
            pinned[k] = true;
        }
        (x, springs, pinned)
    }

    #[test]
    fn relaxation_spreads_a_forced_stretch() {
        // After relaxing the forced strip, every edge along it carries about the mean 30%.
        let (mut x, springs, pinned) = forced_strip();
        let n = x.len();
        let model = RelaxModel::new(n, &springs, &[]).unwrap();
        model.relax(&mut x, &[], &[], &pinned, (0.7, 1.01), 400, Inertia::NONE);
        let along: Vec<f64> = (0..10).map(|i| x[2 * i + 2].x - x[2 * i].x).collect();
        let mean = along.iter().sum::<f64>() / along.len() as f64;
        assert!((mean - 1.3).abs() < 1e-6, "{mean}");
        for l in &along {
            assert!((l - 1.3).abs() < 0.07, "{along:?}");
        }
    }

    #[test]
    fn acceleration_reaches_the_spread_stretch_sooner() {
        // The forced stretch of `relaxation_spreads_a_forced_stretch`: after 20 iterations
        // each accelerated relaxation is much closer than the plain one to where 2000 plain
        // iterations end (Anderson closer still than Chebyshev), and each ends there too.
        let run = |acceleration: Acceleration, iterations: usize| {
            let (mut x, springs, pinned) = forced_strip();
            let model = RelaxModel::new(x.len(), &springs, &[])
                .unwrap()
                .with_acceleration(acceleration);
            let report = model.relax(
                &mut x,
                &[],
                &[],
                &pinned,
                (0.7, 1.01),
                iterations,
                Inertia::NONE,
            );
            assert_eq!(report.iterations, iterations);
            x
        };
        let reference = run(Acceleration::None, 2000);
        let error = |x: Vec<DVec3>| {
            x.iter()
                .zip(&reference)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0, f64::max)
        };
        let chebyshev = Acceleration::Chebyshev(CHEBYSHEV_RHO);
        let anderson = Acceleration::Anderson(ANDERSON_DEPTH);
        let plain = error(run(Acceleration::None, 20));
        let (cheb, and) = (error(run(chebyshev, 20)), error(run(anderson, 20)));
        assert!(cheb < 0.5 * plain, "Chebyshev {cheb} vs plain {plain}");
        assert!(and < 0.5 * cheb, "Anderson {and} vs Chebyshev {cheb}");
        assert!(error(run(chebyshev, 2000)) < 1e-6);
        assert!(error(run(anderson, 2000)) < 1e-6);
    }

    #[test]
    fn anderson_never_raises_the_energy() {
        // Energy after each count of iterations, from the same start, on the forced strip
        // with the band tight and a half-space cutting through it: never above the one
        // before (the safeguard), and the plain iterations' energy at 40 no lower.
        let (x0, springs, pinned) = forced_strip();
        let plane = Plane {
            point: DVec3::new(0.0, 0.0, 0.0),
            normal: DVec3::new(0.0, 1.0, 1.0).normalize(),
            offset: 0.1,
        };
        let planes = vec![Some(plane); x0.len()];
        let energy = |acceleration: Acceleration, iterations: usize| {
            let model = RelaxModel::new(x0.len(), &springs, &[])
                .unwrap()
                .with_acceleration(acceleration);
            let mut x = x0.clone();
            model.relax(
                &mut x,
                &planes,
                &[],
                &pinned,
                (0.9, 1.01),
                iterations,
                Inertia::NONE,
            );
            let terms = Terms {
                vertex_planes: &planes,
                middle_planes: &[],
                band: (0.9, 1.01),
                anchor: None,
            };
            model.local(&x, &terms).1
        };
        let anderson = Acceleration::Anderson(ANDERSON_DEPTH);
        let mut last = energy(anderson, 0);
        for k in 1..=40 {
            let e = energy(anderson, k);
            assert!(e <= last * (1.0 + 1e-12), "iteration {k}: {e} > {last}");
            last = e;
        }
        assert!(last <= energy(Acceleration::None, 40));
    }

    #[test]
    fn a_stretch_forced_on_a_short_and_a_long_edge_goes_by_their_length() {
        // Edges of rest length 1 and 3 in a row, ends held 10% apart: the energy
        // Σ (strain_e)² under Σ l_e = 4.4 has strain_e = λ L_e, so 4% and 12% (with
        // weights 1 / L_e, a uniform material, both would take 10%).
        let springs = Springs {
            edges: vec![[0, 1], [1, 2]],
            rest: vec![1.0, 3.0],
        };
        let mut x = vec![
            DVec3::ZERO,
            DVec3::new(1.1, 0.0, 0.0),
            DVec3::new(4.4, 0.0, 0.0),
        ];
        let model = RelaxModel::new(3, &springs, &[]).unwrap();
        model.relax(
            &mut x,
            &[],
            &[],
            &[true, false, true],
            (0.7, 1.0),
            300,
            Inertia::NONE,
        );
        let short = x[1].x - 1.0;
        let long = (x[2].x - x[1].x) / 3.0 - 1.0;
        assert!((short - 0.04).abs() < 1e-4, "{short}");
        assert!((long - 0.12).abs() < 1e-4, "{long}");
    }

    #[test]
    fn inertia_pulls_a_free_strip_to_its_anchor() {
        // Moved rigidly the strip keeps its lengths, so with full inertia the anchor is the
        // minimum; without, the strip stays where it is.
        let (x0, springs) = strip(6, 1.0);
        let anchor: Vec<DVec3> = x0.iter().map(|p| *p + DVec3::new(0.0, 0.0, 0.01)).collect();
        let model = RelaxModel::new(x0.len(), &springs, &[]).unwrap();
        let mut x = x0.clone();
        let pull = Inertia {
            anchor: &anchor,
            share: 1.0,
        };
        model.relax(&mut x, &[], &[], &[], (0.7, 1.01), 200, pull);
        for (a, b) in x.iter().zip(&anchor) {
            assert!((*a - *b).length() < 1e-6, "{a} vs {b}");
        }
        let mut y = x0.clone();
        let none = Inertia {
            anchor: &anchor,
            share: 0.0,
        };
        model.relax(&mut y, &[], &[], &[], (0.7, 1.01), 200, none);
        for (a, b) in y.iter().zip(&x0) {
            assert!((*a - *b).length() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn vertices_end_in_their_half_spaces_when_nothing_pulls() {
        let (mut x, springs) = strip(4, 1.0);
        let plane = Plane {
            point: DVec3::new(0.0, 0.0, 0.5),
            normal: DVec3::Z,
            offset: 0.0,
        };
        let planes = vec![Some(plane); x.len()];
        let model = RelaxModel::new(x.len(), &springs, &[]).unwrap();
        model.relax(&mut x, &planes, &[], &[], (0.7, 1.01), 200, Inertia::NONE);
        for p in &x {
            assert!(p.z > 0.5 - 1e-3, "{p}");
        }
    }

    /// A flat `k × k` grid of unit squares split by one diagonal: positions and edges.
    fn grid(k: usize) -> (Vec<DVec3>, Springs) {
        let id = |i: usize, j: usize| (i * k + j) as u32;
        let x: Vec<DVec3> = (0..k * k)
            .map(|v| DVec3::new((v / k) as f64, (v % k) as f64, 0.0))
            .collect();
        let mut edges = Vec::new();
        for i in 0..k {
            for j in 0..k {
                if i + 1 < k {
                    edges.push([id(i, j), id(i + 1, j)]);
                }
                if j + 1 < k {
                    edges.push([id(i, j), id(i, j + 1)]);
                }
                if i + 1 < k && j + 1 < k {
                    edges.push([id(i, j), id(i + 1, j + 1)]);
                }
            }
        }
        let rest = edges
            .iter()
            .map(|e| (x[e[1] as usize] - x[e[0] as usize]).length())
            .collect();
        (x, Springs { edges, rest })
    }

    #[test]
    fn the_curvature_limit_flattens_a_spike() {
        // An interior vertex of a flat grid pulled out of the plane, the border pinned:
        // springs alone leave most of the spike (its edges fit their band), the limit on
        // the vertex's Laplacian (0 at rest) takes it down.
        let k = 5;
        let (flat, springs) = grid(k);
        let centre = 2 * k + 2;
        let height = |shape: &[DVec3]| {
            let model = RelaxModel::new(flat.len(), &springs, shape).unwrap();
            let mut x = flat.clone();
            x[centre].z += 0.3;
            let pinned: Vec<bool> = (0..k * k)
                .map(|v| v / k == 0 || v / k == k - 1 || v % k == 0 || v % k == k - 1)
                .collect();
            model.relax(&mut x, &[], &[], &pinned, (0.7, 1.1), 200, Inertia::NONE);
            x[centre].z
        };
        let without = height(&[]);
        let with = height(&flat);
        assert!(without > 0.15, "without {without}");
        assert!(with < 0.5 * without, "with {with}, without {without}");
    }

    #[test]
    fn bad_springs_are_an_error() {
        let springs = Springs {
            edges: vec![[0, 5]],
            rest: vec![1.0],
        };
        assert!(RelaxModel::new(3, &springs, &[]).is_err());
    }
}
