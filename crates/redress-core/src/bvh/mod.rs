//! A bounding-volume hierarchy of axis-aligned boxes over a triangle mesh.
//!
//! Built once on the rest body ([`build`]), refitted to every pose of the same topology
//! ([`refit`]), and traversed for closest points and segment hits ([`traverse`]).

pub mod build;
pub mod refit;
pub mod traverse;
pub mod wide;

use glam::{DVec3, Vec3A};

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

/// A node's box in single precision, rounded outward: never smaller than the exact box, so
/// a search pruning with it never drops a candidate. Half the size of an f64 box, and its
/// distance and slab tests run in SIMD lanes (the traversal's inner loop).
#[derive(Debug, Clone, Copy)]
pub struct Box32 {
    /// Lower corner, metres.
    pub min: Vec3A,
    /// Upper corner, metres.
    pub max: Vec3A,
}

impl Box32 {
    /// The empty box (inverted, infinitely far from every point).
    pub const EMPTY: Box32 = Box32 {
        min: Vec3A::INFINITY,
        max: Vec3A::NEG_INFINITY,
    };

    /// The smallest single-precision box that contains `b`.
    pub fn outward(b: &Aabb) -> Box32 {
        let down = |x: f64| {
            let y = x as f32;
            if (y as f64) > x {
                y.next_down()
            } else {
                y
            }
        };
        let up = |x: f64| {
            let y = x as f32;
            if (y as f64) < x {
                y.next_up()
            } else {
                y
            }
        };
        Box32 {
            min: Vec3A::new(down(b.min.x), down(b.min.y), down(b.min.z)),
            max: Vec3A::new(up(b.max.x), up(b.max.y), up(b.max.z)),
        }
    }

    /// A single-precision box around `b`, a little larger than [`Box32::outward`]'s (by
    /// about two units in the last place) but made without branches: refitting makes one
    /// per body triangle per pose. Refit of the female body (26,756 triangles, one thread,
    /// median of 100): 0.83 ms with `outward` per leaf before the triangles had boxes,
    /// 2.05 ms with `outward` per triangle, 0.30 ms with this per triangle.
    #[inline]
    pub fn around(b: &Aabb) -> Box32 {
        // Rounding to nearest errs by at most 2^-24 of the value (or a denormal step); the
        // margin below is four times that, and the subtraction's own rounding cannot undo it.
        const REL: f32 = 2.4e-7;
        const ABS: f32 = 1e-30;
        let lo = b.min.as_vec3().to_vec3a();
        let hi = b.max.as_vec3().to_vec3a();
        Box32 {
            min: lo - lo.abs() * REL - Vec3A::splat(ABS),
            max: hi + hi.abs() * REL + Vec3A::splat(ABS),
        }
    }

    /// Union of two boxes (exact in single precision).
    #[inline]
    pub fn union(&self, o: &Box32) -> Box32 {
        Box32 {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Squared distance from `p` to the box (0 inside), in single precision.
    #[inline]
    pub fn sq_distance(&self, p: Vec3A) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3A::ZERO);
        d.length_squared()
    }
}

/// How a node continues: a leaf holds triangles `prims[start..start + count]`, an inner
/// node has its left child at `index + 1` and its right child at `right`.
#[derive(Debug, Clone, Copy)]
pub struct Link {
    /// Leaf: first primitive slot; inner: index of the right child.
    pub start_or_right: u32,
    /// Number of triangles in a leaf; 0 for an inner node.
    pub count: u32,
}

/// The hierarchy. Nodes are in depth-first pre-order, so every child comes after its parent;
/// node `i` is `boxes[i]` and `links[i]` (apart, so that the box tests touch boxes only).
#[derive(Debug, Clone)]
pub struct Bvh {
    /// Node boxes, root first.
    pub boxes: Vec<Box32>,
    /// Node links, root first.
    pub links: Vec<Link>,
    /// Triangle indices in leaf order.
    pub prims: Vec<u32>,
    /// Each triangle's own box, in leaf order (`prim_boxes[k]` bounds `prims[k]`): a leaf
    /// test skips the triangles whose box lies beyond the search bound before the exact
    /// test (the closest-point search's exact triangle tests halve, 8.8 → 4.2 a query on
    /// female_sportsuit01 × fight01; the segment search slab-tests them likewise).
    pub prim_boxes: Vec<Box32>,
    /// The same nodes four-wide, for closest-point and segment searches ([`wide::Wide`]).
    pub wide: wide::Wide,
}
