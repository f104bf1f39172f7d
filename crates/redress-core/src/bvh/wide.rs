//! A four-wide view of the hierarchy for closest-point and segment searches: each node
//! holds the boxes of up to four children side by side, so one set of SIMD lanes measures
//! the distance to (or slab-tests) all four at once and a search descends half as many
//! levels.
//!
//! The binary hierarchy stays the source of truth (the winding number walks it, and its
//! leaves hold the triangles): every wide child is a binary node, and a refit copies the
//! binary boxes over ([`Wide::refit`]).

use super::{Box32, Bvh};
use glam::Vec4;

/// Child slot of a wide node that holds nothing.
pub const EMPTY: u32 = u32::MAX;
/// Flag of a child slot that is a binary leaf (the other bits are its binary node index).
pub const LEAF: u32 = 1 << 31;

/// The four-wide hierarchy over a [`Bvh`]'s nodes; node 0 is the root.
#[derive(Debug, Clone, Default)]
pub struct Wide {
    /// Per node, the children's lower box corners: `[x, y, z]`, lane `k` = child `k`.
    pub lo: Vec<[Vec4; 3]>,
    /// Per node, the children's upper box corners, as [`Wide::lo`].
    pub hi: Vec<[Vec4; 3]>,
    /// Per node, child `k`: a wide node index, `LEAF | binary node`, or [`EMPTY`].
    pub child: Vec<[u32; 4]>,
    /// Per node, the binary node each child stands for ([`EMPTY`] for none).
    pub source: Vec<[u32; 4]>,
}

impl Wide {
    /// Collapse `bvh` (already built, boxes current) into four-wide nodes.
    pub fn new(bvh: &Bvh) -> Wide {
        let mut w = Wide::default();
        if !bvh.links.is_empty() {
            w.collapse(bvh, 0);
            w.refit(&bvh.boxes);
        }
        w
    }

    /// Whether binary node `b` is a leaf (one with triangles, or the root of a hierarchy
    /// without any: an inner node's right child is never node 0).
    fn is_leaf(bvh: &Bvh, b: u32) -> bool {
        bvh.links[b as usize].count > 0 || bvh.links[b as usize].start_or_right == 0
    }

    /// Make the wide node for binary node `b` (its children, and theirs while fewer than
    /// four: the one with the largest box opened first); returns its index.
    fn collapse(&mut self, bvh: &Bvh, b: u32) -> u32 {
        let mut slots: Vec<u32> = if Self::is_leaf(bvh, b) {
            vec![b]
        } else {
            children(bvh, b).to_vec()
        };
        while slots.len() < 4 {
            let open = slots
                .iter()
                .enumerate()
                .filter(|(_, &s)| !Self::is_leaf(bvh, s))
                .max_by(|(_, &s), (_, &t)| {
                    half_area(&bvh.boxes[s as usize]).total_cmp(&half_area(&bvh.boxes[t as usize]))
                })
                .map(|(k, _)| k);
            let Some(k) = open else { break };
            let s = slots.swap_remove(k);
            slots.extend(children(bvh, s));
        }
        let index = self.child.len();
        self.child.push([EMPTY; 4]);
        self.source.push([EMPTY; 4]);
        self.lo.push([Vec4::INFINITY; 3]);
        self.hi.push([Vec4::NEG_INFINITY; 3]);
        for (k, &s) in slots.iter().enumerate() {
            self.source[index][k] = s;
            self.child[index][k] = if Self::is_leaf(bvh, s) {
                LEAF | s
            } else {
                self.collapse(bvh, s)
            };
        }
        index as u32
    }

    /// Copy the binary hierarchy's current node boxes `boxes` into the wide nodes.
    pub fn refit(&mut self, boxes: &[Box32]) {
        for ((lo, hi), src) in self.lo.iter_mut().zip(&mut self.hi).zip(&self.source) {
            let mut four = [Box32::EMPTY; 4];
            for (b, &s) in four.iter_mut().zip(src) {
                if s != EMPTY {
                    *b = boxes[s as usize];
                }
            }
            (*lo, *hi) = lanes(&four);
        }
    }

    /// Squared distances `(4,)` from `p` (`[x, y, z]` splatted) to the boxes of node `n`'s
    /// children, in single precision (infinite for an empty slot).
    #[inline]
    pub fn sq_distances(&self, n: usize, p: &[Vec4; 3]) -> [f32; 4] {
        let (lo, hi) = (&self.lo[n], &self.hi[n]);
        let mut d2 = Vec4::ZERO;
        for a in 0..3 {
            let d = (lo[a] - p[a]).max(p[a] - hi[a]).max(Vec4::ZERO);
            d2 += d * d;
        }
        d2.to_array()
    }
}

/// Four boxes side by side: `(lower [x, y, z], upper [x, y, z])`.
fn lanes(boxes: &[Box32; 4]) -> ([Vec4; 3], [Vec4; 3]) {
    let mut l = [[f32::INFINITY; 4]; 3];
    let mut h = [[f32::NEG_INFINITY; 4]; 3];
    for (k, b) in boxes.iter().enumerate() {
        for a in 0..3 {
            l[a][k] = b.min[a];
            h[a][k] = b.max[a];
        }
    }
    (l.map(Vec4::from_array), h.map(Vec4::from_array))
}

/// The two children of inner binary node `b`.
fn children(bvh: &Bvh, b: u32) -> [u32; 2] {
    [b + 1, bvh.links[b as usize].start_or_right]
}

fn half_area(b: &Box32) -> f32 {
    let d = (b.max - b.min).max(glam::Vec3A::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}
