//! Penetration recovery: a purely geometric pass that puts garment vertices, and the
//! middle of garment edges that pass through the body, back outside with a clearance.
//!
//! Inside/outside comes from the pseudo-normal of the closest feature (see
//! [`crate::pseudo_normals`]), which holds in armpits, crotch and bent elbows.

use crate::surface::{SignedHit, Surface};
use glam::DVec3;
use rayon::prelude::*;

/// What one recovery pass did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecoverCount {
    /// Vertices moved out.
    pub vertices: usize,
    /// Vertices newly found pinched between two overlapping body parts.
    pub pinched: usize,
    /// Edges whose middle was moved out.
    pub edges: usize,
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
    let hits = signed_hits(surface, x, hints);
    let tol = clearance * 1e-3;
    let moves: Vec<Option<(DVec3, bool)>> = (0..x.len())
        .into_par_iter()
        .map(|i| {
            let h = &hits[i];
            if pinned[i] || h.distance >= clearance - tol {
                return None;
            }
            let target = h.hit.point + h.normal * clearance;
            let again = surface.signed_closest(target, Some(h.hit.tri));
            if again.distance < 0.0 {
                Some((pin_target(i), true))
            } else {
                Some((target, false))
            }
        })
        .collect();
    let mut count = RecoverCount::default();
    for (i, m) in moves.into_iter().enumerate() {
        if let Some((p, pinch)) = m {
            x[i] = p;
            if pinch {
                pinned[i] = true;
                count.pinched += 1;
            } else {
                count.vertices += 1;
            }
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
    let pushes: Vec<Option<DVec3>> = edges
        .par_iter()
        .map_init(Vec::new, |buf, e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let (a, b) = (x[i], x[j]);
            if pinned[i] || pinned[j] || distance[i] + distance[j] > (b - a).length() {
                return None;
            }
            surface.bvh.segment_hits(&surface.mesh, a, b, buf);
            if buf.len() < 2 {
                return None;
            }
            let (lo, hi) = buf.iter().fold((1.0f64, 0.0f64), |(lo, hi), &s| (lo.min(s), hi.max(s)));
            let mid = a + (b - a) * (0.5 * (lo + hi));
            let h = surface.signed_closest(mid, None);
            (h.distance < clearance).then(|| h.hit.point + h.normal * clearance - mid)
        })
        .collect();
    let mut acc = vec![(DVec3::ZERO, 0u32); x.len()];
    let mut count = 0;
    for (e, p) in edges.iter().zip(pushes) {
        if let Some(p) = p {
            count += 1;
            for &v in e {
                acc[v as usize].0 += p;
                acc[v as usize].1 += 1;
            }
        }
    }
    for (xi, (p, c)) in x.iter_mut().zip(acc) {
        if c > 0 {
            *xi += p / c as f64;
        }
    }
    count
}
