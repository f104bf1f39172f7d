//! The hierarchy's answers against brute-force loops.
mod common;

use common::*;
use redress_core::bvh::traverse::segment_triangle;
use redress_core::bvh::{Aabb, Box32, Bvh};
use redress_core::mesh::TriMesh;
use redress_core::point_triangle::closest_point_on_triangle;
use redress_core::winding_number::{winding_numbers, winding_numbers_brute};
use redress_core::DVec3;

/// The squared distance from `p` to the closest triangle of `mesh`, by a loop over all.
fn brute_sq_distance(mesh: &TriMesh, p: DVec3) -> f64 {
    (0..mesh.faces.len())
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            (closest_point_on_triangle(p, a, b, c).0 - p).length_squared()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn closest_point_matches_brute_force_on_random_meshes() {
    for seed in 0..3 {
        let mesh = soup(seed, 400);
        let bvh = Bvh::build(&mesh);
        for (k, p) in random_points(seed + 10, 300, -0.3, 1.3)
            .into_iter()
            .enumerate()
        {
            let brute = brute_sq_distance(&mesh, p);
            let hint = Some((k * 7 % mesh.faces.len()) as u32);
            let hit = bvh.closest_point(&mesh, p, hint);
            assert!(
                (hit.sq_dist - brute).abs() <= 1e-12 * (1.0 + brute),
                "seed {seed} point {k}"
            );
            assert!(((hit.point - p).length_squared() - hit.sq_dist).abs() < 1e-12);
        }
    }
}

#[test]
fn small_meshes_from_one_leaf_to_a_few_wide_nodes_answer_as_brute_force() {
    // The four-wide view collapses the binary nodes: a root that is itself a leaf (one to
    // four triangles), a root with fewer than four children, and a few levels.
    for m in [1, 2, 3, 4, 5, 7, 9, 17, 33] {
        let mesh = soup(m as u64, m);
        let bvh = Bvh::build(&mesh);
        let pts = random_points(m as u64 + 100, 50, -0.3, 1.3);
        for (k, &p) in pts.iter().enumerate() {
            let brute = brute_sq_distance(&mesh, p);
            let hit = bvh.closest_point(&mesh, p, None);
            assert!(
                (hit.sq_dist - brute).abs() <= 1e-12 * (1.0 + brute),
                "m {m} point {k}"
            );
            let q = pts[(k + 1) % pts.len()];
            let mut hits = Vec::new();
            bvh.segment_hits(&mesh, p, q, &mut hits);
            let crossings = (0..m)
                .filter(|&t| {
                    let [a, b, c] = mesh.corners(t);
                    segment_triangle(p, q - p, a, b, c).is_some()
                })
                .count();
            assert_eq!(hits.len(), crossings, "m {m} segment {k}");
        }
    }
}

#[test]
fn a_single_precision_box_around_holds_its_double_precision_box() {
    // Every box the searches prune with must contain its triangles exactly: on both sides
    // of zero, near zero, at the coordinate limit, and for values just off f32 steps.
    let mut values = vec![0.0, 1e-300, -1e-300, 1e-38, 1e6, -1e6, 0.1, -0.1, 1.0 / 3.0];
    values.extend(
        random_points(7, 2000, -2.0, 2.0)
            .iter()
            .flat_map(|p| p.to_array()),
    );
    values.extend((1..200).map(|k| (k as f32) as f64 + 1e-9 * k as f64));
    for pair in values.chunks(2) {
        let (a, b) = (pair[0], *pair.get(1).unwrap_or(&pair[0]));
        let bx = Aabb {
            min: DVec3::splat(a.min(b)),
            max: DVec3::splat(a.max(b)),
        };
        let r = Box32::around(&bx);
        for k in 0..3 {
            assert!(
                (r.min[k] as f64) <= bx.min[k] && (r.max[k] as f64) >= bx.max[k],
                "{bx:?}"
            );
        }
    }
}

#[test]
fn refit_keeps_queries_exact_after_a_deformation() {
    let mut mesh = sphere(DVec3::ZERO, 1.0, 16, 24);
    let mut bvh = Bvh::build(&mesh);
    for p in &mut mesh.positions {
        *p = DVec3::new(p.x * 1.5 + 0.3 * p.y * p.y, p.y * 0.7, p.z + 0.2 * p.x);
    }
    bvh.refit(&mesh);
    // Each triangle's own box follows it (the searches prune with them).
    for (k, &t) in bvh.prims.iter().enumerate() {
        let b = bvh.prim_boxes[k];
        for p in mesh.corners(t as usize) {
            for a in 0..3 {
                assert!((b.min[a] as f64) <= p[a] && (b.max[a] as f64) >= p[a]);
            }
        }
    }
    for p in random_points(3, 200, -2.0, 2.0) {
        let brute = brute_sq_distance(&mesh, p);
        assert!((bvh.closest_point(&mesh, p, None).sq_dist - brute).abs() < 1e-12);
    }
}

#[test]
fn segment_hits_match_brute_force() {
    let mesh = soup(5, 300);
    let bvh = Bvh::build(&mesh);
    let a = random_points(6, 200, -0.2, 1.2);
    let b = random_points(7, 200, -0.2, 1.2);
    let mut buf = Vec::new();
    for (p, q) in a.iter().zip(&b) {
        bvh.segment_hits(&mesh, *p, *q, &mut buf);
        let brute = (0..mesh.faces.len())
            .filter(|&t| {
                let [x, y, z] = mesh.corners(t);
                segment_triangle(*p, *q - *p, x, y, z).is_some()
            })
            .count();
        assert_eq!(buf.len(), brute);
    }
}

#[test]
fn closest_vertex_matches_brute_force() {
    let mesh = sphere(DVec3::new(0.1, 0.2, 0.3), 0.8, 12, 20);
    let bvh = Bvh::build(&mesh);
    for p in random_points(8, 200, -1.5, 1.5) {
        let brute = mesh
            .positions
            .iter()
            .map(|v| (*v - p).length_squared())
            .fold(f64::INFINITY, f64::min);
        assert!((bvh.closest_vertex(&mesh, p).2 - brute).abs() < 1e-14);
    }
}

#[test]
fn winding_number_is_one_inside_zero_outside() {
    let mesh = sphere(DVec3::ZERO, 1.0, 20, 32);
    let pts = vec![
        DVec3::ZERO,
        DVec3::new(0.5, 0.2, -0.3),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(0.0, -3.0, 1.0),
    ];
    let w = winding_numbers(&mesh, &pts);
    assert!((w[0] - 1.0).abs() < 1e-9 && (w[1] - 1.0).abs() < 1e-9);
    assert!(w[2].abs() < 1e-9 && w[3].abs() < 1e-9);
}

/// The hierarchical winding number against the sum over every triangle at `points`.
fn assert_winding_matches_brute(mesh: &TriMesh, points: &[DVec3], what: &str) {
    let fast = winding_numbers(mesh, points);
    let brute = winding_numbers_brute(mesh, points);
    for (k, (f, b)) in fast.iter().zip(&brute).enumerate() {
        assert!((f - b).abs() < 1e-9, "{what}: point {k}: {f} vs {b}");
    }
}

#[test]
fn winding_number_hierarchy_matches_brute_force() {
    // Closed: a sphere, with points inside, outside and near the surface.
    let ball = sphere(DVec3::new(0.5, 0.5, 0.5), 0.4, 24, 40);
    let mut pts = random_points(3, 400, -0.2, 1.2);
    pts.extend(
        ball.positions
            .iter()
            .map(|v| *v + (*v - DVec3::splat(0.5)) * 0.01),
    );
    pts.extend(
        ball.positions
            .iter()
            .map(|v| *v - (*v - DVec3::splat(0.5)) * 0.01),
    );
    assert_winding_matches_brute(&ball, &pts, "sphere");
    // Self-overlapping (as an LBS body at a crease): two spheres in one mesh, w = 2 where
    // they overlap.
    let other = sphere(DVec3::new(0.75, 0.5, 0.5), 0.4, 20, 32);
    let mut both = ball.clone();
    let off = both.positions.len() as u32;
    both.positions.extend_from_slice(&other.positions);
    both.faces.extend(
        other
            .faces
            .iter()
            .map(|f| [f[0] + off, f[1] + off, f[2] + off]),
    );
    assert_winding_matches_brute(&both, &pts, "overlapping spheres");
    let w = winding_numbers(&both, &[DVec3::new(0.62, 0.5, 0.5)]);
    assert!((w[0] - 2.0).abs() < 1e-9, "{w:?}");
    // Open: the sphere's upper half (non-integer winding numbers).
    let mut half = ball.clone();
    half.faces.retain(|f| {
        f.iter()
            .all(|&v| half.positions[v as usize].z >= 0.5 - 1e-12)
    });
    assert_winding_matches_brute(&half, &pts, "hemisphere");
    // No triangle at all: 0, no panic.
    let mut empty = ball.clone();
    empty.faces.clear();
    assert_eq!(winding_numbers(&empty, &pts[..3]), vec![0.0; 3]);
    // A soup of random triangles.
    for seed in 0..3 {
        let mesh = soup(seed, 500);
        assert_winding_matches_brute(&mesh, &random_points(seed + 20, 300, -0.3, 1.3), "soup");
    }
}
