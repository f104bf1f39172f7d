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
    let (lo, hi) = positions.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let size = (hi - lo).length();
    if size < MIN_SIZE {
        // Checked before the triangles: a mesh shrunk to 1e-200 was called degenerate.
        return Err(Error::InvalidMesh(format!(
            "{what} is {size:e} m across (every vertex within {MIN_SIZE:e} m of one point): \
             collapsed, or in a wrong unit"
        )));
    }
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

/// The largest coordinate magnitude accepted, metres (a thousand kilometres). Beyond it
/// squared lengths lose every digit a garment's millimetres need, and past about 1e154
/// they overflow: a 1e200-scaled mesh was called degenerate, not out of range.
pub const MAX_COORDINATE: f64 = 1e6;

/// The smallest mesh accepted (bounding-box diagonal), metres: a nanometre, far under any
/// garment piece (a 4 mm button binds) and above where squared areas underflow.
pub const MIN_SIZE: f64 = 1e-9;

/// Check that every coordinate is finite and within [`MAX_COORDINATE`].
pub fn validate_positions(positions: &[DVec3], what: &str) -> Result<()> {
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::InvalidMesh(format!(
            "{what} vertex {i} has a non-finite coordinate (NaN or inf)"
        )));
    }
    if let Some(i) = positions
        .iter()
        .position(|p| p.abs().max_element() > MAX_COORDINATE)
    {
        return Err(Error::InvalidMesh(format!(
            "{what} vertex {i} has a coordinate of {:e} m, beyond ±{MAX_COORDINATE:e} m \
             (a wrong unit or a corrupt file?)",
            positions[i].abs().max_element()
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

/// Six times the signed volume the triangles `faces` `(m, 3)` of `positions` `(n, 3)`
/// enclose (positive for a closed mesh wound counter-clockwise seen from outside; a hole
/// changes it little).
pub fn signed_volume6(positions: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|k| positions[k as usize]);
            a.dot(b.cross(c))
        })
        .sum()
}

/// Refuse `posed` `(n, 3)`, positions of `rest`'s triangles, when it is `rest`'s mirror
/// image: a pose turns and bends the limbs but keeps the body's handedness, so the enclosed
/// volume keeps its sign. A mirrored pose (one axis flipped, as between left- and
/// right-handed exports) was dressed without a word into a garment turned inside out: 10 cm
/// from the mirror image of the right dress (female_sportsuit01 × run01 with x flipped).
pub fn check_handedness(rest: &TriMesh, posed: &[DVec3], what: &str) -> Result<()> {
    let r = signed_volume6(&rest.positions, &rest.faces);
    let p = signed_volume6(posed, &rest.faces);
    if r * p < 0.0 {
        return Err(Error::InvalidMesh(format!(
            "{what} is a mirror image of the rest body (its volume has the other sign): \
             an axis flipped between left- and right-handed coordinates?"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle(scale: f64) -> Vec<DVec3> {
        vec![DVec3::ZERO, DVec3::X * scale, DVec3::Y * scale]
    }

    #[test]
    fn coordinates_beyond_the_limit_are_named() {
        let e = validate(&triangle(1e200), &[[0, 1, 2]], "garment").unwrap_err();
        assert!(
            e.to_string()
                .contains("vertex 1 has a coordinate of 1e200 m"),
            "{e}"
        );
        assert!(validate(&triangle(0.5 * MAX_COORDINATE), &[[0, 1, 2]], "garment").is_ok());
    }

    #[test]
    fn a_mesh_of_no_size_is_named_before_its_triangles() {
        for s in [0.0, 1e-200, 0.5 * MIN_SIZE] {
            let e = validate(&triangle(s), &[[0, 1, 2]], "rest body").unwrap_err();
            assert!(e.to_string().contains("across"), "{s}: {e}");
        }
        // A 4 mm button is a mesh like any other.
        assert!(validate(&triangle(0.004), &[[0, 1, 2]], "garment").is_ok());
    }
}
