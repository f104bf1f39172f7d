//! Triangle meshes: validation, unique edges and vertex adjacency.

use crate::error::{Error, Result};
use glam::DVec3;

/// A triangle mesh.
///
/// `positions : (n, 3)` metres; `faces : (m, 3)` 0-based vertex indices, counter-clockwise
/// seen from outside.
#[derive(Debug, Clone)]
pub struct TriMesh {
    /// Vertex positions, metres.
    pub positions: Vec<DVec3>,
    /// Triangles as vertex indices.
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Build a mesh after checking it (see [`validate`]). `what` names it in errors.
    pub fn new(positions: Vec<DVec3>, faces: Vec<[u32; 3]>, what: &str) -> Result<Self> {
        validate(&positions, &faces, what)?;
        Ok(Self { positions, faces })
    }

    /// The three corner positions of triangle `t`.
    #[inline]
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        let f = self.faces[t];
        [
            self.positions[f[0] as usize],
            self.positions[f[1] as usize],
            self.positions[f[2] as usize],
        ]
    }
}

/// Check that a mesh is usable: non-empty, finite, faces in range, no repeated corner,
/// no zero-area triangle.
pub fn validate(positions: &[DVec3], faces: &[[u32; 3]], what: &str) -> Result<()> {
    if positions.is_empty() {
        return Err(Error::InvalidMesh(format!("{what} has no vertices")));
    }
    if faces.is_empty() {
        return Err(Error::InvalidMesh(format!("{what} has no faces")));
    }
    validate_positions(positions, what)?;
    let n = positions.len() as u32;
    for (t, f) in faces.iter().enumerate() {
        if let Some(&bad) = f.iter().find(|&&i| i >= n) {
            return Err(Error::InvalidMesh(format!(
                "{what} face {t} indexes vertex {bad}, past its {n} vertices"
            )));
        }
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            return Err(Error::InvalidMesh(format!(
                "{what} face {t} repeats a vertex ({}, {}, {})",
                f[0], f[1], f[2]
            )));
        }
        let [a, b, c] = [f[0], f[1], f[2]].map(|i| positions[i as usize]);
        let area2 = (b - a).cross(c - a).length();
        let scale = (b - a).length_squared().max((c - a).length_squared());
        // Written so that NaN areas fail too.
        if area2.partial_cmp(&(1e-12 * scale)) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::InvalidMesh(format!(
                "{what} face {t} is degenerate (zero area)"
            )));
        }
    }
    Ok(())
}

/// Check that every coordinate is finite.
pub fn validate_positions(positions: &[DVec3], what: &str) -> Result<()> {
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::InvalidMesh(format!(
            "{what} vertex {i} has a non-finite coordinate (NaN or inf)"
        )));
    }
    Ok(())
}

/// Unique undirected edges `(e, 2)`, each as `[lo, hi]`, sorted.
pub fn unique_edges(faces: &[[u32; 3]]) -> Vec<[u32; 2]> {
    let mut e: Vec<[u32; 2]> = faces
        .iter()
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])].map(|(a, b)| [a.min(b), a.max(b)]))
        .collect();
    e.sort_unstable();
    e.dedup();
    e
}

/// For every unique edge (as returned by [`unique_edges`]), the triangles that share it
/// and the vertex opposite to the edge in each: `(edge index, [(tri, opposite vertex)])`.
pub fn edge_triangles(faces: &[[u32; 3]], edges: &[[u32; 2]]) -> Vec<Vec<(u32, u32)>> {
    let mut out = vec![Vec::new(); edges.len()];
    for (t, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            let key = [a.min(b), a.max(b)];
            if let Ok(e) = edges.binary_search(&key) {
                out[e].push((t as u32, c));
            }
        }
    }
    out
}

/// Vertex adjacency as compressed rows: neighbours of `v` are
/// `neighbors[offsets[v]..offsets[v + 1]]`.
pub fn vertex_adjacency(n: usize, edges: &[[u32; 2]]) -> (Vec<u32>, Vec<u32>) {
    let (offsets, rows) = vertex_edge_rows(n, edges);
    (offsets, rows.into_iter().map(|(w, _)| w).collect())
}

/// [`vertex_adjacency`] with each neighbour's edge: `v`'s `(neighbour, edge index)` pairs
/// are `rows[offsets[v]..offsets[v + 1]]`, in the order of `edges`.
pub fn vertex_edge_rows(n: usize, edges: &[[u32; 2]]) -> (Vec<u32>, Vec<(u32, u32)>) {
    let mut deg = vec![0u32; n + 1];
    for e in edges {
        deg[e[0] as usize + 1] += 1;
        deg[e[1] as usize + 1] += 1;
    }
    for i in 0..n {
        deg[i + 1] += deg[i];
    }
    let offsets = deg.clone();
    let mut fill = deg;
    let mut rows = vec![(0u32, 0u32); offsets[n] as usize];
    for (k, e) in edges.iter().enumerate() {
        for (v, w) in [(e[0], e[1]), (e[1], e[0])] {
            rows[fill[v as usize] as usize] = (w, k as u32);
            fill[v as usize] += 1;
        }
    }
    (offsets, rows)
}

/// Unit normal of triangle `f` on positions `x` (counter-clockwise seen from outside; zero
/// for a degenerate triangle).
pub fn face_normal(x: &[DVec3], f: &[u32; 3]) -> DVec3 {
    let [a, b, c] = f.map(|i| x[i as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// Edge lengths `(e,)` of `edges` on `positions`.
pub fn edge_lengths(positions: &[DVec3], edges: &[[u32; 2]]) -> Vec<f64> {
    edges
        .iter()
        .map(|e| (positions[e[1] as usize] - positions[e[0] as usize]).length())
        .collect()
}
