//! A bounding-volume hierarchy of axis-aligned boxes over a triangle mesh.
//!
//! Built once on the rest body ([`build`]), refitted to every pose of the same topology
//! ([`refit`]), and traversed for closest points and segment hits ([`traverse`]).

pub mod build;
pub mod refit;
pub mod traverse;

use glam::DVec3;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy)]
pub struct Aabb {
    /// Lower corner, metres.
    pub min: DVec3,
    /// Upper corner, metres.
    pub max: DVec3,
}

impl Aabb {
    /// The empty box.
    pub const EMPTY: Aabb = Aabb {
        min: DVec3::splat(f64::INFINITY),
        max: DVec3::splat(f64::NEG_INFINITY),
    };

    /// Grow to contain `p`.
    #[inline]
    pub fn grow(&mut self, p: DVec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// Union of two boxes.
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Squared distance from `p` to the box (0 inside).
    #[inline]
    pub fn sq_distance(&self, p: DVec3) -> f64 {
        let d = (self.min - p).max(p - self.max).max(DVec3::ZERO);
        d.length_squared()
    }
}

/// One node: a leaf holds triangles `prims[start..start + count]`, an inner node has its
/// left child at `index + 1` and its right child at `right`.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    /// Bounds of everything below.
    pub bounds: Aabb,
    /// Leaf: first primitive slot; inner: index of the right child.
    pub start_or_right: u32,
    /// Number of triangles in a leaf; 0 for an inner node.
    pub count: u32,
}

/// The hierarchy. Nodes are in depth-first pre-order, so every child comes after its parent.
#[derive(Debug, Clone)]
pub struct Bvh {
    /// Nodes, root first.
    pub nodes: Vec<Node>,
    /// Triangle indices in leaf order.
    pub prims: Vec<u32>,
}
