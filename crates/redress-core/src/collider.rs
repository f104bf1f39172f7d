//! A collider made of several surfaces: the closed body plus zero or more open layer
//! surfaces (garments worn underneath), each with its own hierarchy and pseudo-normals.
//!
//! Against the body, inside/outside is the pseudo-normal sign of the closest feature. An
//! open layer has no inside; its side is the same sign taken one-sided with the layer's
//! outward orientation (garment triangles face away from the body), and it is only
//! trusted where the closest feature is not on the layer's border and the point is within
//! [`Colliders::reach`] of it — elsewhere the layer is ignored for that point.
//!
//! Hints (the triangle last found closest) are kept per vertex and surface, flattened
//! `(n, S)` row-major with `S = 1 + layers`, so with no layer they are the body hints.

use crate::surface::{SignedHit, Surface};
use glam::DVec3;
use rayon::prelude::*;

/// How far (metres) a layer's side is trusted from it.
pub const LAYER_REACH: f64 = 0.03;

/// A borrowed view of the body and the layers over it, inner to outer.
#[derive(Debug, Clone, Copy)]
pub struct Colliders<'a> {
    /// The closed body.
    pub body: &'a Surface,
    /// Open layer surfaces, inner to outer.
    pub layers: &'a [Surface],
    /// How far a layer's side is trusted, metres.
    pub reach: f64,
}

impl<'a> Colliders<'a> {
    /// The body alone.
    pub fn body(body: &'a Surface) -> Self {
        Self {
            body,
            layers: &[],
            reach: LAYER_REACH,
        }
    }

    /// The body with `layers` over it.
    pub fn new(body: &'a Surface, layers: &'a [Surface]) -> Self {
        Self {
            body,
            layers,
            reach: LAYER_REACH,
        }
    }

    /// Number of surfaces `S` (body + layers).
    #[inline]
    pub fn count(&self) -> usize {
        1 + self.layers.len()
    }

    /// Surface `k` (0 = body).
    #[inline]
    pub fn surface(&self, k: usize) -> &'a Surface {
        if k == 0 {
            self.body
        } else {
            &self.layers[k - 1]
        }
    }

    /// Whether the segment between points `i` and `j` (`len` apart) can reach surface `k`,
    /// from the points' hits `hits` `(n, S)` on every surface: a segment whose ends lie
    /// farther from a surface, together, than it is long cannot touch it (every point of it
    /// is within `len` of both ends), so only the others need a segment test.
    #[inline]
    pub fn may_reach(&self, hits: &[SignedHit], i: usize, j: usize, k: usize, len: f64) -> bool {
        let s = self.count();
        hits[i * s + k].distance.abs() + hits[j * s + k].distance.abs() <= len
    }

    /// Whether the side of `h` (a hit on surface `k`) is to be believed.
    #[inline]
    pub fn trusted(&self, k: usize, h: &SignedHit) -> bool {
        k == 0 || (h.distance.abs() < self.reach && !self.layers[k - 1].on_border(&h.hit))
    }

    /// Of the per-surface hits `hs` `(S,)` of one point, the one that decides: the
    /// outermost trusted surface closer than `clearance` (or behind it), else the closest
    /// trusted one. A push out of the outermost violated surface is out of the ones under it.
    #[inline]
    pub fn pick(&self, hs: &[SignedHit], clearance: f64) -> SignedHit {
        let mut best = hs[0];
        let mut violated = best.distance < clearance;
        for (k, h) in hs.iter().enumerate().skip(1) {
            if !self.trusted(k, h) {
                continue;
            }
            if h.distance < clearance {
                best = *h;
                violated = true;
            } else if !violated && h.distance < best.distance {
                best = *h;
            }
        }
        best
    }

    /// Hit of `p` on surface `k` with a likely triangle `hint`.
    #[inline]
    pub fn closest_on(&self, k: usize, p: DVec3, hint: Option<u32>) -> SignedHit {
        let mut h = self.surface(k).signed_closest(p, hint);
        h.surface = k as u32;
        h
    }

    /// The deciding hit of `p` (see [`Colliders::pick`]); `hints` `(S,)` are likely
    /// triangles (or empty).
    #[inline]
    pub fn closest(&self, p: DVec3, hints: &[u32], clearance: f64) -> SignedHit {
        if self.layers.is_empty() {
            return self.body.signed_closest(p, hints.first().copied());
        }
        let hs: Vec<SignedHit> = (0..self.count())
            .map(|k| self.closest_on(k, p, hints.get(k).copied()))
            .collect();
        self.pick(&hs, clearance)
    }

    /// `p` pushed out of every layer it is trusted to be behind (or closer than
    /// `clearance` to), outermost last, twice over; the body is not looked at.
    pub fn out_of_layers(&self, mut p: DVec3, clearance: f64) -> DVec3 {
        for _ in 0..2 {
            for k in 1..self.count() {
                let h = self.closest_on(k, p, None);
                if self.trusted(k, &h) && h.distance < clearance {
                    p = h.hit.point + h.normal * clearance;
                }
            }
        }
        p
    }

    /// Hits of every point of `x` `(n,)` on every surface, flattened `(n, S)`; `hints`
    /// `(n, S)` are updated.
    pub fn all_hits(&self, x: &[DVec3], hints: &mut [u32]) -> Vec<SignedHit> {
        let s = self.count();
        debug_assert_eq!(hints.len(), x.len() * s);
        if s == 1 {
            return crate::recover::signed_hits(self.body, x, hints);
        }
        let hits: Vec<SignedHit> = x
            .par_iter()
            .zip(hints.par_chunks(s))
            .flat_map_iter(|(&p, h)| (0..s).map(move |k| self.closest_on(k, p, Some(h[k]))))
            .collect();
        for (h, r) in hints.iter_mut().zip(&hits) {
            *h = r.hit.tri;
        }
        hits
    }

    /// The deciding hit of every point of `x` `(n,)` (see [`Colliders::pick`]); `hints`
    /// `(n, S)` are updated.
    pub fn hits(&self, x: &[DVec3], hints: &mut [u32], clearance: f64) -> Vec<SignedHit> {
        if self.layers.is_empty() {
            return crate::recover::signed_hits(self.body, x, hints);
        }
        let s = self.count();
        self.all_hits(x, hints)
            .par_chunks(s)
            .map(|hs| self.pick(hs, clearance))
            .collect()
    }
}

/// Every surface's hits of the points of a garment that moves a little at a time (over
/// layers, one per adjustment/recovery run: its rounds, the layer edge sweeps of
/// [`HitCache::at`], the last recovery), searched again only for the rows asked for whose
/// point moved since their last search. A search's answer does not depend on its hint (the
/// closest triangle, ties to the lowest index), so a row kept is the row a new search
/// would give. Searching every edge end again before each sweep made the closing layer
/// sweeps most of a layered dress's cost (measured in the session 15 note).
#[derive(Debug, Clone, Default)]
pub struct HitCache {
    all: Vec<SignedHit>,
    searched: Vec<DVec3>,
}

impl HitCache {
    /// The hits `(n, S)` on every surface; the rows of the ends of `edges` are current for
    /// `x` `(n, 3)` (searched again where the point moved, `hints` `(n, S)` updated), the
    /// others hold whatever they last held.
    pub fn at(
        &mut self,
        col: &Colliders<'_>,
        x: &[DVec3],
        hints: &mut [u32],
        edges: &[[u32; 2]],
    ) -> &[SignedHit] {
        let ends: Vec<u32> = edges.iter().flatten().copied().collect();
        self.rows(col, x, hints, ends)
    }

    /// [`HitCache::at`] with every row current.
    pub fn every(&mut self, col: &Colliders<'_>, x: &[DVec3], hints: &mut [u32]) -> &[SignedHit] {
        self.rows(col, x, hints, (0..x.len() as u32).collect())
    }

    /// The deciding hit of every point (see [`Colliders::pick`]), every row current.
    pub fn picked(
        &mut self,
        col: &Colliders<'_>,
        x: &[DVec3],
        hints: &mut [u32],
        clearance: f64,
    ) -> Vec<SignedHit> {
        let s = col.count();
        self.every(col, x, hints)
            .par_chunks(s)
            .map(|hs| col.pick(hs, clearance))
            .collect()
    }

    fn rows(
        &mut self,
        col: &Colliders<'_>,
        x: &[DVec3],
        hints: &mut [u32],
        mut rows: Vec<u32>,
    ) -> &[SignedHit] {
        let s = col.count();
        if self.searched.len() != x.len() {
            self.searched = vec![DVec3::NAN; x.len()];
            self.all.clear();
        }
        rows.retain(|&i| x[i as usize] != self.searched[i as usize]);
        rows.sort_unstable();
        rows.dedup();
        let found: Vec<SignedHit> = {
            let hints: &[u32] = hints;
            rows.par_iter()
                .flat_map_iter(|&i| {
                    let i = i as usize;
                    let h = &hints[i * s..(i + 1) * s];
                    (0..s).map(move |k| col.closest_on(k, x[i], Some(h[k])))
                })
                .collect()
        };
        if self.all.is_empty() {
            if let Some(&placeholder) = found.first() {
                self.all = vec![placeholder; x.len() * s];
            }
        }
        for (&i, hs) in rows.iter().zip(found.chunks(s)) {
            let i = i as usize;
            self.all[i * s..(i + 1) * s].copy_from_slice(hs);
            for (h, r) in hints[i * s..(i + 1) * s].iter_mut().zip(hs) {
                *h = r.hit.tri;
            }
            self.searched[i] = x[i];
        }
        &self.all
    }
}

/// Body and layers as one mesh (body first, then each layer, faces re-indexed): what a
/// layered distance map refers to.
pub fn stack(body: &Surface, layers: &[Surface]) -> crate::mesh::TriMesh {
    let mut positions = body.mesh.positions.clone();
    let mut faces = body.mesh.faces.clone();
    for l in layers {
        let base = positions.len() as u32;
        positions.extend_from_slice(&l.mesh.positions);
        faces.extend(l.mesh.faces.iter().map(|f| f.map(|i| i + base)));
    }
    crate::mesh::TriMesh { positions, faces }
}
