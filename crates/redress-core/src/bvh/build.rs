//! Top-down construction by binned surface-area heuristic over triangle centroids.

use super::wide::Wide;
use super::{Aabb, Box32, Bvh, Link};
use crate::mesh::TriMesh;
use glam::DVec3;

const LEAF_SIZE: usize = 4;
const BINS: usize = 12;

impl Bvh {
    /// Build over all triangles of `mesh`.
    pub fn build(mesh: &TriMesh) -> Bvh {
        let m = mesh.faces.len();
        let boxes: Vec<Aabb> = (0..m)
            .map(|t| {
                let mut b = Aabb::EMPTY;
                for p in mesh.corners(t) {
                    b.grow(p);
                }
                b
            })
            .collect();
        let centroids: Vec<DVec3> = boxes.iter().map(|b| (b.min + b.max) * 0.5).collect();
        let mut prims: Vec<u32> = (0..m as u32).collect();
        let mut nodes = Vec::with_capacity(2 * m / LEAF_SIZE + 1);
        build_node(&boxes, &centroids, &mut prims, 0, m, &mut nodes);
        let mut bvh = Bvh {
            boxes: nodes.iter().map(|(b, _)| Box32::outward(b)).collect(),
            links: nodes.into_iter().map(|(_, l)| l).collect(),
            prim_boxes: prims
                .iter()
                .map(|&t| Box32::around(&boxes[t as usize]))
                .collect(),
            prims,
            wide: Wide::default(),
        };
        bvh.wide = Wide::new(&bvh);
        bvh
    }
}

fn build_node(
    boxes: &[Aabb],
    centroids: &[DVec3],
    prims: &mut [u32],
    start: usize,
    end: usize,
    nodes: &mut Vec<(Aabb, Link)>,
) -> usize {
    let mut bounds = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for &p in &prims[start..end] {
        bounds = bounds.union(&boxes[p as usize]);
        cb.grow(centroids[p as usize]);
    }
    let index = nodes.len();
    nodes.push((
        bounds,
        Link {
            start_or_right: start as u32,
            count: (end - start) as u32,
        },
    ));
    if end - start <= LEAF_SIZE {
        return index;
    }
    let mid = split(boxes, centroids, prims, start, end, &cb);
    nodes[index].1.count = 0;
    build_node(boxes, centroids, prims, start, mid, nodes);
    let right = build_node(boxes, centroids, prims, mid, end, nodes);
    nodes[index].1.start_or_right = right as u32;
    index
}

fn area(b: &Aabb) -> f64 {
    let d = (b.max - b.min).max(DVec3::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// Partition `prims[start..end]` and return the split point, by binned SAH on the widest
/// centroid axis (median split when all centroids coincide on it).
fn split(
    boxes: &[Aabb],
    centroids: &[DVec3],
    prims: &mut [u32],
    start: usize,
    end: usize,
    cb: &Aabb,
) -> usize {
    let ext = cb.max - cb.min;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let lo = cb.min[axis];
    let w = ext[axis];
    let slice = &mut prims[start..end];
    if w <= 0.0 {
        return start + slice.len() / 2;
    }
    let bin_of =
        |p: u32| (((centroids[p as usize][axis] - lo) / w * BINS as f64) as usize).min(BINS - 1);
    let mut bin_box = [Aabb::EMPTY; BINS];
    let mut bin_count = [0usize; BINS];
    for &p in slice.iter() {
        let b = bin_of(p);
        bin_box[b] = bin_box[b].union(&boxes[p as usize]);
        bin_count[b] += 1;
    }
    let mut best = (f64::INFINITY, BINS / 2);
    let mut right_area = [0.0; BINS];
    let mut right_count = [0usize; BINS];
    let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
    for i in (1..BINS).rev() {
        acc = acc.union(&bin_box[i]);
        cnt += bin_count[i];
        right_area[i] = area(&acc);
        right_count[i] = cnt;
    }
    let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
    for i in 1..BINS {
        acc = acc.union(&bin_box[i - 1]);
        cnt += bin_count[i - 1];
        if cnt == 0 || right_count[i] == 0 {
            continue;
        }
        let cost = area(&acc) * cnt as f64 + right_area[i] * right_count[i] as f64;
        if cost < best.0 {
            best = (cost, i);
        }
    }
    let mut i = 0;
    for j in 0..slice.len() {
        if bin_of(slice[j]) < best.1 {
            slice.swap(i, j);
            i += 1;
        }
    }
    if i == 0 || i == slice.len() {
        return start + slice.len() / 2;
    }
    start + i
}
