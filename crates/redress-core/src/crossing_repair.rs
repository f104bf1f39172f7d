//! The last repair of a dressed garment: the few edges still crossing the body (or a layer
//! beneath) after the closing recovery and the stretch cap get local moves, each kept only
//! where it leaves fewer crossings at the edges of the vertices it moves (none new), those
//! vertices outside and their edges within a stretch bound.
//!
//! The closing edge pushes move an edge's two ends by the mean of their edges' pushes, and
//! vertex recovery moves them back where the body is concave: in a narrow gap between two
//! body parts, or where a long edge's middle sinks into a bulge while its ends sit on the
//! far side of their neighbours, the two can undo each other's work to the end (traced on
//! held-out mixed poses, `bench/heldout.py`: after the closing pass, 9 of the 20 edges left
//! crossing on seed 7 dipped into the body twice, the middle of their first and last
//! crossings outside, so no push came at all). Here a move is judged by its outcome
//! instead: the edge's two ends lifted together, then with their other neighbours at half
//! the lift, then each end alone, by one, two and four times the lift that takes the
//! deepest inside stretch of the edge out along its closest-point normal (through a layer:
//! the crossed triangle's normal with one end behind it, else the deepest middle behind it).

use crate::collider::Colliders;
use crate::mesh::vertex_edge_rows;
use crate::position_adjust::Springs;
use crate::recover::between_balls;
use crate::surface::Surface;
use glam::DVec3;
use rayon::prelude::*;
use std::cell::OnceCell;

/// Passes over the edges still crossing (each retests the edges at the vertices moved).
pub const REPAIR_PASSES: usize = 3;

/// Multiples of an edge's lift that its ends are moved by, tried in order.
const LIFTS: [f64; 3] = [1.0, 2.0, 4.0];

/// Stretch `l / l0 - 1` that a move may take an edge at a moved vertex to (an edge already
/// beyond it may grow by [`REPAIR_GROWTH`] at most): the dress's default stretch cap.
pub const REPAIR_STRETCH: f64 = 0.2;

/// How much longer (share of its length) a move may make an edge at a moved vertex that
/// is already beyond [`REPAIR_STRETCH`]. Where edges still cross after the closing pass,
/// the garment is often stretched far past the cap already (2.7 at a crossing edge of
/// male_casualsuit01 on a held-out pose), and no lift keeps them all as long as they
/// were. Measured on held-out mixed poses (seeds 7 and 13, 32 cases each), edges crossing
/// the body outside self-contact in all: 20 / 5 without the repair, 13 / 2 with it at 0.2;
/// with a looser form of the bound (an edge within the cap could grow too) 14 / 3 at 0.05,
/// 12 / 2 at 0.2 and at 0.5. The 20 shared cases: stretch p99 and max unchanged at 0.2.
pub const REPAIR_GROWTH: f64 = 0.2;

/// Whether segment `a → b` crosses surface `s`.
#[inline]
fn crosses(s: &Surface, a: DVec3, b: DVec3) -> bool {
    s.bvh.segment_crosses(&s.mesh, a, b)
}

/// The surfaces of `col` (0 = body) that segment `a → b` crosses.
fn crossed<'a>(col: &'a Colliders<'a>, a: DVec3, b: DVec3) -> impl Iterator<Item = u32> + 'a {
    (0..col.count())
        .filter(move |&k| crosses(col.surface(k), a, b))
        .map(|k| k as u32)
}

/// The garment as the repair sees it: its springs and each vertex's `(neighbour, edge)`
/// rows ([`vertex_edge_rows`]).
struct Garment<'a> {
    springs: &'a Springs,
    offsets: Vec<u32>,
    rows: Vec<(u32, u32)>,
}

impl Garment<'_> {
    /// `v`'s `(neighbour, edge index)` pairs.
    fn at(&self, v: usize) -> &[(u32, u32)] {
        &self.rows[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }

    /// The crossings `(edge index, surface)` (sorted) of the edges at the vertices `vs`
    /// with the surfaces of `col`.
    fn crossing_at(&self, col: &Colliders<'_>, x: &[DVec3], vs: &[usize]) -> Vec<(u32, u32)> {
        let mut out: Vec<(u32, u32)> = vs
            .iter()
            .flat_map(|&v| self.at(v).iter().map(move |&(w, k)| (v, w, k)))
            .flat_map(|(v, w, k)| crossed(col, x[v], x[w as usize]).map(move |s| (k, s)))
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Whether the crossings of the edges at the vertices `vs` at `x` are fewer than
    /// `before` (sorted, as [`Garment::crossing_at`] gives them) and all among them; stops
    /// at the first new one.
    fn fewer_none_new(
        &self,
        col: &Colliders<'_>,
        x: &[DVec3],
        vs: &[usize],
        before: &[(u32, u32)],
    ) -> bool {
        let mut found: Vec<(u32, u32)> = Vec::new();
        for &v in vs {
            for &(w, k) in self.at(v) {
                for s in crossed(col, x[v], x[w as usize]) {
                    if before.binary_search(&(k, s)).is_err() {
                        return false;
                    }
                    if !found.contains(&(k, s)) {
                        found.push((k, s));
                    }
                }
            }
        }
        found.len() < before.len()
    }

    /// Whether every edge at the moved vertices of `was` `(vertex, position before)` is
    /// within [`REPAIR_STRETCH`] at `x`, or was beyond it and grew by [`REPAIR_GROWTH`] at
    /// most.
    fn within_stretch(&self, x: &[DVec3], was: &[(usize, DVec3)]) -> bool {
        let before = |v: usize| was.iter().find(|m| m.0 == v).map_or(x[v], |m| m.1);
        was.iter().all(|&(v, pv)| {
            self.at(v).iter().all(|&(w, k)| {
                let w = w as usize;
                let (now, was) = ((x[w] - x[v]).length(), (before(w) - pv).length());
                let cap = self.springs.rest[k as usize] * (1.0 + REPAIR_STRETCH);
                now <= cap || (was > cap && now <= was * (1.0 + REPAIR_GROWTH))
            })
        })
    }

    /// The moves tried for the edge `[i, j]`: `(vertex, share of the push)` lists, the two
    /// ends; the two ends with their other neighbours at half the push (a bump, not a
    /// spike: ends lifted by the depth of a bulge can stretch their short edges far past
    /// the cap); each end alone.
    fn movers(&self, [i, j]: [usize; 2], pinned: &[bool]) -> Vec<Vec<(usize, f64)>> {
        let mut bump = vec![(i, 1.0), (j, 1.0)];
        for &v in &[i, j] {
            for &(w, _) in self.at(v) {
                let w = w as usize;
                if !pinned[w] && !bump.iter().any(|m| m.0 == w) {
                    bump.push((w, 0.5));
                }
            }
        }
        vec![
            vec![(i, 1.0), (j, 1.0)],
            bump,
            vec![(i, 1.0)],
            vec![(j, 1.0)],
        ]
    }
}

/// Repair the edges of `springs` crossing the surfaces of `col` (the body, and the layers
/// beneath the garment): `x` `(n, 3)` metres, moved in place; `distance` `(n, S)` lower
/// bounds of the vertices' distances to each surface at `x` (metres, row-major, `S` =
/// `col.count()`, the body first; their magnitudes are used, 0 where unknown: an edge
/// whose ends lie farther from a surface, together, than it is long is not tested against
/// it); `pinned` `(n,)` vertices are never moved, nor are the edges at them repaired; a
/// moved vertex keeps at least half of `clearance` (metres) from the body and stays in
/// front of every layer whose side is trusted there; `lift` is how far outside (metres) a
/// move aims to take an edge's inside stretch. Returns the vertices moved, sorted.
pub fn repair_crossing_edges(
    col: Colliders<'_>,
    x: &mut [DVec3],
    springs: &Springs,
    distance: &[f64],
    pinned: &[bool],
    clearance: f64,
    lift: f64,
) -> Vec<usize> {
    let (offsets, rows) = vertex_edge_rows(x.len(), &springs.edges);
    let g = Garment {
        springs,
        offsets,
        rows,
    };
    let edges = &springs.edges;
    let free = |k: u32| {
        let e = edges[k as usize];
        !pinned[e[0] as usize] && !pinned[e[1] as usize]
    };
    let n_s = col.count();
    debug_assert_eq!(distance.len(), x.len() * n_s);
    let mut todo: Vec<u32> = (0..edges.len() as u32)
        .into_par_iter()
        .filter(|&k| {
            let (i, j) = (edges[k as usize][0] as usize, edges[k as usize][1] as usize);
            let (a, d) = (x[i], x[j] - x[i]);
            let len = d.length();
            free(k)
                && (0..n_s).any(|s| {
                    let (di, dj) = (distance[i * n_s + s].abs(), distance[j * n_s + s].abs());
                    if di + dj > len {
                        return false;
                    }
                    let (s0, s1) = between_balls(di, dj, len);
                    crosses(col.surface(s), a + d * s0, a + d * s1)
                })
        })
        .collect();
    let mut moved: Vec<usize> = Vec::new();
    for _ in 0..REPAIR_PASSES {
        let mut touched = Vec::new();
        for &k in &todo {
            let e = edges[k as usize];
            let ends = [e[0] as usize, e[1] as usize];
            if let Some(vs) = repair_one(&col, x, &g, pinned, ends, clearance, lift) {
                touched.extend(vs);
            }
        }
        if touched.is_empty() {
            break;
        }
        touched.sort_unstable();
        touched.dedup();
        moved.extend_from_slice(&touched);
        todo = g
            .crossing_at(&col, x, &touched)
            .into_iter()
            .map(|c| c.0)
            .collect();
        todo.dedup();
        todo.retain(|&k| free(k));
    }
    moved.sort_unstable();
    moved.dedup();
    moved
}

/// One candidate move of [`repair_one`].
struct Move {
    /// `(vertex, share of the lift)`.
    shares: Vec<(usize, f64)>,
    /// `(vertex, position)` before the move.
    was: Vec<(usize, DVec3)>,
    /// The crossings `(edge, surface)` of the edges at its vertices before the move
    /// (sorted), found at its first try.
    before: OnceCell<Vec<(u32, u32)>>,
}

impl Move {
    fn vertices(&self) -> Vec<usize> {
        self.was.iter().map(|m| m.0).collect()
    }

    /// Make the move by `push` on `x`; keep it and return `true` where it leaves fewer
    /// crossings at its vertices' edges, none new, its vertices outside (see
    /// [`outside`]) and their edges within the stretch bound; else undo it.
    fn try_push(
        &self,
        col: &Colliders<'_>,
        g: &Garment<'_>,
        x: &mut [DVec3],
        push: DVec3,
        clearance: f64,
    ) -> bool {
        let vs = self.vertices();
        let lift = |x: &mut [DVec3]| {
            for &(v, share) in &self.shares {
                x[v] += push * share;
            }
        };
        lift(x);
        // Cheapest tests first; the crossings before the move are found (at the positions
        // before it) only for a move that passes them.
        let mut kept =
            g.within_stretch(x, &self.was) && vs.iter().all(|&v| outside(col, x[v], clearance));
        if kept {
            if self.before.get().is_none() {
                self.undo(x);
                let _ = self.before.set(g.crossing_at(col, x, &vs));
                lift(x);
            }
            let before = self.before.get().map_or(&[][..], |b| &b[..]);
            // None new: the garment's edges in the body's self-contact zones cross it
            // anyway, and a move must not trade them for others.
            kept = !before.is_empty() && g.fewer_none_new(col, x, &vs, before);
        }
        if !kept {
            self.undo(x);
        }
        kept
    }

    /// Put its vertices back where they were before it.
    fn undo(&self, x: &mut [DVec3]) {
        for &(v, p) in &self.was {
            x[v] = p;
        }
    }
}

/// Whether `p` is at least half of `clearance` from the body and in front of every layer
/// whose side is trusted there ([`Colliders::trusted`]).
fn outside(col: &Colliders<'_>, p: DVec3, clearance: f64) -> bool {
    col.body.signed_closest(p, None).distance >= 0.5 * clearance
        && (1..col.count()).all(|k| {
            let h = col.closest_on(k, p, None);
            !col.trusted(k, &h) || h.distance >= 0.0
        })
}

/// One crossing edge with ends `[i, j]`: the first of its moves ([`Garment::movers`]) by
/// the first of [`LIFTS`] times its lift that [`Move::try_push`] keeps; returns the
/// vertices moved, `None` when none is kept (or the edge no longer crosses).
fn repair_one(
    col: &Colliders<'_>,
    x: &mut [DVec3],
    g: &Garment<'_>,
    pinned: &[bool],
    ends: [usize; 2],
    clearance: f64,
    lift: f64,
) -> Option<Vec<usize>> {
    let (a, b) = (x[ends[0]], x[ends[1]]);
    let push = deepest_lift(col.body, a, b, lift).or_else(|| {
        (1..col.count())
            .rev()
            .find_map(|k| layer_lift(col, k, a, b, lift))
    })?;
    let moves: Vec<Move> = g
        .movers(ends, pinned)
        .into_iter()
        .map(|shares| {
            let was: Vec<(usize, DVec3)> = shares.iter().map(|&(v, _)| (v, x[v])).collect();
            Move {
                shares,
                was,
                before: OnceCell::new(),
            }
        })
        .collect();
    for scale in LIFTS {
        for m in &moves {
            if m.try_push(col, g, x, push * scale, clearance) {
                return Some(m.vertices());
            }
        }
    }
    None
}

/// The lift of segment `a → b` that takes the deepest part of it inside the body `lift`
/// metres out: at the middle of the stretch between consecutive crossings that lies
/// deepest, its outward normal times `lift` plus that depth; `None` when no such middle is
/// inside (the edge does not cross the body, or only where the posed body overlaps itself
/// and the closest-point side says outside).
fn deepest_lift(body: &Surface, a: DVec3, b: DVec3, lift: f64) -> Option<DVec3> {
    let mut hits = Vec::new();
    body.bvh.segment_hits(&body.mesh, a, b, &mut hits);
    hits.sort_by(|p, q| p.total_cmp(q));
    let d = b - a;
    let deepest = hits
        .windows(2)
        .map(|w| body.signed_closest(a + d * (0.5 * (w[0] + w[1])), None))
        .min_by(|p, q| p.distance.total_cmp(&q.distance))?;
    (deepest.distance < 0.0).then(|| deepest.normal * (lift - deepest.distance))
}

/// The lift of segment `a → b` that takes it out in front of layer `k` of `col`, `lift`
/// metres: with one end behind the layer (an odd number of crossings), along the normal of
/// the triangle crossed first, by that end's depth behind its plane; else as
/// [`deepest_lift`], with the layer's one-sided closest-point side. `None` when `a → b`
/// does not cross the layer.
fn layer_lift(col: &Colliders<'_>, k: usize, a: DVec3, b: DVec3, lift: f64) -> Option<DVec3> {
    let layer = col.surface(k);
    let mut hits = Vec::new();
    layer.bvh.segment_hits_tri(&layer.mesh, a, b, &mut hits);
    hits.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
    let d = b - a;
    if hits.len() % 2 == 1 {
        let (t, tri) = hits[0];
        let n = layer.normals.face[tri as usize];
        let c = a + d * t;
        let behind = if d.dot(n) > 0.0 { a } else { b };
        return Some(n * (lift - (behind - c).dot(n)));
    }
    let deepest = hits
        .windows(2)
        .map(|w| col.closest_on(k, a + d * (0.5 * (w[0].0 + w[1].0)), Some(w[0].1)))
        .min_by(|p, q| p.distance.total_cmp(&q.distance))?;
    (deepest.distance < 0.0).then(|| deepest.normal * (lift - deepest.distance))
}
