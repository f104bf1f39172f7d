//! An order of points along a Morton (Z-order) curve, so that queries made in that order
//! touch the same parts of a hierarchy one after another.
//!
//! The closest-point search of a large garment is bound by memory traffic through the
//! body's hierarchy: in the garment's own vertex order a query's path shares less with the
//! last one's. Measured on female_sportsuit01 subdivided to 110,605 vertices against the
//! posed female body (26,756 triangles), one thread, hinted: 41.6 ms in the garment's order,
//! 37.1 ms in this one, 107.9 ms in a random order (a garment exported in any order).

use glam::DVec3;

/// Indices `(n,)` of `points` `(n, 3)` sorted along the Morton curve of their bounding box
/// (21 bits per axis; ties keep the given order).
pub fn morton_order(points: &[DVec3]) -> Vec<u32> {
    let lo = points
        .iter()
        .fold(DVec3::splat(f64::INFINITY), |a, &p| a.min(p));
    let hi = points
        .iter()
        .fold(DVec3::splat(f64::NEG_INFINITY), |a, &p| a.max(p));
    let scale = (hi - lo).max_element();
    let scale = if scale > 0.0 && scale.is_finite() {
        ((1u64 << 21) - 1) as f64 / scale
    } else {
        0.0
    };
    let code = |p: DVec3| {
        let u = ((p - lo) * scale).max(DVec3::ZERO);
        spread(u.x as u64) | spread(u.y as u64) << 1 | spread(u.z as u64) << 2
    };
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, &p)| (code(p), i as u32))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// `edges` `(e, 2)` sorted by where their first end comes in `order` (a permutation of the
/// vertices, as [`morton_order`] gives): segment searches in the same coherent order.
pub fn edges_in_order(edges: &[[u32; 2]], order: &[u32]) -> Vec<[u32; 2]> {
    let mut rank = vec![0u32; order.len()];
    for (k, &v) in order.iter().enumerate() {
        rank[v as usize] = k as u32;
    }
    let mut sorted = edges.to_vec();
    sorted.sort_by_key(|e| rank.get(e[0] as usize).copied().unwrap_or(u32::MAX));
    sorted
}

/// The low 21 bits of `x` spread to every third bit.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves_bits() {
        assert_eq!(spread(0b1011), 0b1_000_001_001);
        assert_eq!(spread(0x1f_ffff).count_ones(), 21);
    }

    #[test]
    fn order_is_a_permutation_along_the_curve() {
        // A 4×4×4 grid given in reverse: the order starts at the lowest corner, each
        // octant of the box comes whole, and every point comes once.
        let mut pts = Vec::new();
        for i in (0..4).rev() {
            for j in (0..4).rev() {
                for k in (0..4).rev() {
                    pts.push(DVec3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let order = morton_order(&pts);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..64).collect::<Vec<u32>>());
        assert_eq!(pts[order[0] as usize], DVec3::ZERO);
        for octant in order.chunks(8) {
            let first = pts[octant[0] as usize];
            for &i in octant {
                let d = pts[i as usize] - first;
                assert!(d.min_element() >= 0.0 && d.max_element() <= 1.0);
            }
        }
        assert!(morton_order(&[]).is_empty());
        let edges = edges_in_order(&[[0, 1], [5, 2], [3, 4]], &[5, 3, 0, 1, 2, 4]);
        assert_eq!(edges, vec![[5, 2], [3, 4], [0, 1]]);
    }
}
