//! Angle-weighted pseudo-normals (Bærentzen & Aanæs 2005): the sign of
//! `(p − closest) · pseudo_normal(feature)` tells inside from outside for a closed mesh,
//! in concave places too, which a single vertex normal does not.

use crate::mesh::TriMesh;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// Normals of a mesh, all unit length.
#[derive(Debug, Clone, Default)]
pub struct PseudoNormals {
    /// Per triangle `(m,)`.
    pub face: Vec<DVec3>,
    /// Per vertex `(n,)`, incident face normals weighted by their corner angle.
    pub vertex: Vec<DVec3>,
    /// Per triangle `(m, 3)`: corner angles, radians (scratch of [`PseudoNormals::update`]).
    corner: Vec<[f64; 3]>,
}

/// For each triangle edge `k`, the triangle on the other side (`u32::MAX` on a border).
pub fn edge_neighbours(faces: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let mut map: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 3);
    for (t, f) in faces.iter().enumerate() {
        for k in 0..3 {
            map.insert((f[k], f[(k + 1) % 3]), t as u32);
        }
    }
    faces
        .iter()
        .map(|f| {
            let mut o = [u32::MAX; 3];
            for k in 0..3 {
                if let Some(&t) = map.get(&(f[(k + 1) % 3], f[k])) {
                    o[k] = t;
                }
            }
            o
        })
        .collect()
}

/// `acos(c)` for `c` in `[-1, 1]` within 2e-8 rad (Abramowitz & Stegun 4.4.46), for the
/// corner weights: the library `acos` of the body's 80,268 corners was most of what the
/// normals cost per pose. Measured on the female body in fight01 (scratch program, the two
/// interleaved, median of 60): one thread 3.48 → 2.18 ms, two threads 1.79 → 1.17 ms; the
/// vertex normals differ by at most 1.2e-7, far below what the sign test resolves (a point
/// that close to the surface is within the clearance anyway).
#[inline]
fn corner_angle(c: f64) -> f64 {
    const A: [f64; 8] = [
        1.570_796_305_0,
        -0.214_598_801_6,
        0.088_978_987_4,
        -0.050_174_304_6,
        0.030_891_881_0,
        -0.017_088_125_6,
        0.006_670_090_1,
        -0.001_262_491_1,
    ];
    let x = c.abs();
    // Estrin's scheme: half the dependent steps of Horner's (the loop is latency-bound).
    let (x2, x4) = (x * x, x * x * x * x);
    let p = (A[0] + A[1] * x)
        + x2 * (A[2] + A[3] * x)
        + x4 * ((A[4] + A[5] * x) + x2 * (A[6] + A[7] * x));
    let r = (1.0 - x).max(0.0).sqrt() * p;
    if c < 0.0 {
        std::f64::consts::PI - r
    } else {
        r
    }
}

impl PseudoNormals {
    /// The pseudo-normal of edge `k` (corner `k` to `k + 1`) of triangle `t`: the mean of
    /// the two face normals, `t`'s own on a border; `neighbours` from [`edge_neighbours`].
    /// Computed on demand: only queries that end on an edge need it, far fewer than the
    /// body's edges.
    #[inline]
    pub fn edge(&self, t: usize, k: usize, neighbours: &[[u32; 3]]) -> DVec3 {
        match neighbours[t][k] {
            u32::MAX => self.face[t],
            o => (self.face[t] + self.face[o as usize]).normalize_or_zero(),
        }
    }

    /// Compute the face and vertex normals of `mesh` (edge normals come from
    /// [`PseudoNormals::edge`]).
    pub fn new(mesh: &TriMesh) -> Self {
        let mut s = Self::default();
        s.update(mesh);
        s
    }

    /// Recompute in place for new positions (no allocation after the first call: this
    /// runs once per pose on the whole body).
    pub fn update(&mut self, mesh: &TriMesh) {
        let m = mesh.faces.len();
        self.face.resize(m, DVec3::ZERO);
        self.corner.resize(m, [0.0; 3]);
        // Per face: unit normal and the three corner angles (the costly part: in parallel).
        self.face
            .par_iter_mut()
            .zip(self.corner.par_iter_mut())
            .enumerate()
            .for_each(|(t, (n, w))| {
                let p = mesh.corners(t);
                let e = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
                *n = e[0].cross(-e[2]).normalize_or_zero();
                let len = e.map(|v| v.length());
                for k in 0..3 {
                    // Corner k lies between edge k (outgoing) and edge k + 2 (incoming).
                    let (a, b) = (e[k], -e[(k + 2) % 3]);
                    let l = len[k] * len[(k + 2) % 3];
                    w[k] = if l > 0.0 {
                        corner_angle((a.dot(b) / l).clamp(-1.0, 1.0))
                    } else {
                        0.0
                    };
                }
            });
        self.vertex.clear();
        self.vertex.resize(mesh.positions.len(), DVec3::ZERO);
        for (f, (n, w)) in mesh.faces.iter().zip(self.face.iter().zip(&self.corner)) {
            for k in 0..3 {
                self.vertex[f[k] as usize] += *n * w[k];
            }
        }
        for v in &mut self.vertex {
            *v = v.normalize_or_zero();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_angle_is_acos_within_its_bound() {
        for k in 0..=200_000 {
            let c = -1.0 + 2.0 * k as f64 / 200_000.0;
            assert!((corner_angle(c) - c.acos()).abs() < 2.5e-8, "{c}");
        }
    }
}
