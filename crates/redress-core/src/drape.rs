//! The drape: a mass-spring garment integrated by backward Euler (Baraff & Witkin 1998),
//! one linearised step per time step solved by [`crate::pcg`], with the paper's strain
//! control by initial-velocity adjustment folded into the collision response.

use crate::collider::Colliders;
use crate::error::{Error, Result};
use crate::mesh::edge_triangles;
use crate::pcg::{pcg, BlockMatrix};
use crate::position_adjust::{
    collision_planes, position_adjust_in_order, sweep_order, AdjustOptions, Springs,
};
use crate::surface::Surface;
use glam::{DMat3, DVec3};

/// Fabric and integrator options.
#[derive(Debug, Clone, Copy)]
pub struct DrapeOptions {
    /// Time steps (0 = no drape).
    pub steps: usize,
    /// Step length, seconds.
    pub dt: f64,
    /// Fabric areal density, kg/m².
    pub density: f64,
    /// Stretch spring stiffness (edges), N/m, of a spring of the mean edge length; each
    /// spring gets it scaled by mean / its rest length ([`Spring::stiffness_scale`]).
    pub stretch_stiffness: f64,
    /// Shear spring stiffness (across quad diagonals), N/m.
    pub shear_stiffness: f64,
    /// Bending spring stiffness (across other interior edges), N/m.
    pub bend_stiffness: f64,
    /// Spring damping as a fraction of stiffness, seconds.
    pub damping: f64,
    /// Gravity, m/s² (+Y up).
    pub gravity: [f64; 3],
    /// Share of tangential velocity removed at contact, in [0, 1].
    pub friction: f64,
    /// Most CG iterations per step.
    pub cg_iterations: usize,
    /// CG relative residual target.
    pub cg_tolerance: f64,
    /// Gauss–Seidel passes of strain control per step.
    pub strain_passes: usize,
    /// Relative compression strain control allows (stretch is held to the threshold).
    pub compression: f64,
    /// Share of a spring's stiffness that resists compression, in [0, 1].
    pub compression_stiffness: f64,
}

impl Default for DrapeOptions {
    fn default() -> Self {
        Self::woven()
    }
}

impl DrapeOptions {
    /// Woven fabric (cotton shirting): stiff in stretch.
    pub fn woven() -> Self {
        Self {
            steps: 5,
            dt: 1.0 / 240.0,
            density: 0.15,
            stretch_stiffness: 400.0,
            shear_stiffness: 40.0,
            bend_stiffness: 2.0,
            damping: 0.02,
            gravity: [0.0, -9.81, 0.0],
            friction: 0.3,
            cg_iterations: 10,
            cg_tolerance: 1e-4,
            strain_passes: 20,
            compression: 0.3,
            compression_stiffness: 0.0,
        }
    }

    /// Stretchy knit sportswear: a quarter of the stiffness.
    pub fn stretchy() -> Self {
        Self {
            stretch_stiffness: 100.0,
            shear_stiffness: 10.0,
            bend_stiffness: 0.5,
            density: 0.2,
            ..Self::woven()
        }
    }

    /// Check ranges.
    pub fn check(&self) -> Result<()> {
        let positive = [
            ("dt", self.dt),
            ("density", self.density),
            ("stretch_stiffness", self.stretch_stiffness),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::InvalidOption(format!(
                    "drape {name} must be positive, got {v}"
                )));
            }
        }
        let nonneg = [
            ("shear_stiffness", self.shear_stiffness),
            ("bend_stiffness", self.bend_stiffness),
            ("damping", self.damping),
        ];
        for (name, v) in nonneg {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Error::InvalidOption(format!(
                    "drape {name} must be >= 0, got {v}"
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.compression_stiffness) {
            return Err(Error::InvalidOption(format!(
                "compression_stiffness must be in [0, 1], got {}",
                self.compression_stiffness
            )));
        }
        if !(0.0..=1.0).contains(&self.friction) {
            return Err(Error::InvalidOption(format!(
                "friction must be in [0, 1], got {}",
                self.friction
            )));
        }
        if self.gravity.iter().any(|g| !g.is_finite()) {
            return Err(Error::InvalidOption("gravity must be finite".into()));
        }
        Ok(())
    }
}

/// A spring of the drape model.
#[derive(Debug, Clone, Copy)]
pub struct Spring {
    /// End points.
    pub ends: [u32; 2],
    /// Rest length, metres.
    pub rest: f64,
    /// 0 stretch, 1 shear, 2 bend.
    pub kind: u8,
    /// Multiplier of the kind's stiffness: `L̄ / rest` for stretch springs (`L̄` their mean
    /// rest length), 1 for the others. The option is the stiffness of a spring of mean
    /// length, and every stretch spring resists strain alike, as one uniform material
    /// does: with one stiffness for all, a short spring pulled by the same strain gave a
    /// smaller force and took the stretch (measured on the 20 shared cases with the
    /// relaxation weighted by strain: stretch p99 mean 0.187 → 0.186, crossing edges 7 → 5).
    pub stiffness_scale: f64,
    /// Slots of blocks (i, j) and (j, i) in the system matrix.
    slots: [usize; 2],
}

impl Spring {
    /// Stiffness under `opt`, N/m: its kind's, times [`Spring::stiffness_scale`].
    pub fn stiffness(&self, opt: &DrapeOptions) -> f64 {
        let k = match self.kind {
            0 => opt.stretch_stiffness,
            1 => opt.shear_stiffness,
            _ => opt.bend_stiffness,
        };
        k * self.stiffness_scale
    }
}

/// The garment as a mass-spring system: built once per binding.
#[derive(Debug, Clone)]
pub struct DrapeModel {
    /// All springs; the first `n_stretch` are the mesh edges.
    pub springs: Vec<Spring>,
    /// Number of stretch springs.
    pub n_stretch: usize,
    /// Vertex areas `(n,)` (a third of each incident triangle), m².
    pub area: Vec<f64>,
    /// Stretch springs for strain control.
    pub edges: Springs,
    /// Their [`crate::position_adjust::sweep_order`] `(e,)`, worked out once.
    sweep: Vec<u32>,
    /// Extra force on each vertex `(n, 3)`, newtons, for the next [`drape`] (empty = none).
    pub external: Vec<DVec3>,
    matrix: BlockMatrix,
}

impl DrapeModel {
    /// Build from the rest garment `(n, 3)`, its faces and its edge springs.
    pub fn new(rest: &[DVec3], faces: &[[u32; 3]], edges: &Springs) -> Self {
        let n = rest.len();
        let mut area = vec![0.0; n];
        for f in faces {
            let [a, b, c] = f.map(|i| rest[i as usize]);
            let s = (b - a).cross(c - a).length() / 6.0;
            for &i in f {
                area[i as usize] += s;
            }
        }
        let mut ends: Vec<([u32; 2], f64, u8)> = edges
            .edges
            .iter()
            .zip(&edges.rest)
            .map(|(e, &l)| (*e, l, 0))
            .collect();
        // Cross springs between the two vertices opposite each interior edge: shear when the
        // edge is the diagonal of a quad (longest edge of both triangles), else bending.
        for (e, tris) in edges.edges.iter().zip(edge_triangles(faces, &edges.edges)) {
            if tris.len() != 2 {
                continue;
            }
            let (o1, o2) = (tris[0].1, tris[1].1);
            if o1 == o2 {
                continue;
            }
            let l = (rest[o2 as usize] - rest[o1 as usize]).length();
            if l <= 0.0 {
                continue;
            }
            let le = (rest[e[1] as usize] - rest[e[0] as usize]).length();
            let longest = |o: u32| {
                let (a, b) = (
                    (rest[o as usize] - rest[e[0] as usize]).length(),
                    (rest[o as usize] - rest[e[1] as usize]).length(),
                );
                le >= a && le >= b
            };
            let kind = if longest(o1) && longest(o2) { 1 } else { 2 };
            ends.push(([o1.min(o2), o1.max(o2)], l, kind));
        }
        Self::assemble(area, &ends, edges.clone())
    }

    /// A model from explicit springs `(ends, rest length, kind)` and vertex areas `(n,)`;
    /// strain control acts on the kind-0 (stretch) springs.
    pub fn from_springs(area: Vec<f64>, springs: &[([u32; 2], f64, u8)]) -> Self {
        let stretch: Vec<_> = springs.iter().filter(|s| s.2 == 0).collect();
        let edges = Springs {
            edges: stretch.iter().map(|s| s.0).collect(),
            rest: stretch.iter().map(|s| s.1).collect(),
        };
        Self::assemble(area, springs, edges)
    }

    /// The springs with their matrix slots and stiffness scales (see
    /// [`Spring::stiffness_scale`]).
    fn assemble(area: Vec<f64>, springs: &[([u32; 2], f64, u8)], edges: Springs) -> Self {
        let pairs: Vec<[u32; 2]> = springs.iter().map(|s| s.0).collect();
        let matrix = BlockMatrix::with_pattern(area.len(), &pairs);
        let mean_stretch = edges.rest.iter().sum::<f64>() / edges.rest.len().max(1) as f64;
        let list = springs
            .iter()
            .map(|&(e, rest, kind)| Spring {
                ends: e,
                rest,
                kind,
                stiffness_scale: if kind == 0 && rest > 0.0 {
                    mean_stretch / rest
                } else {
                    1.0
                },
                slots: [
                    matrix.slot(e[0], e[1]).unwrap_or(0),
                    matrix.slot(e[1], e[0]).unwrap_or(0),
                ],
            })
            .collect();
        let sweep = sweep_order(&edges.edges, area.len());
        Self {
            springs: list,
            n_stretch: edges.edges.len(),
            area,
            edges,
            sweep,
            external: Vec::new(),
            matrix,
        }
    }

    /// Total energy `½ Σ m |v|² + ½ Σ k (l − l0)² − Σ m g·x` of state `(x, v)` under `opt`.
    pub fn energy(&self, x: &[DVec3], v: &[DVec3], opt: &DrapeOptions) -> f64 {
        let g = DVec3::from_array(opt.gravity);
        let mut e = 0.0;
        for i in 0..x.len() {
            let m = self.area[i] * opt.density;
            e += 0.5 * m * v[i].length_squared() - m * g.dot(x[i]);
        }
        for s in &self.springs {
            let k = s.stiffness(opt);
            let l = (x[s.ends[1] as usize] - x[s.ends[0] as usize]).length();
            let k = if l < s.rest {
                k * opt.compression_stiffness
            } else {
                k
            };
            e += 0.5 * k * (l - s.rest).powi(2);
        }
        e
    }
}

/// What the drape did.
#[derive(Debug, Clone, Default)]
pub struct DrapeReport {
    /// Steps made.
    pub steps: usize,
    /// CG iterations per step.
    pub cg_iterations: Vec<usize>,
    /// CG final relative residual per step.
    pub cg_residuals: Vec<f64>,
    /// Collision responses (vertex contacts) per step.
    pub contacts: Vec<usize>,
    /// Milliseconds per step.
    pub step_ms: Vec<f64>,
}

/// Drape `x` `(n, 3)` with velocities `v` `(n, 3)` against `body` for `opt.steps` steps.
/// Pinned vertices stay. Strain control keeps every edge within `threshold` of its rest
/// length in the predicted positions; the collision response keeps every vertex
/// `clearance` outside the body.
#[allow(clippy::too_many_arguments)]
pub fn drape(
    model: &mut DrapeModel,
    body: &Surface,
    x: &mut [DVec3],
    v: &mut [DVec3],
    hints: &mut [u32],
    pinned: &[bool],
    clearance: f64,
    threshold: f64,
    opt: &DrapeOptions,
) -> DrapeReport {
    drape_in(
        model,
        Colliders::body(body),
        x,
        v,
        hints,
        pinned,
        clearance,
        threshold,
        opt,
    )
}

/// [`drape`] against the body and layers of `col`; `hints` `(n, S)`.
#[allow(clippy::too_many_arguments)]
pub fn drape_in(
    model: &mut DrapeModel,
    col: Colliders<'_>,
    x: &mut [DVec3],
    v: &mut [DVec3],
    hints: &mut [u32],
    pinned: &[bool],
    clearance: f64,
    threshold: f64,
    opt: &DrapeOptions,
) -> DrapeReport {
    let n = x.len();
    let h = opt.dt;
    let g = DVec3::from_array(opt.gravity);
    let mass: Vec<f64> = model
        .area
        .iter()
        .map(|a| (a * opt.density).max(1e-9))
        .collect();
    let free: Vec<bool> = pinned.iter().map(|p| !p).collect();
    let mut report = DrapeReport::default();
    let mut f = vec![DVec3::ZERO; n];
    let mut rhs = vec![DVec3::ZERO; n];
    let mut dv = vec![DVec3::ZERO; n];
    for _ in 0..opt.steps {
        let t0 = std::time::Instant::now();
        assemble(model, x, v, &mass, g, h, opt, &mut f, &mut rhs);
        dv.iter_mut().for_each(|d| *d = DVec3::ZERO);
        let cg = pcg(
            &model.matrix,
            &rhs,
            &mut dv,
            &free,
            opt.cg_iterations,
            opt.cg_tolerance,
        );
        for i in 0..n {
            v[i] = if pinned[i] { DVec3::ZERO } else { v[i] + dv[i] };
        }
        let contacts = respond(
            model, col, x, v, hints, pinned, clearance, threshold, h, opt,
        );
        report.steps += 1;
        report.cg_iterations.push(cg.iterations);
        report.cg_residuals.push(cg.relative_residual);
        report.contacts.push(contacts);
        report.step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    report
}

/// Forces, Jacobians and the backward-Euler system `(M − h ∂f/∂v − h² ∂f/∂x) Δv = h (f + h ∂f/∂x v)`.
#[allow(clippy::too_many_arguments)]
fn assemble(
    model: &mut DrapeModel,
    x: &[DVec3],
    v: &[DVec3],
    mass: &[f64],
    g: DVec3,
    h: f64,
    opt: &DrapeOptions,
    f: &mut [DVec3],
    rhs: &mut [DVec3],
) {
    let a = &mut model.matrix;
    a.clear();
    for (i, fi) in f.iter_mut().enumerate() {
        *fi = g * mass[i] + model.external.get(i).copied().unwrap_or(DVec3::ZERO);
        a.diag[i] = DMat3::from_diagonal(DVec3::splat(mass[i]));
    }
    // Kx v accumulated into rhs as h² K v; start from zero.
    rhs.iter_mut().for_each(|r| *r = DVec3::ZERO);
    for s in &model.springs {
        let k = s.stiffness(opt);
        if k == 0.0 {
            continue;
        }
        let (i, j) = (s.ends[0] as usize, s.ends[1] as usize);
        let d = x[j] - x[i];
        let l = d.length();
        if l < 1e-12 {
            continue;
        }
        // Cloth buckles instead of resisting compression (Choi & Ko 2002): a compressed
        // spring pushes back with a small share of its stiffness, so it does not fold
        // the mesh at its own scale.
        let k = if l < s.rest {
            k * opt.compression_stiffness
        } else {
            k
        };
        let kd = k * opt.damping;
        let u = d / l;
        let uu = DMat3::from_cols(u * u.x, u * u.y, u * u.z);
        // Drop the transverse term under compression: it would make the matrix indefinite.
        let transverse = (1.0 - s.rest / l).max(0.0);
        let ks = (uu + (DMat3::IDENTITY - uu) * transverse) * k;
        let dvel = v[j] - v[i];
        let fs = u * (k * (l - s.rest) + kd * u.dot(dvel));
        f[i] += fs;
        f[j] -= fs;
        let kv = ks * dvel * (h * h);
        rhs[i] += kv;
        rhs[j] -= kv;
        let block = ks * (h * h) + uu * (kd * h);
        a.diag[i] += block;
        a.diag[j] += block;
        a.vals[s.slots[0]] -= block;
        a.vals[s.slots[1]] -= block;
    }
    for (r, fi) in rhs.iter_mut().zip(f.iter()) {
        *r = (*fi * h) + *r;
    }
}

/// Strain control by initial-velocity adjustment, folded into the collision response:
/// predict `p = x + h v`, hold every edge of `p` within the threshold (Gauss–Seidel),
/// push every predicted vertex out of the body, then set `v = (p − x) / h` with friction
/// on the tangential part at contacts, and advance `x = p`.
#[allow(clippy::too_many_arguments)]
fn respond(
    model: &DrapeModel,
    col: Colliders<'_>,
    x: &mut [DVec3],
    v: &mut [DVec3],
    hints: &mut [u32],
    pinned: &[bool],
    clearance: f64,
    threshold: f64,
    h: f64,
    opt: &DrapeOptions,
) -> usize {
    let n = x.len();
    let mut p: Vec<DVec3> = (0..n).map(|i| x[i] + v[i] * h).collect();
    let weight: Vec<f64> = pinned.iter().map(|&q| if q { 0.0 } else { 1.0 }).collect();
    let pa = AdjustOptions {
        threshold,
        compression: opt.compression,
        max_passes: opt.strain_passes,
        omega: 1.0,
        tolerance: 1e-4,
        stop_on_stall: false,
    };
    let mut normal = vec![None; n];
    let mut contacts = 0;
    // Strain control within the body's collision planes, then the exact collision response.
    let near = col.hits(&p, hints, clearance);
    let planes = collision_planes(&near, pinned, clearance);
    position_adjust_in_order(&mut p, &model.edges, &model.sweep, &weight, &pa, &planes);
    // The planes bound every predicted vertex after adjustment; the vertices resting on
    // theirs are the contacts (the dress round after the drape restores exactness).
    for i in 0..n {
        if let (false, Some(pl)) = (pinned[i], planes[i]) {
            if (p[i] - pl.point).dot(pl.normal) <= clearance * (1.0 + 1e-6) {
                contacts += 1;
                normal[i] = Some(pl.normal);
            }
        }
    }
    for i in 0..n {
        if pinned[i] {
            v[i] = DVec3::ZERO;
            continue;
        }
        let mut vel = (p[i] - x[i]) / h;
        if let Some(nrm) = normal[i] {
            let vn = nrm * vel.dot(nrm);
            vel = vn + (vel - vn) * (1.0 - opt.friction);
            if vel.dot(nrm) < 0.0 {
                vel -= nrm * vel.dot(nrm);
            }
        }
        v[i] = vel;
        x[i] = p[i];
    }
    contacts
}
