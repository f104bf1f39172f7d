//! Penetration recovery leaves nothing inside a sphere or a bent tube (judged by the
//! winding number), and the pseudo-normal sign agrees with the winding number.
mod common;

use common::*;
use redress_core::collider::Colliders;
use redress_core::recover::{
    recover_edge_list, recover_vertices, recover_vertices_at, recover_vertices_from, signed_hits,
};
use redress_core::surface::Surface;
use redress_core::winding_number::winding_numbers;
use redress_core::{DVec3, TriMesh};

fn check_recovery(mesh: TriMesh, pts: Vec<DVec3>) {
    let clearance = 0.002;
    let s = Surface::new(mesh.clone());
    let w0 = winding_numbers(&mesh, &pts);
    let inside0 = w0.iter().filter(|&&w| w > 0.5).count();
    assert!(inside0 > 20, "fixture should start with points inside");
    let mut x = pts.clone();
    let mut hints = vec![0; x.len()];
    let hits = signed_hits(&s, &x, &mut hints);
    for (h, w) in hits.iter().zip(&w0) {
        assert_eq!(
            h.distance < 0.0,
            *w > 0.5,
            "pseudo-normal sign disagrees with the winding number"
        );
    }
    let mut pinned = vec![false; x.len()];
    let keep = |i: usize| pts[i];
    let c = recover_vertices(&s, &mut x, &mut hints, &mut pinned, clearance, &keep);
    assert_eq!(c.pinched, 0);
    let w = winding_numbers(&mesh, &x);
    assert!(w.iter().all(|&w| w < 0.5), "a point stayed inside");
    let after = signed_hits(&s, &x, &mut hints);
    assert!(after.iter().all(|h| h.distance >= clearance * 0.999));
}

#[test]
fn recovery_empties_a_sphere() {
    check_recovery(
        sphere(DVec3::ZERO, 0.1, 24, 32),
        random_points(1, 500, -0.15, 0.15),
    );
}

#[test]
fn recovery_empties_a_bent_tube_in_its_concave_side() {
    // A 120° bend: points crowd the inner (concave) side of the elbow.
    let tube = bent_tube(0.04, 0.08, 2.0 * std::f64::consts::PI / 3.0, 40, 24);
    let pts = random_points(2, 800, -0.05, 0.2);
    check_recovery(tube, pts);
}

/// A flat 2 × 2 layer at z = 0, wound to face +z (counter-clockwise seen from above) when
/// `up`, else −z.
fn flat_layer(up: bool) -> Surface {
    let faces = if up {
        vec![[0, 1, 2], [0, 2, 3]]
    } else {
        vec![[0, 2, 1], [0, 3, 2]]
    };
    let corners = vec![
        DVec3::new(-1.0, -1.0, 0.0),
        DVec3::new(1.0, -1.0, 0.0),
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(-1.0, 1.0, 0.0),
    ];
    Surface::new(TriMesh::new(corners, faces, "layer").unwrap())
}

#[test]
fn layer_push_moves_the_end_behind_along_the_normal() {
    // Regression (layers issue): the end of an edge behind an inner layer used to jump to
    // the crossing point, shortening the edge to nothing and stretching its neighbours.
    // It is now pushed along the crossed triangle's normal only.
    use redress_core::collider::Colliders;
    use redress_core::recover::recover_layer_edge_list;
    let body = Surface::new(sphere(DVec3::new(0.0, 0.0, -1.0), 0.5, 12, 16));
    let layers = vec![flat_layer(true)];
    let col = Colliders::new(&body, &layers);
    let clearance = 0.002;
    let (behind, front) = (DVec3::new(0.1, 0.2, -0.01), DVec3::new(0.12, 0.2, 0.01));
    let mut x = vec![behind, front];
    let mut hints = vec![0u32; 2 * col.count()];
    let hits = col.all_hits(&x, &mut hints);
    let pushed = recover_layer_edge_list(col, &mut x, &[[0, 1]], &hits, &[false; 2], clearance);
    assert_eq!(pushed, vec![0]);
    assert_eq!(x[1], front, "the end in front stays");
    assert!((x[0].x - behind.x).abs() < 1e-15 && (x[0].y - behind.y).abs() < 1e-15);
    assert!(
        (x[0].z - clearance).abs() < 1e-12,
        "in front by the clearance: {}",
        x[0].z
    );
    assert!((x[1] - x[0]).length() > 0.015, "the edge keeps its length");
}

#[test]
fn layer_push_never_moves_a_vertex_toward_the_body() {
    // Regression (layers issue, female pair × standing02): where the inner layer folds, its
    // under sheet faces the body, and the one-sided side against it sent outer vertices
    // down under the inner layer. The same flat layer as above, wound to face the body
    // (−z): the end nearer the body is "in front" of it, and the push would take the far
    // end down toward the body; it is refused, and both ends stay where they are.
    use redress_core::collider::Colliders;
    use redress_core::recover::recover_layer_edge_list;
    let body = Surface::new(sphere(DVec3::new(0.0, 0.0, -1.0), 0.5, 12, 16));
    let layers = vec![flat_layer(false)];
    let col = Colliders::new(&body, &layers);
    let (near, far) = (DVec3::new(0.1, 0.2, -0.01), DVec3::new(0.12, 0.2, 0.01));
    for edge in [[0u32, 1], [1, 0]] {
        let mut x = vec![near, far];
        let mut hints = vec![0u32; 2 * col.count()];
        let hits = col.all_hits(&x, &mut hints);
        let before: Vec<f64> = x
            .iter()
            .map(|&p| body.signed_closest(p, None).distance)
            .collect();
        recover_layer_edge_list(col, &mut x, &[edge], &hits, &[false; 2], 0.002);
        for (k, &p) in x.iter().enumerate() {
            let d = body.signed_closest(p, None).distance;
            assert!(
                d >= before[k] - 1e-12,
                "vertex {k} moved toward the body: {} -> {d}",
                before[k]
            );
        }
        assert_eq!(x, vec![near, far], "edge {edge:?}: nothing moves");
    }
}

#[test]
fn cached_hits_at_edge_ends_match_the_full_search() {
    use redress_core::collider::{Colliders, HitCache};
    let body = Surface::new(sphere(DVec3::ZERO, 0.3, 16, 24));
    let layers = vec![Surface::new(sphere(DVec3::ZERO, 0.32, 12, 16))];
    let col = Colliders::new(&body, &layers);
    let x = random_points(21, 200, -0.4, 0.4);
    let edges: Vec<[u32; 2]> = (0..20).map(|k| [k * 7 % 200, (k * 13 + 5) % 200]).collect();
    let s = col.count();
    let mut full_hints = vec![0u32; x.len() * s];
    let full = col.all_hits(&x, &mut full_hints);
    let mut cache = HitCache::default();
    let mut hints = vec![0u32; x.len() * s];
    let some = cache.at(&col, &x, &mut hints, &edges).to_vec();
    assert_eq!(some.len(), full.len());
    let same = |a: &redress_core::surface::SignedHit, b: &redress_core::surface::SignedHit| {
        assert_eq!(a.hit.tri, b.hit.tri);
        assert_eq!(a.distance, b.distance);
        assert_eq!(a.normal, b.normal);
    };
    for &i in edges.iter().flatten() {
        for k in 0..s {
            let r = i as usize * s + k;
            same(&some[r], &full[r]);
            assert_eq!(hints[r], full_hints[r]);
        }
    }
    // Some points move: asked again (for every row, from stale hints), the cache answers
    // what a full search of the moved points answers, kept rows and searched ones alike.
    let mut y = x.clone();
    for p in y.iter_mut().step_by(3) {
        *p *= 1.1;
    }
    let all: Vec<[u32; 2]> = (0..y.len() as u32 / 2)
        .map(|k| [2 * k, 2 * k + 1])
        .collect();
    let cached = cache.at(&col, &y, &mut hints, &all).to_vec();
    let again = col.all_hits(&y, &mut vec![0u32; y.len() * s]);
    for (a, b) in cached.iter().zip(&again) {
        same(a, b);
    }
}

/// Layers issue (session 15): a vertex left behind the layer beneath, its edges all through
/// that layer while its neighbours lie over it, goes back in front of it; a vertex with
/// only one edge through stays where it is.
#[test]
fn issue_layers_a_vertex_left_behind_the_inner_layer_goes_back_in_front() {
    use redress_core::collider::Colliders;
    use redress_core::recover::recover_wrong_side;
    let body = Surface::new(sphere(DVec3::ZERO, 0.3, 32, 48));
    let layers = vec![Surface::new(sphere(DVec3::ZERO, 0.32, 32, 48))];
    let col = Colliders::new(&body, &layers);
    let clearance = 0.002;
    // A fan around +x: the centre 3 mm behind the layer, six neighbours 10 mm over it.
    let up = DVec3::X;
    let ring = |r: f64, k: usize| {
        let a = k as f64 * std::f64::consts::TAU / 6.0;
        (up + DVec3::new(0.0, a.cos(), a.sin()) * 0.05).normalize() * r
    };
    let mut x = vec![up * 0.317];
    x.extend((0..6).map(|k| ring(0.33, k)));
    // A second fan around −x: its centre behind too, but only one neighbour over the layer.
    x.push(-up * 0.317);
    x.extend((0..6).map(|k| {
        let p = ring(1.0, k);
        DVec3::new(-p.x, p.y, p.z) * if k == 0 { 0.33 } else { 0.316 }
    }));
    let mut edges: Vec<[u32; 2]> = (1..7).map(|k| [0, k]).collect();
    edges.extend((8..14).map(|k| [7, k]));
    let mut hints = vec![0u32; x.len() * 2];
    let hits = col.all_hits(&x, &mut hints);
    let crossing = |x: &[DVec3], e: [u32; 2]| {
        let l = &layers[0];
        l.bvh
            .segment_crosses(&l.mesh, x[e[0] as usize], x[e[1] as usize])
    };
    assert!(edges[..6].iter().all(|&e| crossing(&x, e)));
    let before = x.clone();
    let pinned = vec![false; x.len()];
    let moved = recover_wrong_side(col, &mut x, &edges, &hits, &pinned, clearance);
    assert_eq!(moved, 1);
    let d = layers[0].signed_closest(x[0], None).distance;
    assert!((d - clearance).abs() < 1e-9, "centre {d} m from the layer");
    assert!(edges[..6].iter().all(|&e| !crossing(&x, e)));
    assert_eq!(&x[1..], &before[1..], "nothing else moves");
}

/// Short edges around the concave side of a bent tube, both ends outside: random points
/// near the surface, each with a random partner within `reach`.
fn edges_near_the_tube(seed: u64, n: usize, reach: f64) -> (Surface, Vec<DVec3>, Vec<[u32; 2]>) {
    use rand::Rng;
    let tube = bent_tube(0.04, 0.08, 2.0 * std::f64::consts::PI / 3.0, 40, 24);
    let s = Surface::new(tube);
    let mut g = rng(seed);
    let mut x = Vec::new();
    let mut edges = Vec::new();
    while edges.len() < n {
        let a = DVec3::new(
            g.gen_range(-0.05..0.2),
            g.gen_range(-0.05..0.2),
            g.gen_range(-0.05..0.2),
        );
        let b = a + DVec3::new(
            g.gen_range(-reach..reach),
            g.gen_range(-reach..reach),
            g.gen_range(-reach..reach),
        );
        // Ends outside and near the body: the edges the recovery has to test.
        let near = |p: DVec3| {
            let d = s.signed_closest(p, None).distance;
            d > 0.0 && d < 0.01
        };
        if near(a) && near(b) {
            let k = x.len() as u32;
            x.extend([a, b]);
            edges.push([k, k + 1]);
        }
    }
    (s, x, edges)
}

/// The push of `recover_edge_list` worked out by brute force: every triangle tested
/// against the whole segment.
fn brute_edge_pushes(s: &Surface, x: &[DVec3], edges: &[[u32; 2]], clearance: f64) -> Vec<DVec3> {
    use redress_core::bvh::traverse::segment_triangle;
    let mut acc = vec![(DVec3::ZERO, 0u32); x.len()];
    for e in edges {
        let (a, b) = (x[e[0] as usize], x[e[1] as usize]);
        let mut hits: Vec<(f64, usize)> = Vec::new();
        for (t, _) in s.mesh.faces.iter().enumerate() {
            let [p0, p1, p2] = s.mesh.corners(t);
            if let Some(u) = segment_triangle(a, b - a, p0, p1, p2) {
                hits.push((u, t));
            }
        }
        if hits.len() < 2 {
            continue;
        }
        let first = *hits.iter().min_by(|p, q| p.0.total_cmp(&q.0)).unwrap();
        let last = *hits.iter().max_by(|p, q| p.0.total_cmp(&q.0)).unwrap();
        let mid = a + (b - a) * (0.5 * (first.0 + last.0));
        let h = s.signed_closest(mid, None);
        if h.distance >= clearance {
            continue;
        }
        let across = s.normals.face[first.1] + s.normals.face[last.1];
        let dir = across
            .try_normalize()
            .filter(|d| d.dot(h.normal) > 0.0)
            .unwrap_or(h.normal);
        for &v in e {
            acc[v as usize].0 += dir * (clearance - h.distance);
            acc[v as usize].1 += 1;
        }
    }
    x.iter()
        .zip(acc)
        .map(|(&p, (d, c))| if c > 0 { p + d / c as f64 } else { p })
        .collect()
}

#[test]
fn edge_pushes_searching_between_the_end_balls_match_whole_segments_by_brute_force() {
    // Only the part of an edge outside the balls its ends' distances clear is searched:
    // the crossings, and so the pushes, must be those of the whole segment.
    let clearance = 0.001;
    let (s, x0, edges) = edges_near_the_tube(7, 3000, 0.03);
    let mut hints = vec![0u32; x0.len()];
    let d: Vec<f64> = signed_hits(&s, &x0, &mut hints)
        .iter()
        .map(|h| h.distance)
        .collect();
    let pinned = vec![false; x0.len()];
    let mut x = x0.clone();
    let pushed = recover_edge_list(&s, &mut x, &edges, &d, &pinned, clearance);
    let want = brute_edge_pushes(&s, &x0, &edges, clearance);
    assert!(
        pushed.len() > 30,
        "fixture should have crossing edges: {}",
        pushed.len()
    );
    for (p, q) in x.iter().zip(&want) {
        assert!((*p - *q).length() < 1e-12, "{p} != {q}");
    }
}

#[test]
fn a_recovered_vertex_distance_bounds_its_true_distance() {
    // Regression (session 22): a pushed vertex's hit kept the clearance as its distance,
    // which a push into the concave side of a bend does not reach; edge tests that trust
    // it as a bound can miss a crossing.
    let clearance = 0.015;
    let tube = bent_tube(0.04, 0.05, 2.0 * std::f64::consts::PI / 3.0, 40, 24);
    let s = Surface::new(tube);
    let mut x = random_points(3, 2000, -0.05, 0.2);
    let mut hints = vec![0u32; x.len()];
    let mut pinned = vec![false; x.len()];
    let found = signed_hits(&s, &x, &mut hints);
    let keep = |_: usize| DVec3::ZERO;
    let (c, hits) = recover_vertices_from(
        Colliders::body(&s),
        &mut x,
        &mut hints,
        &mut pinned,
        clearance,
        &keep,
        found,
    );
    assert!(c.vertices > 100);
    let exact = signed_hits(&s, &x, &mut hints);
    let mut short = 0;
    for (h, e) in hits.iter().zip(&exact) {
        assert!(
            h.distance <= e.distance + 1e-12,
            "{} > {}",
            h.distance,
            e.distance
        );
        short += usize::from(e.distance < clearance * 0.99);
    }
    assert!(
        short > 0,
        "fixture should push some vertex short of the clearance"
    );
}

#[test]
fn recovering_a_subset_moves_what_the_whole_recovery_moves_there() {
    let clearance = 0.002;
    let s = Surface::new(sphere(DVec3::ZERO, 0.1, 24, 32));
    let x0 = random_points(4, 600, -0.15, 0.15);
    let mut hints0 = vec![0u32; x0.len()];
    let found = signed_hits(&s, &x0, &mut hints0);
    let keep = |i: usize| x0[i];
    let (mut x_all, mut pin_all, mut h_all) = (x0.clone(), vec![false; x0.len()], hints0.clone());
    recover_vertices_from(
        Colliders::body(&s),
        &mut x_all,
        &mut h_all,
        &mut pin_all,
        clearance,
        &keep,
        found.clone(),
    );
    let at: Vec<usize> = (0..x0.len()).step_by(3).collect();
    let (mut x, mut pinned, mut hits) = (x0.clone(), vec![false; x0.len()], found);
    let (_, moved) = recover_vertices_at(
        Colliders::body(&s),
        &mut x,
        &hints0,
        &mut pinned,
        clearance,
        &keep,
        &mut hits,
        &at,
    );
    assert!(moved.len() > 20);
    for i in 0..x0.len() {
        let want = if i % 3 == 0 { x_all[i] } else { x0[i] };
        assert_eq!(x[i], want);
        assert_eq!(moved.contains(&i), i % 3 == 0 && x_all[i] != x0[i]);
    }
}
