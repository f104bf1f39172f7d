//! Generalized winding number (Jacobson et al. 2013): `w(p) = Σ Ω_t(p) / 4π` over triangles,
//! with each solid angle by Van Oosterom & Strackee. Inside a closed mesh `w ≈ 1`, outside
//! `≈ 0`; where an LBS body passes through itself, `w ≈ 2`. The independent judge of
//! "inside" in the quality figures.
//!
//! Evaluated exactly, hierarchically (Jacobson et al. 2013, §3.2): the solid angle of a
//! patch of triangles depends only on its boundary curve for points outside any region
//! that holds both the patch and another surface with that boundary. Every node of a
//! bounding-volume hierarchy keeps the boundary of its triangles (directed edges that no
//! other triangle of the node cancels); for a point outside the node's box, the node's
//! triangles are replaced by a fan that closes that boundary from one of its vertices —
//! inside the box, so the identity holds — wherever the fan has fewer triangles than the
//! node. A closed mesh's root has no boundary at all: points outside its box cost nothing.
//! Same answers as the sum over every triangle (to rounding: tests compare against
//! [`winding_numbers_brute`]), some 20 times faster on a body: see [`winding_numbers`].

use crate::bvh::Bvh;
use crate::mesh::TriMesh;
use glam::DVec3;
use rayon::prelude::*;

/// Signed solid angle (steradians) of triangle `(a, b, c)` seen from `p`, Van Oosterom &
/// Strackee.
#[inline]
fn solid_angle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (a, b, c) = (a - p, b - p, c - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * num.atan2(den)
}

/// A mesh prepared for winding numbers: its hierarchy and, per node, the boundary of the
/// node's triangles where closing it takes fewer triangles than the node has.
pub struct WindingTree<'a> {
    mesh: &'a TriMesh,
    bvh: Bvh,
    /// Node `i`'s boundary edges are `edges[offsets[i]..offsets[i + 1]]`, directed as in
    /// the triangles, a repeated edge repeated.
    offsets: Vec<u32>,
    edges: Vec<[u32; 2]>,
    /// Whether node `i` is closed by its fan rather than opened (its fan is smaller).
    capped: Vec<bool>,
}

impl<'a> WindingTree<'a> {
    /// Build the hierarchy and the node boundaries of `mesh`.
    pub fn new(mesh: &'a TriMesh) -> Self {
        let bvh = Bvh::build(mesh);
        // Without triangles the hierarchy is one empty node with no children to read.
        let nodes = if mesh.faces.is_empty() {
            0
        } else {
            bvh.links.len()
        };
        let mut chains: Vec<Vec<Chain>> = vec![Vec::new(); nodes];
        let mut size = vec![0u32; nodes];
        let mut capped = vec![false; nodes];
        // Pre-order: children come after their parent, so a reverse sweep is bottom-up.
        for i in (0..nodes).rev() {
            let link = bvh.links[i];
            if link.count > 0 {
                let s = link.start_or_right as usize;
                let tris = &bvh.prims[s..s + link.count as usize];
                let mut edges: Vec<Chain> = tris
                    .iter()
                    .flat_map(|&t| {
                        let f = mesh.faces[t as usize];
                        [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])]
                    })
                    .filter(|(a, b)| a != b)
                    .map(|(a, b)| (key(a, b), if a < b { 1 } else { -1 }))
                    .collect();
                edges.sort_unstable_by_key(|e| e.0);
                chains[i] = merged(&edges, &[]);
                size[i] = link.count;
            } else {
                let (l, r) = (i + 1, link.start_or_right as usize);
                chains[i] = merged(&chains[l], &chains[r]);
                size[i] = size[l] + size[r];
            }
            let fan: u64 = chains[i].iter().map(|c| c.1.unsigned_abs() as u64).sum();
            capped[i] = fan < size[i] as u64;
        }
        let mut offsets = Vec::with_capacity(nodes + 1);
        offsets.push(0u32);
        let mut edges = Vec::new();
        for (chain, &c) in chains.iter().zip(&capped) {
            if c {
                for &(k, m) in chain {
                    let (lo, hi) = ((k >> 32) as u32, k as u32);
                    let e = if m > 0 { [lo, hi] } else { [hi, lo] };
                    edges.extend(std::iter::repeat_n(e, m.unsigned_abs() as usize));
                }
            }
            offsets.push(edges.len() as u32);
        }
        Self {
            mesh,
            bvh,
            offsets,
            edges,
            capped,
        }
    }

    /// Winding number at `p`.
    pub fn winding_number(&self, p: DVec3) -> f64 {
        if self.mesh.faces.is_empty() {
            return 0.0;
        }
        let mut sum = 0.0;
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(i) = stack.pop() {
            let i = i as usize;
            if self.capped[i] && self.outside_box(i, p) {
                let cap = &self.edges[self.offsets[i] as usize..self.offsets[i + 1] as usize];
                sum += self.fan(p, cap);
                continue;
            }
            let link = self.bvh.links[i];
            if link.count > 0 {
                let s = link.start_or_right as usize;
                for &t in &self.bvh.prims[s..s + link.count as usize] {
                    let [a, b, c] = self.mesh.corners(t as usize);
                    sum += solid_angle(p, a, b, c);
                }
            } else {
                stack.push(link.start_or_right);
                stack.push(i as u32 + 1);
            }
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Whether `p` lies strictly outside node `i`'s box (single-precision boxes are rounded
    /// outward, so outside it is outside the exact box).
    #[inline]
    fn outside_box(&self, i: usize, p: DVec3) -> bool {
        let b = &self.bvh.boxes[i];
        let (lo, hi) = (b.min, b.max);
        p.x < lo.x as f64
            || p.y < lo.y as f64
            || p.z < lo.z as f64
            || p.x > hi.x as f64
            || p.y > hi.y as f64
            || p.z > hi.z as f64
    }

    /// Solid angle of the fan from the first boundary vertex over the boundary `cap`.
    #[inline]
    fn fan(&self, p: DVec3, cap: &[[u32; 2]]) -> f64 {
        let Some(first) = cap.first() else {
            return 0.0;
        };
        let c = first[0];
        let pc = self.mesh.positions[c as usize];
        cap.iter()
            .filter(|e| e[0] != c && e[1] != c)
            .map(|e| {
                let a = self.mesh.positions[e[0] as usize];
                let b = self.mesh.positions[e[1] as usize];
                solid_angle(p, pc, a, b)
            })
            .sum()
    }
}

/// An undirected edge `key(a, b)` with its multiplicity in the chain: `+1` per `(lo, hi)`,
/// `−1` per `(hi, lo)`; a chain is sorted by key, zero multiplicities dropped.
type Chain = (u64, i32);

#[inline]
fn key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// The sum of two sorted chains (or of the runs of equal keys of one, with `b` empty):
/// an edge cancels its reverse.
fn merged(a: &[Chain], b: &[Chain]) -> Vec<Chain> {
    let mut out: Vec<Chain> = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let next = if j >= b.len() || (i < a.len() && a[i].0 <= b[j].0) {
            i += 1;
            a[i - 1]
        } else {
            j += 1;
            b[j - 1]
        };
        match out.last_mut() {
            Some(last) if last.0 == next.0 => last.1 += next.1,
            _ => {
                if out.last().is_some_and(|l| l.1 == 0) {
                    out.pop();
                }
                out.push(next);
            }
        }
    }
    if out.last().is_some_and(|l| l.1 == 0) {
        out.pop();
    }
    out
}

/// Winding number of `mesh` at each of `points` `(p, 3)` → `(p,)`, through a
/// [`WindingTree`], in parallel over points. Measured through `redress._core`, 2 cores,
/// on the female body in fight01 (26,756 triangles): the 1,797 dressed vertices of
/// female_sportsuit01 took 1,055 ms by the sum over every triangle and 47 ms here (19 ms
/// of it building the tree); the body's 13,380 vertices moved 3 mm along their normals,
/// 6.9 s and 0.25 s.
pub fn winding_numbers(mesh: &TriMesh, points: &[DVec3]) -> Vec<f64> {
    let tree = WindingTree::new(mesh);
    points.par_iter().map(|&p| tree.winding_number(p)).collect()
}

/// [`winding_numbers`] by the sum over every triangle: the oracle of the tests.
pub fn winding_numbers_brute(mesh: &TriMesh, points: &[DVec3]) -> Vec<f64> {
    let tris: Vec<[DVec3; 3]> = (0..mesh.faces.len()).map(|t| mesh.corners(t)).collect();
    points
        .par_iter()
        .map(|&p| {
            let sum: f64 = tris
                .iter()
                .map(|[a, b, c]| solid_angle(p, *a, *b, *c))
                .sum();
            sum / (4.0 * std::f64::consts::PI)
        })
        .collect()
}
