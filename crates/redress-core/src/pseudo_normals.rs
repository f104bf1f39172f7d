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
    /// Per triangle and edge `k` (corner `k` to `k + 1`): mean of the two face normals.
    pub edge: Vec<[DVec3; 3]>,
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
    /// Compute all normals of `mesh`; `neighbours` from [`edge_neighbours`].
    pub fn new(mesh: &TriMesh, neighbours: &[[u32; 3]]) -> Self {
        let mut s = Self::default();
        s.update(mesh, neighbours);
        s
    }

    /// Recompute in place for new positions.
    pub fn update(&mut self, mesh: &TriMesh, neighbours: &[[u32; 3]]) {
        // Per face: unit normal and the three corner angles (the costly part: in parallel).
        let per_face: Vec<(DVec3, [f64; 3])> = (0..mesh.faces.len())
            .into_par_iter()
            .map(|t| {
                let p = mesh.corners(t);
                let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
                let angle = |k: usize| {
                    let e1 = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                    let e2 = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                    e1.dot(e2).clamp(-1.0, 1.0).acos()
                };
                (n, [angle(0), angle(1), angle(2)])
            })
            .collect();
        self.face.clear();
        self.face.extend(per_face.iter().map(|f| f.0));
        self.vertex.clear();
        self.vertex.resize(mesh.positions.len(), DVec3::ZERO);
        for (f, (n, w)) in mesh.faces.iter().zip(&per_face) {
            for k in 0..3 {
                self.vertex[f[k] as usize] += *n * w[k];
            }
        }
        for v in &mut self.vertex {
            *v = v.normalize_or_zero();
        }
        let face = &self.face;
        self.edge = (0..mesh.faces.len())
            .into_par_iter()
            .map(|t| {
                let mut e = [face[t]; 3];
                for k in 0..3 {
                    let o = neighbours[t][k];
                    if o != u32::MAX {
                        e[k] = (face[t] + face[o as usize]).normalize_or_zero();
                    }
                }
                e
            })
            .collect();
    }
}
