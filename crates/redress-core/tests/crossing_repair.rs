//! The last repair of crossing edges, judged by a loop over every body triangle: a band of
//! long edges round a sphere, whose chords sink into it, comes out with none crossing; no
//! edge that did not cross before crosses after; pinned vertices stay; moved vertices are
//! outside; edges stay within the stretch bound.
mod common;

use common::*;
use redress_core::bvh::traverse::segment_triangle;
use redress_core::collider::Colliders;
use redress_core::crossing_repair::{repair_crossing_edges, REPAIR_STRETCH};
use redress_core::mesh::{edge_lengths, unique_edges};
use redress_core::position_adjust::Springs;
use redress_core::surface::Surface;
use redress_core::winding_number::winding_numbers;
use redress_core::{DVec3, TriMesh};

const R: f64 = 0.1;
const CLEARANCE: f64 = 0.002;

/// Every edge crossing `mesh`, by a loop over its triangles.
fn crossing_naive(mesh: &TriMesh, x: &[DVec3], edges: &[[u32; 2]]) -> Vec<bool> {
    edges
        .iter()
        .map(|e| {
            let (a, b) = (x[e[0] as usize], x[e[1] as usize]);
            (0..mesh.faces.len()).any(|t| {
                let [p0, p1, p2] = mesh.corners(t);
                segment_triangle(a, b - a, p0, p1, p2).is_some()
            })
        })
        .collect()
}

/// Two rings of `k` vertices `CLEARANCE` off a sphere of radius [`R`] at heights ±`h`,
/// joined into a band of triangles: its ring edges and diagonals are chords long enough to
/// sink into the sphere (sagitta about 5 mm at k = 10), the edges across it are not.
fn band(k: usize, h: f64, jitter: u64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    use rand::Rng;
    let mut rng = rng(jitter);
    let rr = ((R + CLEARANCE).powi(2) - h * h).sqrt();
    let mut x = Vec::new();
    for y in [-h, h] {
        for j in 0..k {
            let ph = std::f64::consts::TAU * (j as f64 + rng.gen_range(-0.1..0.1)) / k as f64;
            x.push(DVec3::new(rr * ph.cos(), y, rr * ph.sin()));
        }
    }
    let mut f = Vec::new();
    for j in 0..k {
        let (a, b) = (j as u32, ((j + 1) % k) as u32);
        let (c, d) = (a + k as u32, b + k as u32);
        f.push([a, d, b]);
        f.push([a, c, d]);
    }
    (x, f)
}

struct Case {
    body: TriMesh,
    x: Vec<DVec3>,
    springs: Springs,
}

fn case(k: usize, jitter: u64) -> Case {
    let body = sphere(DVec3::ZERO, R, 48, 96);
    let (x, faces) = band(k, 0.01, jitter);
    let edges = unique_edges(&faces);
    let rest = edge_lengths(&x, &edges);
    Case {
        body,
        x,
        springs: Springs { edges, rest },
    }
}

fn repaired(c: &Case, pinned: &[bool]) -> (Vec<DVec3>, Vec<usize>) {
    let s = Surface::new(c.body.clone());
    let mut x = c.x.clone();
    let d: Vec<f64> = x
        .iter()
        .map(|&p| s.signed_closest(p, None).distance)
        .collect();
    let moved = repair_crossing_edges(
        Colliders::body(&s),
        &mut x,
        &c.springs,
        &d,
        pinned,
        CLEARANCE,
        0.5 * CLEARANCE,
    );
    (x, moved)
}

fn check_common(c: &Case, x: &[DVec3], moved: &[usize], pinned: &[bool]) {
    let before = crossing_naive(&c.body, &c.x, &c.springs.edges);
    let after = crossing_naive(&c.body, x, &c.springs.edges);
    for (k, (&b, &a)) in before.iter().zip(&after).enumerate() {
        assert!(b || !a, "edge {k} crosses after the repair but not before");
    }
    let s = Surface::new(c.body.clone());
    let w = winding_numbers(&c.body, x);
    for (i, p) in x.iter().enumerate() {
        if *p != c.x[i] {
            assert!(moved.contains(&i), "vertex {i} moved but is not reported");
            assert!(!pinned[i], "pinned vertex {i} moved");
            assert!(w[i] < 0.5, "moved vertex {i} is inside");
            assert!(s.signed_closest(*p, None).distance >= 0.5 * CLEARANCE * (1.0 - 1e-9));
        }
    }
    for (e, &l0) in c.springs.edges.iter().zip(&c.springs.rest) {
        let l = (x[e[1] as usize] - x[e[0] as usize]).length();
        assert!(
            l <= l0 * (1.0 + REPAIR_STRETCH) * (1.0 + 1e-12),
            "edge {e:?} stretched to {}",
            l / l0 - 1.0
        );
    }
}

#[test]
fn a_band_of_chords_sunk_into_a_sphere_comes_out_with_no_edge_crossing() {
    for (k, seed) in [(10, 1), (10, 2), (12, 3)] {
        let c = case(k, seed);
        let before = crossing_naive(&c.body, &c.x, &c.springs.edges);
        assert!(
            before.iter().filter(|&&b| b).count() >= k,
            "fixture must start crossing"
        );
        let pinned = vec![false; c.x.len()];
        let (x, moved) = repaired(&c, &pinned);
        check_common(&c, &x, &moved, &pinned);
        let after = crossing_naive(&c.body, &x, &c.springs.edges);
        assert_eq!(after.iter().filter(|&&a| a).count(), 0, "k {k} seed {seed}");
    }
}

#[test]
fn pinned_vertices_stay_and_their_edges_are_left_to_cross() {
    let c = case(10, 4);
    let mut pinned = vec![false; c.x.len()];
    pinned[0] = true;
    pinned[13] = true;
    let (x, moved) = repaired(&c, &pinned);
    check_common(&c, &x, &moved, &pinned);
    assert_eq!(x[0], c.x[0]);
    assert_eq!(x[13], c.x[13]);
    let before = crossing_naive(&c.body, &c.x, &c.springs.edges);
    let after = crossing_naive(&c.body, &x, &c.springs.edges);
    let count = |v: &[bool]| v.iter().filter(|&&b| b).count();
    assert!(count(&after) < count(&before));
    // Every edge still crossing has a pinned end: the others were free to be lifted.
    for (e, &a) in c.springs.edges.iter().zip(&after) {
        if a {
            assert!(
                pinned[e[0] as usize] || pinned[e[1] as usize],
                "free edge {e:?} crosses"
            );
        }
    }
}

#[test]
fn nothing_moves_where_no_edge_crosses() {
    // Short edges (k = 40: sagitta about 0.3 mm) stay clear of the sphere.
    let c = case(40, 5);
    assert!(crossing_naive(&c.body, &c.x, &c.springs.edges)
        .iter()
        .all(|&b| !b));
    let (x, moved) = repaired(&c, &vec![false; c.x.len()]);
    assert!(moved.is_empty());
    assert_eq!(x, c.x);
}

#[test]
fn no_lift_stretches_an_edge_past_the_bound() {
    // One chord sunk 5 mm into the sphere, each end tied by a 2 mm edge to a pinned vertex
    // beside it: every lift that clears the chord stretches a tie far past the bound, so
    // the chord is left crossing.
    let rr = R + CLEARANCE;
    let at = |ph: f64, y: f64| {
        let h = (rr * rr - y * y).sqrt();
        DVec3::new(h * ph.cos(), y, h * ph.sin())
    };
    let half = std::f64::consts::PI / 10.0;
    let x = vec![
        at(-half, 0.0),
        at(half, 0.0),
        at(-half, 0.002),
        at(half, 0.002),
    ];
    let edges = vec![[0, 1], [0, 2], [1, 3]];
    let rest = edge_lengths(&x, &edges);
    let c = Case {
        body: sphere(DVec3::ZERO, R, 48, 96),
        x,
        springs: Springs { edges, rest },
    };
    let pinned = vec![false, false, true, true];
    assert_eq!(
        crossing_naive(&c.body, &c.x, &c.springs.edges),
        [true, false, false]
    );
    let (x, moved) = repaired(&c, &pinned);
    check_common(&c, &x, &moved, &pinned);
    assert_eq!(
        crossing_naive(&c.body, &x, &c.springs.edges),
        [true, false, false]
    );
    assert_eq!(x, c.x);
}

#[test]
fn edges_through_a_layer_beneath_are_lifted_in_front_of_it() {
    // A layer: a band of fine triangles 4 mm off the sphere (facing out). The garment: a
    // coarse band 6 mm off it, whose chords (sagitta about 4 mm) sink through the layer but
    // stay clear of the body.
    let body = Surface::new(sphere(DVec3::ZERO, R, 48, 96));
    let ring = |k: usize, off: f64| {
        let (mut x, f) = band(k, 0.01, 0);
        let scale = (R + off) / (R + CLEARANCE);
        for p in &mut x {
            *p *= scale;
        }
        (x, f)
    };
    let (lx, lf) = ring(80, 0.004);
    let layer = Surface::new(TriMesh::new(lx, lf, "layer").expect("valid layer"));
    let (x0, faces) = ring(12, 0.006);
    let edges = unique_edges(&faces);
    let rest = edge_lengths(&x0, &edges);
    let springs = Springs { edges, rest };
    let before = crossing_naive(&layer.mesh, &x0, &springs.edges);
    assert!(
        before.iter().filter(|&&b| b).count() >= 10,
        "fixture must cross the layer"
    );
    assert!(crossing_naive(&body.mesh, &x0, &springs.edges)
        .iter()
        .all(|&b| !b));
    let layers = [layer];
    let col = Colliders::new(&body, &layers);
    let mut x = x0.clone();
    // (n, 2): the body's distances, the layer's unknown (0).
    let d: Vec<f64> = x
        .iter()
        .flat_map(|&p| [body.signed_closest(p, None).distance, 0.0])
        .collect();
    let pinned = vec![false; x.len()];
    let moved = repair_crossing_edges(col, &mut x, &springs, &d, &pinned, CLEARANCE, 0.001);
    assert!(!moved.is_empty(), "nothing moved");
    let after = crossing_naive(&layers[0].mesh, &x, &springs.edges);
    assert_eq!(
        after.iter().filter(|&&a| a).count(),
        0,
        "before {}",
        before.iter().filter(|&&b| b).count()
    );
    assert!(crossing_naive(&body.mesh, &x, &springs.edges)
        .iter()
        .all(|&b| !b));
    for (e, &l0) in springs.edges.iter().zip(&springs.rest) {
        let l = (x[e[1] as usize] - x[e[0] as usize]).length();
        assert!(l <= l0 * (1.0 + REPAIR_STRETCH) * (1.0 + 1e-12));
    }
}
