//! The wrap by moving least squares: each garment vertex follows the affine map that best
//! carries the proxy vertices around it (and points a little out along their normals) from
//! their rest places to their posed ones (Schaefer et al. 2006, in 3D; weights fixed at
//! rest), instead of the one proxy triangle under it.
//!
//! The proxy holds its own edges within their band, not its triangles' shape: a triangle
//! whose one edge compresses while the others keep their length stretches across it, and
//! every garment edge inside it stretches with it. Following a weighted fit over the
//! neighbourhood spreads that over the neighbours. Measured before the wrapped garment's
//! recovery (female_sportsuit01, run01, a prototype with the samples' second point one mean
//! edge length out): at 7,033 vertices on a 3,000-vertex proxy the stretch p99 of the
//! wrapped garment 0.179 with the triangle under it, 0.115 with this (the proxy's own
//! 0.096); at 110,605 vertices 0.201 and 0.123. After the recovery, the four shared
//! garments subdivided to 34k–134k vertices × 5 poses (`bench/proxy_figures.py`): stretch
//! p99 mean 0.267 → 0.204, lower in every case, the worst stretch 52 → 18, inside 0.
//!
//! Where the proxy bends within the fit's support (an elbow, a folded cuff) an affine map
//! cuts the bend: on male_casualsuit03 subdivided to 39k vertices × fight02 the fit alone
//! left a wrapped stretch p99 of 0.54 against 0.43 on the triangle under it (with the normal
//! samples one mean edge length out: 1.49). So the normal samples lie a tenth of it out
//! ([`NORMAL_LEVER`]) and a vertex the fit moves farther than [`TRUST`] mean edge lengths
//! from its place on the triangle under it fades back to that place (0.40 there; on
//! female_sportsuit01 at 110k, 0.124 against 0.138 for the fade at 0.2).
//!
//! Every placement is a fixed linear combination of the posed proxy's vertices and vertex
//! normals, `x = Σ_k α_k y_k + β_k n_k`, worked out once at bind: a rigid motion of the
//! proxy moves the garment rigidly and the rest proxy gives back the rest garment (both
//! exactly, as an affine fit of an affine motion). Samples are the proxy vertices within
//! two rings of the closest proxy triangle's corners that face the way it faces (a fold's
//! other sheet is not mixed in: with it the stretch max at 110k vertices was 4.8, without
//! 1.4), weighted by a Wendland function of their distance with support twice the proxy's
//! mean edge length; each adds a second sample its mean edge length out along its normal,
//! which makes the fit well posed across the surface. A vertex whose samples do not make a
//! well-posed fit keeps the triangle under it ([`crate::wrap::wrapped`]).

use crate::bind::Anchor;
use crate::conform::{conform_point, RotationRule};
use crate::mesh::{unique_edges, vertex_adjacency};
use crate::surface::Surface;
use crate::wrap::wrapped_velocity;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Rings of proxy vertices around the closest triangle's corners that may take part.
pub const RINGS: usize = 2;
/// Support radius of the weights, in proxy mean edge lengths.
pub const SUPPORT: f64 = 2.0;
/// How far out along its normal a sample's second point lies, in proxy mean edge lengths.
pub const NORMAL_LEVER: f64 = 0.1;
/// Up to how far (in proxy mean edge lengths) the fit may move a vertex off the place the
/// triangle under it gives; the fit's share fades to none at this distance.
pub const TRUST: f64 = 0.4;

/// Garment vertices per block of [`MlsWrap`]'s terms.
const BLOCK: usize = 2048;

/// The moving-least-squares placement of every garment vertex on its proxy, in blocks of
/// [`BLOCK`] vertices (built and kept block by block: no second copy while it is made,
/// 16 bytes a term; about 14 terms a vertex).
#[derive(Debug, Clone, Default)]
pub struct MlsWrap {
    blocks: Vec<Block>,
    /// The proxy's mean edge length at bind, metres.
    pub edge_length: f64,
}

/// The terms of [`BLOCK`] garment vertices: vertex `i`'s are `offsets[i]..offsets[i + 1]`
/// (an empty row keeps the triangle under it), each a proxy vertex and its weights `α`
/// (on its posed position, metres) and `β` (on its unit normal, metres): `Σ α y + β n`.
#[derive(Debug, Clone, Default)]
struct Block {
    offsets: Vec<u32>,
    vertex: Vec<u32>,
    alpha: Vec<f64>,
    beta: Vec<f32>,
}

impl Block {
    fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }
}

impl MlsWrap {
    /// The placement of the garment `x` `(n, 3)`, metres, on the proxy `surface` in the same
    /// configuration; `anchors` `(n,)` are the garment's closest proxy triangles there
    /// ([`crate::wrap::wrap_map`]).
    pub fn new(surface: &Surface, x: &[DVec3], anchors: &[Anchor]) -> MlsWrap {
        let mesh = &surface.mesh;
        let p = mesh.positions.len();
        let edges = unique_edges(&mesh.faces);
        let adjacency = vertex_adjacency(p, &edges);
        let h = edges
            .iter()
            .map(|e| (mesh.positions[e[1] as usize] - mesh.positions[e[0] as usize]).length())
            .sum::<f64>()
            / edges.len().max(1) as f64;
        let blocks = x
            .par_chunks(BLOCK)
            .zip(anchors.par_chunks(BLOCK))
            .map(|(xs, anchors)| {
                let mut b = Block {
                    offsets: vec![0],
                    ..Block::default()
                };
                let mut near = Vec::new();
                for (&g, a) in xs.iter().zip(anchors) {
                    neighbourhood(surface, &adjacency, a.tri, &mut near);
                    fit(surface, &near, g, h, NORMAL_LEVER * h, &mut b);
                    b.offsets.push(b.vertex.len() as u32);
                }
                b
            })
            .collect();
        MlsWrap {
            blocks,
            edge_length: h,
        }
    }

    /// Whether garment vertex `i` has a fit (else it keeps the triangle under it).
    pub fn is_fitted(&self, i: usize) -> bool {
        self.blocks
            .get(i / BLOCK)
            .is_some_and(|b| !b.row(i % BLOCK).is_empty())
    }

    /// `f(block and row of vertex i, or none; its anchor)` for every garment vertex, in
    /// parallel over the blocks.
    fn per_vertex(
        &self,
        anchors: &[Anchor],
        f: impl Fn(Option<(&Block, std::ops::Range<usize>)>, &Anchor) -> DVec3 + Sync,
    ) -> Vec<DVec3> {
        let mut out = vec![DVec3::ZERO; anchors.len()];
        out.par_chunks_mut(BLOCK)
            .zip(anchors.par_chunks(BLOCK))
            .enumerate()
            .for_each(|(k, (out, anchors))| {
                let block = self.blocks.get(k);
                for (i, (o, a)) in out.iter_mut().zip(anchors).enumerate() {
                    let row = block.map(|b| (b, b.row(i))).filter(|(_, r)| !r.is_empty());
                    *o = f(row, a);
                }
            });
        out
    }

    /// The garment `(n, 3)` placed on the proxy `surface` moved to a pose; a vertex with no
    /// fit goes on its anchor's triangle (`anchors` `(n,)`, frame rule).
    pub fn place(&self, surface: &Surface, anchors: &[Anchor]) -> Vec<DVec3> {
        let y = &surface.mesh.positions;
        let n = &surface.normals.vertex;
        let reach = TRUST * self.edge_length;
        self.per_vertex(anchors, |row, a| {
            let on_triangle = conform_point(surface, a, RotationRule::Frame);
            let Some((b, row)) = row else {
                return on_triangle;
            };
            let mut fitted = DVec3::ZERO;
            for t in row {
                let v = b.vertex[t] as usize;
                fitted += y[v] * b.alpha[t] + n[v] * b.beta[t] as f64;
            }
            let share = 1.0 - (fitted - on_triangle).length() / reach;
            on_triangle + (fitted - on_triangle) * share.clamp(0.0, 1.0)
        })
    }

    /// The velocity `(n, 3)` of each placed vertex from the proxy's vertex velocities `v`
    /// `(p, 3)` (the normals' turning left out; the weights sum to one, so a translation is
    /// kept); a vertex with no fit takes its anchor's barycentric mean.
    pub fn velocities(&self, surface: &Surface, anchors: &[Anchor], v: &[DVec3]) -> Vec<DVec3> {
        let at = |k: u32| v.get(k as usize).copied().unwrap_or(DVec3::ZERO);
        self.per_vertex(anchors, |row, a| match row {
            Some((b, row)) => row.fold(DVec3::ZERO, |acc, t| acc + at(b.vertex[t]) * b.alpha[t]),
            None => wrapped_velocity(surface, a, v),
        })
    }
}

/// The proxy vertices `out` within [`RINGS`] rings of triangle `tri`'s corners whose normal
/// faces the way the triangle does.
fn neighbourhood(
    surface: &Surface,
    adjacency: &(Vec<u32>, Vec<u32>),
    tri: u32,
    out: &mut Vec<u32>,
) {
    out.clear();
    let Some(face) = surface.mesh.faces.get(tri as usize) else {
        return;
    };
    out.extend_from_slice(face);
    let mut start = 0;
    for _ in 0..RINGS {
        let end = out.len();
        for k in start..end {
            let v = out[k] as usize;
            let (lo, hi) = (adjacency.0[v] as usize, adjacency.0[v + 1] as usize);
            for &w in &adjacency.1[lo..hi] {
                if !out.contains(&w) {
                    out.push(w);
                }
            }
        }
        start = end;
    }
    let facing = surface.normals.face[tri as usize];
    out.retain(|&k| surface.normals.vertex[k as usize].dot(facing) > 0.0);
}

/// Wendland's C² weight of distance `d` with support `r`.
fn wendland(d: f64, r: f64) -> f64 {
    let q = d / r;
    if q >= 1.0 {
        0.0
    } else {
        (1.0 - q).powi(4) * (4.0 * q + 1.0)
    }
}

/// The terms of the affine fit at `g` over the samples of `near` (their point and a point
/// `lever` out along their normal) weighted with support [`SUPPORT`] times `h`, pushed onto
/// `out`; nothing when it is not well posed.
fn fit(surface: &Surface, near: &[u32], g: DVec3, h: f64, lever: f64, out: &mut Block) {
    let r = SUPPORT * h;
    let y = &surface.mesh.positions;
    let n = &surface.normals.vertex;
    // Samples: (vertex, is the normal sample, point, weight).
    let samples: Vec<(u32, bool, DVec3, f64)> = near
        .iter()
        .flat_map(|&k| {
            let p = y[k as usize];
            [(k, false, p), (k, true, p + n[k as usize] * lever)]
        })
        .map(|(k, off, p)| (k, off, p, wendland((p - g).length(), r)))
        .filter(|s| s.3 > 0.0)
        .collect();
    let total: f64 = samples.iter().map(|s| s.3).sum();
    if samples.len() < 4 || total.is_nan() || total <= 0.0 {
        return;
    }
    let centre = samples.iter().fold(DVec3::ZERO, |acc, s| acc + s.2 * s.3) / total;
    let mut m = DMat3::ZERO;
    for s in &samples {
        let d = s.2 - centre;
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z) * s.3;
    }
    // Well posed when no direction is (nearly) empty of samples.
    let scale = (m.x_axis.x + m.y_axis.y + m.z_axis.z) / 3.0;
    let det = m.determinant();
    if det.is_nan() || det <= 1e-9 * scale.powi(3) {
        return;
    }
    let u = m.inverse() * (g - centre);
    // A vertex's two samples come one after the other: one term for both.
    let mut beta = 0.0f64;
    for (j, s) in samples.iter().enumerate() {
        let c = s.3 / total + s.3 * (s.2 - centre).dot(u);
        if j == 0 || samples[j - 1].0 != s.0 {
            out.vertex.push(s.0);
            out.alpha.push(0.0);
            beta = 0.0;
        }
        if let Some(a) = out.alpha.last_mut() {
            *a += c;
        }
        if s.1 {
            beta += c * lever;
        }
        let last = j + 1 == samples.len() || samples[j + 1].0 != s.0;
        if last {
            out.beta.push(beta as f32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bind::anchor_at;
    use crate::mesh::TriMesh;
    use glam::DQuat;

    fn patch() -> TriMesh {
        crate::wrap::tests::patch_of(0.1)
    }

    fn garment_over(s: &Surface) -> (Vec<DVec3>, Vec<Anchor>) {
        let x: Vec<DVec3> = (0..200)
            .map(|k| {
                let (u, v) = (
                    0.1 + 0.8 * ((k * 37) % 200) as f64 / 200.0,
                    0.1 + 0.8 * k as f64 / 200.0,
                );
                DVec3::new(
                    u,
                    v,
                    0.1 * (u * 3.0).sin() * v + 0.01 + 0.01 * (k % 3) as f64,
                )
            })
            .collect();
        let anchors = x
            .iter()
            .map(|&p| {
                let hit = s.bvh.closest_point(&s.mesh, p, None);
                anchor_at(s, p, hit.tri, hit.bary)
            })
            .collect();
        (x, anchors)
    }

    #[test]
    fn the_rest_proxy_gives_back_the_garment_and_a_rigid_motion_moves_it_rigidly() {
        let mut s = Surface::new(patch());
        let (x, anchors) = garment_over(&s);
        let map = MlsWrap::new(&s, &x, &anchors);
        assert!(
            (0..x.len()).all(|i| map.is_fitted(i)),
            "every vertex fitted"
        );
        let back = map.place(&s, &anchors);
        // Exact but for β in single precision (well under a nanometre).
        for (a, b) in back.iter().zip(&x) {
            assert!((*a - *b).length() < 1e-9, "rest moved {a} -> {b}");
        }
        let q = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.8);
        let t = DVec3::new(0.3, -1.0, 2.0);
        let moved: Vec<DVec3> = s.mesh.positions.iter().map(|&p| q * p + t).collect();
        s.set_positions(&moved, "moved").expect("same topology");
        for (a, b) in map.place(&s, &anchors).iter().zip(&x) {
            assert!((*a - (q * *b + t)).length() < 1e-9);
        }
        let v = vec![DVec3::new(1.0, 2.0, 3.0); moved.len()];
        for w in map.velocities(&s, &anchors, &v) {
            assert!(
                (w - v[0]).length() < 1e-9,
                "a translation's velocity is kept: {w}"
            );
        }
    }

    #[test]
    fn a_stretch_of_the_proxy_along_one_axis_stretches_the_garment_along_it() {
        // An affine motion is followed exactly on the proxy; off it, the normals (which an
        // affine map does not carry as it carries points) decide, so only in-plane here.
        let mut s = Surface::new(patch());
        let (x, anchors) = garment_over(&s);
        let map = MlsWrap::new(&s, &x, &anchors);
        let on: Vec<DVec3> = anchors.iter().map(|a| s.point_at(a.tri, a.bary)).collect();
        let map_on = MlsWrap::new(&s, &on, &anchors);
        let stretched: Vec<DVec3> = s
            .mesh
            .positions
            .iter()
            .map(|p| DVec3::new(1.2 * p.x, p.y, p.z))
            .collect();
        s.set_positions(&stretched, "stretched")
            .expect("same topology");
        let placed = map_on.place(&s, &anchors);
        for (a, b) in placed.iter().zip(&on) {
            assert!(
                (a.x - 1.2 * b.x).abs() < 0.02 && (a.y - b.y).abs() < 0.02,
                "{a} vs {b}"
            );
        }
        assert_eq!(map.place(&s, &anchors).len(), x.len());
    }
}
