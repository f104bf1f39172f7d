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
                let mut leaf: Option<Box32> = None;
                for (&t, pb) in self.prims[range.clone()]
                    .iter()
                    .zip(&mut self.prim_boxes[range])
                {
                    let mut b = Aabb::EMPTY;
                    for p in mesh.corners(t as usize) {
                        b.grow(p);
                    }
                    *pb = Box32::around(&b);
                    leaf = Some(leaf.map_or(*pb, |l| l.union(pb)));
                }
                leaf.unwrap_or(Box32::EMPTY)
            } else {
                self.boxes[i + 1].union(&self.boxes[link.start_or_right as usize])
            };
        }
        // Moved out and back so the wide view can read the binary boxes it copies.
        let mut wide = std::mem::take(&mut self.wide);
        wide.refit(self);
        self.wide = wide;
    }
}
