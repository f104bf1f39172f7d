//! Penetration recovery leaves nothing inside a sphere or a bent tube (judged by the
//! winding number), and the pseudo-normal sign agrees with the winding number.
mod common;

use common::*;
use redress_core::recover::{recover_vertices, signed_hits};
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
