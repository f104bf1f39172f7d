//! The hierarchy's answers against brute-force loops.
mod common;

use common::*;
use redress_core::bvh::traverse::segment_triangle;
use redress_core::bvh::Bvh;
use redress_core::point_triangle::closest_point_on_triangle;
use redress_core::winding_number::winding_numbers;
use redress_core::DVec3;

#[test]
fn closest_point_matches_brute_force_on_random_meshes() {
    for seed in 0..3 {
        let mesh = soup(seed, 400);
        let bvh = Bvh::build(&mesh);
        for (k, p) in random_points(seed + 10, 300, -0.3, 1.3)
            .into_iter()
            .enumerate()
        {
            let brute = (0..mesh.faces.len())
                .map(|t| {
                    let [a, b, c] = mesh.corners(t);
                    (closest_point_on_triangle(p, a, b, c).0 - p).length_squared()
                })
                .fold(f64::INFINITY, f64::min);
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
fn refit_keeps_queries_exact_after_a_deformation() {
    let mut mesh = sphere(DVec3::ZERO, 1.0, 16, 24);
    let mut bvh = Bvh::build(&mesh);
    for p in &mut mesh.positions {
        *p = DVec3::new(p.x * 1.5 + 0.3 * p.y * p.y, p.y * 0.7, p.z + 0.2 * p.x);
    }
    bvh.refit(&mesh);
    for p in random_points(3, 200, -2.0, 2.0) {
        let brute = (0..mesh.faces.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                (closest_point_on_triangle(p, a, b, c).0 - p).length_squared()
            })
            .fold(f64::INFINITY, f64::min);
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
