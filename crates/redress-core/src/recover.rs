//! Penetration recovery: a purely geometric pass that puts garment vertices, and the
//! middle of garment edges that pass through the body, back outside with a clearance.
//!
//! Inside/outside comes from the pseudo-normal of the closest feature (see
//! [`crate::pseudo_normals`]), which holds in armpits, crotch and bent elbows.

use crate::bvh::traverse::segment_triangle;
use crate::collider::Colliders;
use crate::surface::{SignedHit, Surface};
use glam::DVec3;
use rayon::prelude::*;

/// Alternating projections tried before a vertex is called pinched.
const GAP_PROJECTIONS: usize = 6;

/// Pushes out of the layers, per layer, before a vertex is left to the next round: a push
/// off one triangle of a wrinkled inner layer can land behind a neighbouring fold.
const LAYER_PUSHES: usize = 8;

/// What one recovery pass did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecoverCount {
    /// Vertices moved out.
    pub vertices: usize,
    /// Vertices newly found pinched between two overlapping body parts.
    pub pinched: usize,
}

/// Signed closest hits for all of `x`, in order; `hints` `(n,)` are updated.
pub fn signed_hits(surface: &Surface, x: &[DVec3], hints: &mut [u32]) -> Vec<SignedHit> {
    let hits: Vec<SignedHit> = x
        .par_iter()
        .zip(hints.par_iter())
        .map(|(&p, &h)| surface.signed_closest(p, Some(h)))
        .collect();
    for (h, s) in hints.iter_mut().zip(&hits) {
        *h = s.hit.tri;
    }
    hits
}

/// [`signed_hits`] with the points searched in `order` `(n,)` (a permutation of `0..n`):
/// a large garment's searches in a spatially coherent order ([`crate::search_order`]).
pub fn signed_hits_in_order(
    surface: &Surface,
    x: &[DVec3],
    hints: &mut [u32],
    order: &[u32],
) -> Vec<SignedHit> {
    let found: Vec<SignedHit> = order
        .par_iter()
        .map(|&i| surface.signed_closest(x[i as usize], Some(hints[i as usize])))
        .collect();
    let Some(&first) = found.first() else {
        return found;
    };
    let mut hits = vec![first; found.len()];
    for (&i, h) in order.iter().zip(found) {
        hints[i as usize] = h.hit.tri;
        hits[i as usize] = h;
    }
    hits
}

/// Where a vertex pinched in a body self-contact is kept: outside the body part it is
/// bound to, `(n, 3)` positions computed by the caller (e.g. from the distance map).
pub type PinTargets<'a> = &'a (dyn Fn(usize) -> DVec3 + Sync);

/// Move every vertex closer than `clearance` to the body (or inside it) to the closest
/// point plus `clearance` along the outward pseudo-normal. A vertex that is still inside
/// after that move sits where two body parts overlap: it is marked in `pinned` and put at
/// `pin_target(i)` instead. Pinned vertices are left alone.
pub fn recover_vertices(
    surface: &Surface,
    x: &mut [DVec3],
    hints: &mut [u32],
    pinned: &mut [bool],
    clearance: f64,
    pin_target: PinTargets<'_>,
) -> RecoverCount {
    recover_vertices_in(
        Colliders::body(surface),
        x,
        hints,
        pinned,
        clearance,
        pin_target,
    )
}

/// [`recover_vertices`] against every surface of `col`: each vertex is pushed out of the
/// outermost surface it violates, again (a push out of one can violate another) up to
/// 8 times per layer; one still inside the body after that is pinned.
/// `hints` `(n, S)`.
pub fn recover_vertices_in(
    col: Colliders<'_>,
    x: &mut [DVec3],
    hints: &mut [u32],
    pinned: &mut [bool],
    clearance: f64,
    pin_target: PinTargets<'_>,
) -> RecoverCount {
    let hits = col.hits(x, hints, clearance);
    recover_vertices_from(col, x, hints, pinned, clearance, pin_target, hits).0
}

/// [`recover_vertices_in`] from hits already found at `x`; also returns the hits with the
/// distance of every moved vertex set to a lower bound of its distance to the body where
/// it went, at most the clearance it was moved to (the plane of its old closest point
/// still bounds it; over layers the clearance), so later stages need not search again:
/// an edge's cull and the part of it searched ([`recover_edge_list`]) stay exact.
pub fn recover_vertices_from(
    col: Colliders<'_>,
    x: &mut [DVec3],
    hints: &mut [u32],
    pinned: &mut [bool],
    clearance: f64,
    pin_target: PinTargets<'_>,
    mut hits: Vec<SignedHit>,
) -> (RecoverCount, Vec<SignedHit>) {
    let moves: Vec<Move> = (0..x.len())
        .into_par_iter()
        .filter_map(|i| vertex_move(col, &hits[i], &hints[..], pinned, clearance, pin_target, i))
        .collect();
    let count = apply_moves(x, pinned, &mut hits, clearance, moves);
    (count, hits)
}

/// [`recover_vertices_from`] at the vertices `at` only (the others are left as they are):
/// after a few edge pushes on a large garment, the vertices they moved. Also returns the
/// vertices moved.
#[allow(clippy::too_many_arguments)]
pub fn recover_vertices_at(
    col: Colliders<'_>,
    x: &mut [DVec3],
    hints: &[u32],
    pinned: &mut [bool],
    clearance: f64,
    pin_target: PinTargets<'_>,
    hits: &mut [SignedHit],
    at: &[usize],
) -> (RecoverCount, Vec<usize>) {
    let moves: Vec<Move> = at
        .par_iter()
        .filter_map(|&i| vertex_move(col, &hits[i], hints, pinned, clearance, pin_target, i))
        .collect();
    let moved = moves.iter().map(|m| m.0).collect();
    (apply_moves(x, pinned, hits, clearance, moves), moved)
}

/// A vertex recovery's move: `(vertex, position, pinched, a lower bound of its distance
/// to the body there)`. The bound used to be the clearance itself, which a push into a
/// concave place (an armpit) does not reach: an edge test that trusts it can miss a
/// crossing.
type Move = (usize, DVec3, bool, f64);

/// Where vertex `i` (hit `h`) goes, and whether it is pinched there; `None` when it is
/// pinned or already `clearance` out. `hints` `(n, S)`.
fn vertex_move(
    col: Colliders<'_>,
    h: &SignedHit,
    hints: &[u32],
    pinned: &[bool],
    clearance: f64,
    pin_target: PinTargets<'_>,
    i: usize,
) -> Option<Move> {
    let s = col.count();
    let tol = clearance * 1e-3;
    if pinned[i] || h.distance >= clearance - tol {
        return None;
    }
    let hint = &hints[i * s..(i + 1) * s];
    let mut target = h.hit.point + h.normal * clearance;
    for _ in 0..LAYER_PUSHES * col.layers.len() {
        let again = col.closest(target, hint, clearance);
        if again.distance >= clearance - tol {
            break;
        }
        target = again.hit.point + again.normal * clearance;
    }
    // Pinched only where body parts overlap; a layer still violated is left to the edge
    // recovery and the next round.
    let again = if s == 1 {
        col.body.signed_closest(target, Some(h.hit.tri))
    } else {
        col.body.signed_closest(target, Some(hint[0]))
    };
    if again.distance >= 0.0 {
        // Over layers the hit that decides may be a layer's: its bound stays the clearance.
        let bound = if s == 1 { again.distance } else { clearance };
        return Some((i, target, false, bound));
    }
    // The push landed inside another part. Where the two parts leave a gap narrower than
    // twice the clearance, alternating projections with a shrinking clearance find a point
    // outside both; only a true overlap is a pinch.
    let mut t = again.hit.point + again.normal * (0.5 * clearance);
    for k in 2..GAP_PROJECTIONS + 2 {
        let h = col.body.signed_closest(t, Some(again.hit.tri));
        if h.distance >= 0.0 {
            let bound = if s == 1 { h.distance } else { clearance };
            return Some((i, t, false, bound));
        }
        t = h.hit.point + h.normal * (clearance * 0.5f64.powi(k as i32));
    }
    Some((i, pin_target(i), true, clearance))
}

/// Make the `moves` `(vertex, position, pinched)`: the moved vertices' hits get the
/// clearance as their distance, pinched ones are marked in `pinned`.
fn apply_moves(
    x: &mut [DVec3],
    pinned: &mut [bool],
    hits: &mut [SignedHit],
    clearance: f64,
    moves: Vec<Move>,
) -> RecoverCount {
    let mut count = RecoverCount::default();
    for (i, p, pinch, bound) in moves {
        x[i] = p;
        hits[i].distance = bound.min(clearance);
        if pinch {
            pinned[i] = true;
            count.pinched += 1;
        } else {
            count.vertices += 1;
        }
    }
    count
}

/// For every edge that passes through the body between two outside end points, move both
/// end points by the push that takes the middle of the inside stretch out to `clearance`.
/// `hits` are the vertices' current signed hits (to skip edges that cannot cross).
pub fn recover_edges(
    surface: &Surface,
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    distance: &[f64],
    pinned: &[bool],
    clearance: f64,
) -> usize {
    recover_edge_list(surface, x, edges, distance, pinned, clearance).len()
}

/// [`recover_edges`], returning the indices (into `edges`) of the edges pushed.
///
/// The push lifts the inside stretch of the edge off: along the mean of the outward
/// normals where it enters and leaves the body (the closest-point normal of its deepest
/// point can face sideways when the edge cuts through a limb), by that point's depth plus
/// the clearance.
pub fn recover_edge_list(
    surface: &Surface,
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    distance: &[f64],
    pinned: &[bool],
    clearance: f64,
) -> Vec<usize> {
    let pushes: Vec<Option<DVec3>> = edges
        .par_iter()
        .map_init(Vec::new, |buf, e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let (a, b) = (x[i], x[j]);
            let len = (b - a).length();
            if pinned[i] || pinned[j] || distance[i] + distance[j] > len {
                return None;
            }
            let (s0, s1) = between_balls(distance[i], distance[j], len);
            let d = b - a;
            surface
                .bvh
                .segment_hits_tri(&surface.mesh, a + d * s0, a + d * s1, buf);
            if buf.len() < 2 {
                return None;
            }
            // Each crossing's parameter on the whole edge, as a search of the whole edge
            // gives it (the part's own, scaled, differs in the last bits, and the dress
            // amplifies such differences to millimetres).
            for c in buf.iter_mut() {
                let [p0, p1, p2] = surface.mesh.corners(c.1 as usize);
                c.0 = segment_triangle(a, d, p0, p1, p2).unwrap_or(s0 + (s1 - s0) * c.0);
            }
            let first = buf.iter().min_by(|p, q| p.0.total_cmp(&q.0))?;
            let last = buf.iter().max_by(|p, q| p.0.total_cmp(&q.0))?;
            let mid = a + d * (0.5 * (first.0 + last.0));
            let h = surface.signed_closest(mid, None);
            if h.distance >= clearance {
                return None;
            }
            let across =
                surface.normals.face[first.1 as usize] + surface.normals.face[last.1 as usize];
            let dir = across
                .try_normalize()
                .filter(|d| d.dot(h.normal) > 0.0)
                .unwrap_or(h.normal);
            Some(dir * (clearance - h.distance))
        })
        .collect();
    let mut pushed = Vec::new();
    let mut ends: Vec<(u32, DVec3)> = Vec::new();
    for (k, (e, p)) in edges.iter().zip(pushes).enumerate() {
        if let Some(p) = p {
            pushed.push(k);
            ends.extend(e.iter().map(|&v| (v, p)));
        }
    }
    move_by_mean(x, ends);
    pushed
}

/// Move each vertex of `pushes` `(vertex, push)` by the mean of its pushes (in the order
/// given). Sparse: a sweep over a few edges of a large garment touches only their ends.
fn move_by_mean(x: &mut [DVec3], mut pushes: Vec<(u32, DVec3)>) {
    pushes.sort_by_key(|&(v, _)| v);
    for run in pushes.chunk_by(|a, b| a.0 == b.0) {
        let sum: DVec3 = run.iter().map(|&(_, p)| p).sum();
        x[run[0].0 as usize] += sum / run.len() as f64;
    }
}

/// The part `[s0, s1]` of an edge of length `len` (parameter 0 at one end, 1 at the other)
/// outside the open balls of radius `da` and `db` around its ends, which hold no body point
/// when the ends are that far from the body: only that part can cross it. The balls are
/// shrunk by a relative 1e-9 against the rounding of the distances. Searching only that
/// part (the segment search prunes on its box) took the first edge sweep of a 110k-vertex
/// garment wrapped onto its proxy from 19–26 to 10–13 ms (63k edges searched, 2 cores).
pub fn between_balls(da: f64, db: f64, len: f64) -> (f64, f64) {
    if len.is_nan() || len <= 0.0 {
        return (0.0, 1.0);
    }
    let shrink = 1.0 - 1e-9;
    let s0 = (da.max(0.0) * shrink / len).clamp(0.0, 1.0);
    let s1 = (1.0 - db.max(0.0) * shrink / len).clamp(s0, 1.0);
    (s0, s1)
}

/// Edges that cross a layer of `col`. An edge with its ends on both sides (an odd number
/// of crossings) has the end behind the layer pushed along the crossed triangle's normal to
/// `clearance` in front of its plane (moving it to the crossing point instead shortened
/// the edge to nothing and stretched its neighbours: measured on the shared layered pairs
/// × 5 poses, the outer layer's stretch p99 0.44–1.19 → 0.29–0.89, its crossing edges
/// 0.37% → 0.32% (female) and 0.09% → 0.09% (male) on average); an edge with both ends in
/// front that passes through a fold is pushed out like a body crossing. `hits` `(n, S)`
/// are the vertices' hits on every surface (from [`Colliders::all_hits`], to skip edges
/// that cannot cross).
///
/// No push moves a vertex toward the body (against the outward normal of its own closest
/// body point), nor an edge against the mean of its ends' ones: a layer folded in a pose
/// turns a fold's under sheet toward the body, and its one-sided side then sends the outer
/// layer down under the inner one (traced on the female pair × standing02: armpit vertices
/// pushed from 5 mm to 0.3 mm off the body, behind the inner layer). Measured on the shared
/// layered pairs × 5 poses (and again with the clearance 1e-5 m larger): outer edges
/// crossing the inner layer outside self-contact, mean 0.149% → 0.099% (0.176% → 0.125%),
/// poses at most 0.1%: 5 → 6 of 10 (6 → 7); the outer layer's stretch p99 mean 0.580 →
/// 0.545 (→ 0.535).
pub fn recover_layer_edges(
    col: Colliders<'_>,
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    hits: &[SignedHit],
    pinned: &[bool],
    clearance: f64,
) -> usize {
    recover_layer_edge_list(col, x, edges, hits, pinned, clearance).len()
}

/// [`recover_layer_edges`], returning the indices (into `edges`) of the edges pushed.
pub fn recover_layer_edge_list(
    col: Colliders<'_>,
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    hits: &[SignedHit],
    pinned: &[bool],
    clearance: f64,
) -> Vec<usize> {
    let s = col.count();
    if s == 1 {
        return Vec::new();
    }
    let pushes: Vec<[Option<(u32, DVec3)>; 2]> = edges
        .par_iter()
        .map_init(Vec::new, |buf, e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let mut out = [None, None];
            if pinned[i] && pinned[j] {
                return out;
            }
            // The outermost crossed layer decides.
            for k in (1..s).rev() {
                let (a, b) = (x[i], x[j]);
                let len = (b - a).length();
                if !col.may_reach(hits, i, j, k, len) {
                    continue;
                }
                let layer = col.surface(k);
                layer.bvh.segment_hits_tri(&layer.mesh, a, b, buf);
                if buf.is_empty() {
                    continue;
                }
                let d = b - a;
                if buf.len() % 2 == 1 {
                    let &(t, tri) = buf.iter().min_by(|p, q| p.0.total_cmp(&q.0)).unwrap();
                    let n = layer.normals.face[tri as usize];
                    let c = a + d * t;
                    let (v, p) = if d.dot(n) > 0.0 { (i, a) } else { (j, b) };
                    if !pinned[v] {
                        out[0] = Some((v as u32, n * (clearance - (p - c).dot(n))));
                    }
                } else {
                    let (lo, hi) = buf
                        .iter()
                        .fold((1.0f64, 0.0f64), |(lo, hi), &(t, _)| (lo.min(t), hi.max(t)));
                    let mid = a + d * (0.5 * (lo + hi));
                    let h = col.closest_on(k, mid, Some(buf[0].1));
                    let p = h.hit.point + h.normal * clearance - mid;
                    let outward = hits[i * s].normal + hits[j * s].normal;
                    if h.distance < clearance && p.dot(outward) >= 0.0 {
                        out = [
                            (!pinned[i]).then_some((i as u32, p)),
                            (!pinned[j]).then_some((j as u32, p)),
                        ];
                    }
                }
                break;
            }
            out
        })
        .collect();
    let mut pushed = Vec::new();
    let mut ends: Vec<(u32, DVec3)> = Vec::new();
    for (k, p) in pushes.into_iter().enumerate() {
        if p.iter().any(|q| q.is_some()) {
            pushed.push(k);
        }
        ends.extend(
            p.into_iter()
                .flatten()
                .filter(|&(v, d)| !d.dot(hits[v as usize * s].normal).lt(&0.0)),
        );
    }
    move_by_mean(x, ends);
    pushed
}

/// Over layers, the vertices left on the wrong side of a layer beneath: a vertex behind a
/// layer (its trusted one-sided distance below 0) with most of its edges through that
/// layer lies under it while its neighbours lie over it (a fold's flap, or an edge push
/// that overshot), which no edge push takes back out: each such push moves the vertex
/// along one crossed triangle's normal and the next sends it back. Each such vertex goes
/// to `clearance` in front of the layer's closest point, unless that puts it within
/// `clearance` of the body. `hits` `(n, S)` are the vertices' hits on every surface
/// ([`Colliders::all_hits`]). Returns the vertices moved.
///
/// Measured on the shared layered pairs × 5 poses (session 15 note): outer edges through
/// the inner layer outside self-contact, female × standing02 15 → 6 (a pole vertex of
/// valence 10 1.3 mm behind the inner layer held 9 of them), male × standing02 29 → 21;
/// the other poses unchanged.
pub fn recover_wrong_side(
    col: Colliders<'_>,
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    hits: &[SignedHit],
    pinned: &[bool],
    clearance: f64,
) -> usize {
    let s = col.count();
    if s == 1 {
        return 0;
    }
    // Only a vertex behind a layer can move: only its edges are tested.
    let behind: Vec<bool> = (0..x.len())
        .map(|v| {
            !pinned[v]
                && (1..s).any(|k| {
                    let h = &hits[v * s + k];
                    h.distance < 0.0 && col.trusted(k, h)
                })
        })
        .collect();
    // Per edge at such a vertex, the layer it crosses (the outermost), if any.
    let crossed: Vec<Option<usize>> = edges
        .par_iter()
        .map(|e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            if !(behind[i] || behind[j]) {
                return None;
            }
            let len = (x[j] - x[i]).length();
            (1..s).rev().find(|&k| {
                col.may_reach(hits, i, j, k, len) && {
                    let layer = col.surface(k);
                    layer.bvh.segment_crosses(&layer.mesh, x[i], x[j])
                }
            })
        })
        .collect();
    let mut count = vec![0u32; x.len() * s];
    let mut degree = vec![0u32; x.len()];
    for (e, c) in edges.iter().zip(&crossed) {
        for &v in e {
            degree[v as usize] += 1;
            if let Some(k) = *c {
                count[v as usize * s + k] += 1;
            }
        }
    }
    let moves: Vec<(usize, DVec3)> = (0..x.len())
        .into_par_iter()
        .filter_map(|v| {
            if !behind[v] {
                return None;
            }
            let k = (1..s).rev().find(|&k| {
                let c = count[v * s + k];
                c >= 2 && 2 * c > degree[v]
            })?;
            let h = &hits[v * s + k];
            if !(h.distance < 0.0 && col.trusted(k, h)) {
                return None;
            }
            let p = h.hit.point + h.normal * clearance;
            (col.body
                .signed_closest(p, Some(hits[v * s].hit.tri))
                .distance
                >= clearance)
                .then_some((v, p))
        })
        .collect();
    for &(v, p) in &moves {
        x[v] = p;
    }
    moves.len()
}
