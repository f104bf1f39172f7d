//! Queries: the closest point on the mesh to a point, and every crossing of a segment.

use super::wide::{EMPTY, LEAF};
use super::{Box32, Bvh};
use crate::mesh::TriMesh;
use crate::point_triangle::{closest_point_on_triangle, Feature};
use glam::{DVec3, Vec3A, Vec4};

/// The point `p` in single precision and the absolute slack (metres) that covers its
/// rounding and the single-precision box arithmetic, so that box tests stay conservative.
#[inline]
fn single(p: DVec3) -> (Vec3A, f64) {
    let slack = 4e-7 * (1.0 + p.abs().max_element());
    (Vec3A::new(p.x as f32, p.y as f32, p.z as f32), slack)
}

/// The single-precision squared distance beyond which a box cannot hold a point closer than
/// `sq_dist` (exact answers: the bound errs on the large side by the slack).
#[inline]
fn prune_bound(sq_dist: f64, slack: f64) -> f32 {
    if sq_dist.is_finite() {
        let r = sq_dist.sqrt() * (1.0 + 1e-6) + slack;
        (r * r * (1.0 + 1e-6)) as f32
    } else {
        f32::INFINITY
    }
}

/// The closest point on a mesh to a query point.
#[derive(Debug, Clone, Copy)]
pub struct ClosestHit {
    /// Triangle index.
    pub tri: u32,
    /// Barycentric coordinates in that triangle.
    pub bary: [f64; 3],
    /// The point, metres.
    pub point: DVec3,
    /// Squared distance to it, m².
    pub sq_dist: f64,
    /// The triangle feature it lies on.
    pub feature: Feature,
}

impl Bvh {
    /// Closest point on `mesh` to `p`. `hint` is a triangle likely to be close (the previous
    /// answer, say): it only sets the first upper bound, the answer is exact regardless.
    pub fn closest_point(&self, mesh: &TriMesh, p: DVec3, hint: Option<u32>) -> ClosestHit {
        let mut best = ClosestHit {
            tri: u32::MAX,
            bary: [1.0, 0.0, 0.0],
            point: DVec3::splat(f64::INFINITY),
            sq_dist: f64::INFINITY,
            feature: Feature::Face,
        };
        let test = |t: u32, best: &mut ClosestHit| {
            let [a, b, c] = mesh.corners(t as usize);
            let (q, w, f) = closest_point_on_triangle(p, a, b, c);
            let d = (q - p).length_squared();
            if d < best.sq_dist || (d == best.sq_dist && t < best.tri) {
                *best = ClosestHit {
                    tri: t,
                    bary: w,
                    point: q,
                    sq_dist: d,
                    feature: f,
                };
            }
        };
        if let Some(h) = hint {
            if (h as usize) < mesh.faces.len() {
                test(h, &mut best);
            }
        }
        let (p32, slack) = single(p);
        let mut bound = prune_bound(best.sq_dist, slack);
        let ps = [Vec4::splat(p32.x), Vec4::splat(p32.y), Vec4::splat(p32.z)];
        let wide = &self.wide;
        // Entries: a wide node or `LEAF | binary leaf`, with the squared distance to its box.
        // A pop pushes at most four, so the stack holds 3 per wide level plus one: 128 is
        // 42 wide levels, far deeper than the SAH tree of any mesh this handles.
        let mut stack: [(u32, f32); 128] = [(0, 0.0); 128];
        let mut sp = usize::from(!wide.child.is_empty());
        while sp > 0 {
            sp -= 1;
            let (node, d) = stack[sp];
            if d > bound {
                continue;
            }
            if node & LEAF != 0 {
                let link = self.links[(node & !LEAF) as usize];
                let s = link.start_or_right as usize;
                for k in s..s + link.count as usize {
                    if self.prim_boxes[k].sq_distance(p32) <= bound {
                        test(self.prims[k], &mut best);
                        bound = prune_bound(best.sq_dist, slack);
                    }
                }
                continue;
            }
            let n = node as usize;
            let dist = wide.sq_distances(n, &ps);
            // The children within the bound, pushed farthest first so the nearest is
            // searched first (and tightens the bound for the others).
            let mut near: [(f32, u32); 4] = [(0.0, 0); 4];
            let mut m = 0;
            for (&c, &dc) in wide.child[n].iter().zip(&dist) {
                if c != EMPTY && dc <= bound {
                    let mut j = m;
                    while j > 0 && near[j - 1].0 < dc {
                        near[j] = near[j - 1];
                        j -= 1;
                    }
                    near[j] = (dc, c);
                    m += 1;
                }
            }
            for &(dc, c) in &near[..m] {
                if sp < stack.len() {
                    stack[sp] = (c, dc);
                    sp += 1;
                }
            }
        }
        best
    }

    /// Every parameter `s` in `[0, 1]` at which segment `a → b` crosses a triangle of
    /// `mesh` (Möller–Trumbore), unsorted.
    pub fn segment_hits(&self, mesh: &TriMesh, a: DVec3, b: DVec3, out: &mut Vec<f64>) {
        out.clear();
        self.segment_visit(mesh, a, b, |s, _| {
            out.push(s);
            true
        });
    }

    /// Every crossing `(s, triangle)` of segment `a → b` with `mesh`, unsorted.
    pub fn segment_hits_tri(&self, mesh: &TriMesh, a: DVec3, b: DVec3, out: &mut Vec<(f64, u32)>) {
        out.clear();
        self.segment_visit(mesh, a, b, |s, t| {
            out.push((s, t));
            true
        });
    }

    /// Whether segment `a → b` crosses any triangle of `mesh` (stops at the first).
    pub fn segment_crosses(&self, mesh: &TriMesh, a: DVec3, b: DVec3) -> bool {
        let mut any = false;
        self.segment_visit(mesh, a, b, |_, _| {
            any = true;
            false
        });
        any
    }

    /// Calls `f(s, triangle)` at every crossing until it returns `false`.
    fn segment_visit(
        &self,
        mesh: &TriMesh,
        a: DVec3,
        b: DVec3,
        mut f: impl FnMut(f64, u32) -> bool,
    ) {
        let d = b - a;
        let (a32, slack_a) = single(a);
        let (b32, slack_b) = single(b);
        let seg = SlabRay::new(a32, b32, slack_a.max(slack_b) as f32);
        let wide = &self.wide;
        let lanes = seg.lanes();
        // Entries: a wide node or `LEAF | binary leaf` whose box the segment touches.
        let mut stack: [u32; 128] = [0; 128];
        let mut sp = usize::from(!wide.child.is_empty());
        while sp > 0 {
            sp -= 1;
            let node = stack[sp];
            if node & LEAF != 0 {
                let link = self.links[(node & !LEAF) as usize];
                let s = link.start_or_right as usize;
                for k in s..s + link.count as usize {
                    if !seg.hits(&self.prim_boxes[k]) {
                        continue;
                    }
                    let t = self.prims[k];
                    let [p0, p1, p2] = mesh.corners(t as usize);
                    if let Some(s) = segment_triangle(a, d, p0, p1, p2) {
                        if !f(s, t) {
                            return;
                        }
                    }
                }
                continue;
            }
            let n = node as usize;
            let hit = lanes.hits(&wide.lo[n], &wide.hi[n]);
            for (&c, &h) in wide.child[n].iter().zip(&hit) {
                if h && c != EMPTY && sp < stack.len() {
                    stack[sp] = c;
                    sp += 1;
                }
            }
        }
    }
}

/// A segment `a + s·(b − a), s ∈ [0, 1]` prepared for slab tests against [`Box32`]es grown
/// by a slack that covers the single-precision rounding (so no box it touches is missed).
struct SlabRay {
    a: Vec3A,
    inv: Vec3A,
    slack: Vec3A,
}

impl SlabRay {
    fn new(a: Vec3A, b: Vec3A, slack: f32) -> SlabRay {
        let d = b - a;
        // A (near) zero component gets a huge finite inverse, not ±∞: no ∞·0 NaN below.
        let inv = Vec3A::new(inv_or_huge(d.x), inv_or_huge(d.y), inv_or_huge(d.z));
        SlabRay {
            a,
            inv,
            slack: Vec3A::splat(slack),
        }
    }

    /// The segment splatted for four boxes at a time.
    fn lanes(&self) -> SlabLanes {
        let splat = |v: Vec3A| [Vec4::splat(v.x), Vec4::splat(v.y), Vec4::splat(v.z)];
        SlabLanes {
            a: splat(self.a),
            inv: splat(self.inv),
            slack: Vec4::splat(self.slack.x),
        }
    }

    #[inline]
    fn hits(&self, b: &Box32) -> bool {
        let t1 = (b.min - self.slack - self.a) * self.inv;
        let t2 = (b.max + self.slack - self.a) * self.inv;
        let lo = t1.min(t2).max_element().max(0.0);
        let hi = t1.max(t2).min_element().min(1.0);
        lo <= hi
    }
}

/// [`SlabRay`] against four boxes at once (lanes of a [`super::wide::Wide`] node).
struct SlabLanes {
    a: [Vec4; 3],
    inv: [Vec4; 3],
    slack: Vec4,
}

impl SlabLanes {
    /// Which of the four boxes `[x, y, z]` corners `lo`, `hi` the segment touches (an
    /// empty lane's inverted infinite box reads as touched: callers skip empty slots).
    #[inline]
    fn hits(&self, lo: &[Vec4; 3], hi: &[Vec4; 3]) -> [bool; 4] {
        let mut t_lo = Vec4::ZERO;
        let mut t_hi = Vec4::ONE;
        for k in 0..3 {
            let t1 = (lo[k] - self.slack - self.a[k]) * self.inv[k];
            let t2 = (hi[k] + self.slack - self.a[k]) * self.inv[k];
            t_lo = t_lo.max(t1.min(t2));
            t_hi = t_hi.min(t1.max(t2));
        }
        let m = t_lo.cmple(t_hi);
        [m.test(0), m.test(1), m.test(2), m.test(3)]
    }
}

#[inline]
fn inv_or_huge(x: f32) -> f32 {
    if x.abs() > 1e-30 {
        1.0 / x
    } else {
        1e30f32.copysign(x)
    }
}

/// Möller–Trumbore: the parameter `s ∈ [0, 1]` where `a + s·d` crosses triangle `(p0, p1, p2)`.
#[inline]
pub fn segment_triangle(a: DVec3, d: DVec3, p0: DVec3, p1: DVec3, p2: DVec3) -> Option<f64> {
    let e1 = p1 - p0;
    let e2 = p2 - p0;
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det.abs() < 1e-300 {
        return None;
    }
    let f = 1.0 / det;
    let s = a - p0;
    let u = f * s.dot(h);
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = f * d.dot(q);
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = f * e2.dot(q);
    (0.0..=1.0).contains(&t).then_some(t)
}

impl Bvh {
    /// The mesh vertex nearest to `p` (the paper's nearest-vertex rule):
    /// `(vertex index, a triangle using it, squared distance)`.
    pub fn closest_vertex(&self, mesh: &TriMesh, p: DVec3) -> (u32, u32, f64) {
        let mut best = (u32::MAX, u32::MAX, f64::INFINITY);
        let (p32, slack) = single(p);
        let mut bound = f32::INFINITY;
        let mut stack: [u32; 64] = [0; 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let i = stack[sp] as usize;
            if self.boxes[i].sq_distance(p32) > bound {
                continue;
            }
            let link = self.links[i];
            if link.count > 0 {
                let s = link.start_or_right as usize;
                for &t in &self.prims[s..s + link.count as usize] {
                    for &v in &mesh.faces[t as usize] {
                        let d = (mesh.positions[v as usize] - p).length_squared();
                        if d < best.2 || (d == best.2 && v < best.0) {
                            best = (v, t, d);
                        }
                    }
                }
                bound = prune_bound(best.2, slack);
            } else if sp < 63 {
                stack[sp] = link.start_or_right;
                stack[sp + 1] = (i + 1) as u32;
                sp += 2;
            }
        }
        best
    }
}
