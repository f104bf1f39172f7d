//! Refit the boxes of a hierarchy to new vertex positions of the same topology.

use super::{Aabb, Box32, Bvh};
use crate::mesh::TriMesh;

impl Bvh {
    /// Recompute every box bottom-up for `mesh`'s current positions (the triangles' own
    /// boxes too); the tree shape stays.
    pub fn refit(&mut self, mesh: &TriMesh) {
        for i in (0..self.boxes.len()).rev() {
            let link = self.links[i];
            self.boxes[i] = if link.count > 0 {
                let s = link.start_or_right as usize;
                let range = s..s + link.count as usize;
                let mut leaf = Box32::EMPTY;
                for (&t, pb) in self.prims[range.clone()]
                    .iter()
                    .zip(&mut self.prim_boxes[range])
                {
                    let mut b = Aabb::EMPTY;
                    for p in mesh.corners(t as usize) {
                        b.grow(p);
                    }
                    *pb = Box32::around(&b);
                    leaf = leaf.union(pb);
                }
                leaf
            } else {
                self.boxes[i + 1].union(&self.boxes[link.start_or_right as usize])
            };
        }
        self.wide.refit(&self.boxes);
    }
}
