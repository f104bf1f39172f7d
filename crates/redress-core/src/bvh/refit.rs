//! Refit the boxes of a hierarchy to new vertex positions of the same topology.

use super::{Aabb, Bvh};
use crate::mesh::TriMesh;

impl Bvh {
    /// Recompute every box bottom-up for `mesh`'s current positions; the tree shape stays.
    pub fn refit(&mut self, mesh: &TriMesh) {
        for i in (0..self.nodes.len()).rev() {
            let node = self.nodes[i];
            let bounds = if node.count > 0 {
                let s = node.start_or_right as usize;
                let mut b = Aabb::EMPTY;
                for &t in &self.prims[s..s + node.count as usize] {
                    for p in mesh.corners(t as usize) {
                        b.grow(p);
                    }
                }
                b
            } else {
                self.nodes[i + 1]
                    .bounds
                    .union(&self.nodes[node.start_or_right as usize].bounds)
            };
            self.nodes[i].bounds = bounds;
        }
    }
}
