//! Refit the boxes of a hierarchy to new vertex positions of the same topology.

use super::{Aabb, Box32, Bvh};
use crate::mesh::TriMesh;

impl Bvh {
    /// Recompute every box bottom-up for `mesh`'s current positions; the tree shape stays.
    pub fn refit(&mut self, mesh: &TriMesh) {
        for i in (0..self.boxes.len()).rev() {
            let link = self.links[i];
            self.boxes[i] = if link.count > 0 {
                let s = link.start_or_right as usize;
                let mut b = Aabb::EMPTY;
                for &t in &self.prims[s..s + link.count as usize] {
                    for p in mesh.corners(t as usize) {
                        b.grow(p);
                    }
                }
                Box32::outward(&b)
            } else {
                self.boxes[i + 1].union(&self.boxes[link.start_or_right as usize])
            };
        }
    }
}
