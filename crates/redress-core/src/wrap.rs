//! The wrap: a large garment carried by its proxy ([`crate::proxy_mesh`]), the way a
//! render mesh follows a simulation cage (Maya's wrap deformer, Blender's Surface Deform).
//!
//! Each garment vertex is recorded on the proxy at rest as the body's distance map records
//! it on the body: the closest proxy point (triangle + barycentric) and the offset in the
//! proxy's local frame there ([`wrap_map`]); placed with the frame rule of
//! [`crate::conform`] ([`wrapped`]), which keeps the offsets' lengths and turns them with
//! the proxy, so a rigid motion of the proxy moves the garment rigidly. The dress places it
//! by [`crate::wrap_mls`] instead, which falls back on this placement.

use crate::bind::{anchor_at, Anchor, Binding};
use crate::conform::{conform, RotationRule};
use crate::point_triangle::closest_point_on_triangle;
use crate::surface::Surface;
use crate::wrap_mls::MlsWrap;
use glam::DVec3;
use rayon::prelude::*;

/// A garment's proxy: bound to the body like any garment, and the garment's place on it.
#[derive(Debug, Clone)]
pub struct Proxy {
    /// The proxy garment bound to the rest body (rest repair and distance map its own).
    pub binding: Binding,
    /// Garment vertex of each proxy vertex `(p,)`.
    pub vertices: Vec<u32>,
    /// The proxy at its bound rest positions: the reference of `wrap`.
    pub surface: Surface,
    /// Every garment vertex on `surface` `(n,)`: its closest proxy triangle.
    pub wrap: Vec<Anchor>,
    /// Every garment vertex's moving-least-squares placement on `surface`
    /// ([`crate::wrap_mls`]): how the dress places it.
    pub mls: MlsWrap,
    /// The garment's vertices `(n,)` in the order its body searches take them
    /// ([`crate::search_order::morton_order`] of the bound garment).
    pub order: Vec<u32>,
    /// The garment's working edges `(e, 2)` in that order ([`crate::search_order::edges_in_order`]).
    pub edges: Vec<[u32; 2]>,
}

/// Each garment vertex `x` `(n, 3)` on the proxy `surface`: its closest proxy point among
/// the triangles around `near[i]` (its [`nearest_proxy_vertex`]) and their neighbours, or on
/// the whole proxy where `near[i]` is `u32::MAX`.
/// The closest point on the whole proxy can be on another part of the garment where two
/// parts nearly touch (a sleeve on the torso under the arm, the legs at the crotch): the
/// simplified surface moves by more than the gap, and such a vertex then follows the
/// wrong part into the pose (measured on the shared garments subdivided to 27–134k
/// vertices: edges stretched 25–64 times their length).
pub fn wrap_map(surface: &Surface, x: &[DVec3], near: &[u32]) -> Vec<Anchor> {
    let rings = vertex_triangles(surface);
    let faces = &surface.mesh.faces;
    x.par_iter()
        .zip(near)
        .map_init(Vec::new, |cand: &mut Vec<u32>, (&p, &v)| {
            let hit = surface.bvh.closest_point(&surface.mesh, p, None);
            cand.clear();
            for &t in ring(&rings, v) {
                for &w in &faces[t as usize] {
                    cand.extend_from_slice(ring(&rings, w));
                }
            }
            if cand.is_empty() || cand.contains(&hit.tri) {
                return anchor_at(surface, p, hit.tri, hit.bary);
            }
            let (mut best, mut best_d, mut best_w) = (cand[0], f64::INFINITY, [1.0, 0.0, 0.0]);
            for &t in cand.iter() {
                let [a, b, c] = surface.mesh.corners(t as usize);
                let (q, w, _) = closest_point_on_triangle(p, a, b, c);
                let d = (q - p).length_squared();
                if d < best_d || (d == best_d && t < best) {
                    (best, best_d, best_w) = (t, d, w);
                }
            }
            anchor_at(surface, p, best, best_w)
        })
        .collect()
}

/// For every garment vertex `(n,)` of `x` `(n, 3)`, the proxy vertex (index into
/// `proxy_vertices`, the garment vertex of each proxy vertex) nearest along the garment's
/// `edges`: a multi-source Dijkstra over the garment mesh. A vertex of a piece that holds
/// no proxy vertex (one the simplifier took away whole) gets `u32::MAX`: then any proxy
/// triangle may take it.
pub fn nearest_proxy_vertex(x: &[DVec3], edges: &[[u32; 2]], proxy_vertices: &[u32]) -> Vec<u32> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = x.len();
    let (offsets, rows) = crate::mesh::vertex_adjacency(n, edges);
    let mut dist = vec![f64::INFINITY; n];
    let mut src = vec![u32::MAX; n];
    let mut heap = BinaryHeap::new();
    for (k, &v) in proxy_vertices.iter().enumerate() {
        if let Some(d) = dist.get_mut(v as usize) {
            *d = 0.0;
            src[v as usize] = k as u32;
            heap.push(Reverse((Ordered(0.0), v)));
        }
    }
    while let Some(Reverse((Ordered(d), v))) = heap.pop() {
        let v = v as usize;
        if d > dist[v] {
            continue;
        }
        for &w in &rows[offsets[v] as usize..offsets[v + 1] as usize] {
            let w = w as usize;
            let nd = d + (x[w] - x[v]).length();
            if nd < dist[w] {
                dist[w] = nd;
                src[w] = src[v];
                heap.push(Reverse((Ordered(nd), w as u32)));
            }
        }
    }
    src
}

/// An `f64` ordered for the heap (distances are finite and non-negative).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ordered(f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The triangles at each proxy vertex, as compressed rows `(offsets (p + 1,), triangles)`.
fn vertex_triangles(surface: &Surface) -> (Vec<u32>, Vec<u32>) {
    let p = surface.mesh.positions.len();
    let mut offsets = vec![0u32; p + 1];
    for f in &surface.mesh.faces {
        for &v in f {
            offsets[v as usize + 1] += 1;
        }
    }
    for i in 0..p {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut tris = vec![0u32; offsets[p] as usize];
    for (t, f) in surface.mesh.faces.iter().enumerate() {
        for &v in f {
            tris[fill[v as usize] as usize] = t as u32;
            fill[v as usize] += 1;
        }
    }
    (offsets, tris)
}

fn ring(rings: &(Vec<u32>, Vec<u32>), v: u32) -> &[u32] {
    let v = v as usize;
    match (rings.0.get(v), rings.0.get(v + 1)) {
        (Some(&a), Some(&b)) => &rings.1[a as usize..b as usize],
        _ => &[],
    }
}

/// The garment `(n, 3)` placed on the proxy `surface` moved to a pose.
pub fn wrapped(surface: &Surface, wrap: &[Anchor]) -> Vec<DVec3> {
    conform(surface, wrap, RotationRule::Frame)
}

/// The velocity of the wrap point `a`: the proxy's vertex velocities `v` `(p, 3)`
/// interpolated at its barycentric coordinates.
pub fn wrapped_velocity(surface: &Surface, a: &Anchor, v: &[DVec3]) -> DVec3 {
    let f = surface.mesh.faces[a.tri as usize];
    (0..3).fold(DVec3::ZERO, |acc, k| {
        acc + v.get(f[k] as usize).copied().unwrap_or(DVec3::ZERO) * a.bary[k]
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::mesh::TriMesh;
    use glam::DQuat;
    use rand::{Rng, SeedableRng};

    /// A wavy 9 × 9 patch over the unit square, `amplitude` high, counter-clockwise seen
    /// from +z.
    pub(crate) fn patch_of(amplitude: f64) -> TriMesh {
        let mut positions = Vec::new();
        for i in 0..=8 {
            for j in 0..=8 {
                let (u, v) = (i as f64 / 8.0, j as f64 / 8.0);
                positions.push(DVec3::new(u, v, amplitude * (u * 3.0).sin() * v));
            }
        }
        let id = |i: usize, j: usize| (i * 9 + j) as u32;
        let mut faces = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriMesh { positions, faces }
    }

    fn patch() -> TriMesh {
        patch_of(0.3)
    }

    #[test]
    fn wrap_reproduces_the_points_and_follows_a_rigid_motion() {
        let mut s = Surface::new(patch());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x: Vec<DVec3> = (0..500)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.05..0.95),
                    rng.gen_range(0.05..0.95),
                    rng.gen_range(-0.05..0.35),
                )
            })
            .collect();
        // Any triangle reproduces the point (the offset is kept whole); the middle vertex's
        // rings hold the closest for most points.
        let near = vec![40u32; x.len()];
        let w = wrap_map(&s, &x, &near);
        for (a, b) in wrapped(&s, &w).iter().zip(&x) {
            assert!((*a - *b).length() < 1e-12, "{a} vs {b}");
        }
        let q = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 1.1);
        let t = DVec3::new(0.3, -2.0, 5.0);
        let moved: Vec<DVec3> = s.mesh.positions.iter().map(|&p| q * p + t).collect();
        s.set_positions(&moved, "proxy").unwrap();
        for (a, b) in wrapped(&s, &w).iter().zip(&x) {
            assert!((*a - (q * *b + t)).length() < 1e-9, "{a} vs {}", q * *b + t);
        }
        // A proxy moving at one velocity carries every wrap point at it.
        let v = vec![DVec3::new(0.1, 0.2, -0.3); s.mesh.positions.len()];
        for a in &w {
            assert!((wrapped_velocity(&s, a, &v) - v[0]).length() < 1e-12);
        }
    }

    #[test]
    fn a_point_follows_its_own_sheet_where_another_is_closer() {
        // Two parallel sheets 10 mm apart, one garment; the points lie 6 mm above the lower
        // sheet (4 mm under the upper one) and belong to the lower one along the mesh.
        let mut m = patch();
        m.positions.iter_mut().for_each(|p| p.z = 0.0);
        let lower = m.positions.len() as u32;
        let mut upper = m.clone();
        upper.positions.iter_mut().for_each(|p| p.z = 0.01);
        m.positions.extend(upper.positions.iter().copied());
        m.faces
            .extend(upper.faces.iter().map(|f| f.map(|i| i + lower)));
        let s = Surface::new(m.clone());
        let x: Vec<DVec3> = (0..lower as usize)
            .map(|i| m.positions[i] + DVec3::new(0.0, 0.0, 0.006))
            .collect();
        let edges = crate::mesh::unique_edges(&m.faces[..m.faces.len() / 2]);
        let all: Vec<u32> = (0..2 * lower).collect();
        // The garment: the points, with the lower sheet's edges; the proxy: both sheets.
        let near = nearest_proxy_vertex(&x, &edges, &all[..lower as usize]);
        let w = wrap_map(&s, &x, &near);
        let half = (m.faces.len() / 2) as u32;
        assert!(
            w.iter().all(|a| a.tri < half),
            "a point went to the upper sheet"
        );
        let plain = crate::bind::distance_map(&s, &x, crate::bind::AnchorRule::Surface);
        assert!(
            plain.iter().all(|a| a.tri >= half),
            "the closest point is the upper sheet's"
        );
    }

    #[test]
    fn a_piece_without_proxy_vertices_is_wrapped_on_the_whole_proxy() {
        let s = Surface::new(patch());
        // Two points joined by an edge, no proxy vertex among them.
        let x = vec![DVec3::new(0.5, 0.5, 0.4), DVec3::new(0.52, 0.5, 0.4)];
        let near = nearest_proxy_vertex(&x, &[[0, 1]], &[]);
        assert_eq!(near, vec![u32::MAX; 2]);
        let w = wrap_map(&s, &x, &near);
        let plain = crate::bind::distance_map(&s, &x, crate::bind::AnchorRule::Surface);
        for (a, b) in w.iter().zip(&plain) {
            assert_eq!(a.tri, b.tri);
        }
    }
}
