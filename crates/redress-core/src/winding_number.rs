//! Generalized winding number (Jacobson et al. 2013): `w(p) = Σ Ω_t(p) / 4π` over triangles,
//! with each solid angle by Van Oosterom & Strackee. Inside a closed mesh `w ≈ 1`, outside
//! `≈ 0`; where an LBS body passes through itself, `w ≈ 2`. Exact, brute force, parallel
//! over points: it is the independent judge of "inside", not a hot path.

use crate::mesh::TriMesh;
use glam::DVec3;
use rayon::prelude::*;

/// Winding number of `mesh` at each of `points` `(p, 3)` → `(p,)`.
pub fn winding_numbers(mesh: &TriMesh, points: &[DVec3]) -> Vec<f64> {
    let tris: Vec<[DVec3; 3]> = (0..mesh.faces.len()).map(|t| mesh.corners(t)).collect();
    points
        .par_iter()
        .map(|&p| {
            let mut sum = 0.0;
            for [a, b, c] in &tris {
                let (a, b, c) = (*a - p, *b - p, *c - p);
                let (la, lb, lc) = (a.length(), b.length(), c.length());
                let num = a.dot(b.cross(c));
                let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
                sum += 2.0 * num.atan2(den);
            }
            sum / (4.0 * std::f64::consts::PI)
        })
        .collect()
}
