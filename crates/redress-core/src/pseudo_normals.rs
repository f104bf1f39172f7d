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
                        (a.dot(b) / l).clamp(-1.0, 1.0).acos()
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
