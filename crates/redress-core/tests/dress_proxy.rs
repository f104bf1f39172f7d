//! A garment dressed through its proxy ([`redress_core::wrap`]): outside the body, the rest
//! pose kept, rigid motions followed, batches and warm starts as for any garment.

mod common;

use common::bent_tube;
use glam::DQuat;
use redress_core::surface::Surface;
use redress_core::{BindOptions, Binding, DVec3, DressOptions, WarmStart};

/// A fine sleeve (2,400 vertices) over a tube, bound through a proxy of about 300 (with
/// `proxy_above` 1,000), and the tube bent further in three poses.
fn case() -> (Binding, Vec<Vec<DVec3>>) {
    case_above(1_000)
}

fn case_above(proxy_above: usize) -> (Binding, Vec<Vec<DVec3>>) {
    let body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    let garment = bent_tube(0.056, 0.3, 0.2, 59, 40);
    let opt = BindOptions {
        proxy_above,
        proxy_vertices: 300,
        ..Default::default()
    };
    let b = Binding::new(garment, body, opt).expect("binds");
    // Bent further at the same length, as a limb bends.
    let poses = [0.3, 0.45, 0.6]
        .iter()
        .map(|&a| bent_tube(0.05, 0.06 / a, a, 24, 16).positions)
        .collect();
    (b, poses)
}

#[test]
fn a_large_garment_is_dressed_through_its_proxy_and_kept_outside() {
    let (b, poses) = case();
    let proxy = b.proxy.as_ref().expect("a proxy above proxy_above");
    assert!(
        (150..=600).contains(&proxy.vertices.len()),
        "{}",
        proxy.vertices.len()
    );
    let opt = DressOptions::default();
    let mut state = b.state();
    let rest_body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    for p in &poses {
        let out = b.dress(p, &opt, &mut state).expect("dresses");
        assert_eq!(out.vertices.len(), b.len());
        let mut body = Surface::new(rest_body.clone());
        body.set_positions(p, "pose").unwrap();
        // Checked here against the posed body itself, not the report.
        for (i, x) in out.vertices.iter().enumerate() {
            let d = body.signed_closest(*x, None).distance;
            assert!(out.pinched[i] || d >= 0.0, "vertex {i} inside by {d}");
        }
        assert_eq!(out.report.inside, 0);
        // The wrap keeps the proxy's stretch: the garment's is the proxy's own (dressed
        // alone), within 0.02, in every pose.
        let alone = proxy
            .binding
            .dress(p, &opt, &mut proxy.binding.state())
            .unwrap();
        let (mine, its) = (out.report.stretch_p99, alone.report.stretch_p99);
        assert!(mine <= its + 0.02, "garment {mine} vs proxy {its}");
        let names: Vec<&str> = out.timings_ms.iter().map(|t| t.0).collect();
        assert!(
            names.contains(&"wrap") && names.last() == Some(&"total"),
            "{names:?}"
        );
    }
}

#[test]
fn dressing_the_rest_pose_through_a_proxy_keeps_the_bound_garment() {
    let (b, _) = case();
    let rest = b.body.mesh.positions.clone();
    let out = b
        .dress(&rest, &DressOptions::default(), &mut b.state())
        .unwrap();
    let moved = out
        .vertices
        .iter()
        .zip(&b.bound)
        .map(|(a, c)| (*a - *c).length())
        .fold(0.0, f64::max);
    assert!(moved < 1e-4, "moved {moved} m");
}

#[test]
fn a_rigidly_moved_body_moves_a_proxied_garment_rigidly() {
    let (b, poses) = case();
    let q = DQuat::from_axis_angle(DVec3::new(0.3, 1.0, -0.2).normalize(), 0.9);
    let t = DVec3::new(0.4, -0.1, 1.5);
    // Without the drape: gravity does not turn with the body.
    let mut opt = DressOptions::default();
    opt.drape.steps = 0;
    let here = b.dress(&poses[1], &opt, &mut b.state()).unwrap();
    let moved: Vec<DVec3> = poses[1].iter().map(|&p| q * p + t).collect();
    let there = b.dress(&moved, &opt, &mut b.state()).unwrap();
    for (a, c) in there.vertices.iter().zip(&here.vertices) {
        assert!((*a - (q * *c + t)).length() < 1e-9, "{a} vs {}", q * *c + t);
    }
}

#[test]
fn a_batch_through_a_proxy_equals_one_dress_per_pose() {
    let (b, poses) = case();
    let opt = DressOptions::default();
    let refs: Vec<&[DVec3]> = poses.iter().map(|p| p.as_slice()).collect();
    let batch = b.dress_batch(&refs, &opt).expect("dresses");
    let mut state = b.state();
    for (p, (out, _)) in poses.iter().zip(&batch).rev() {
        let one = b.dress(p, &opt, &mut state).expect("dresses");
        assert_eq!(one.vertices, out.vertices);
    }
}

#[test]
fn a_warm_start_through_a_proxy_carries_the_proxys_own_last_frame() {
    let (b, poses) = case();
    let opt = DressOptions::default();
    let mut state = b.state();
    let (first, conformed) = b.dress_warm(&poses[0], &opt, &mut state, None).unwrap();
    let warm = WarmStart {
        vertices: &first.vertices,
        conformed: &conformed,
        velocities: &first.velocities,
    };
    // The same warm start with the state that made it (the proxy's own last frame) and
    // with a fresh state (the garment's arrays at the proxy's vertices): both dress, both
    // outside, and they agree to within a few millimetres.
    let (same, _) = b
        .dress_warm(&poses[1], &opt, &mut state, Some(warm))
        .unwrap();
    let (fresh, _) = b
        .dress_warm(&poses[1], &opt, &mut b.state(), Some(warm))
        .unwrap();
    assert_eq!(same.report.inside, 0);
    assert_eq!(fresh.report.inside, 0);
    let gap = same
        .vertices
        .iter()
        .zip(&fresh.vertices)
        .map(|(a, c)| (*a - *c).length())
        .fold(0.0, f64::max);
    assert!(gap < 5e-3, "{gap}");
    assert!(same.vertices.iter().all(|p| p.is_finite()));
}

#[test]
fn a_garment_at_or_under_proxy_above_is_dressed_itself() {
    let body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    let garment = bent_tube(0.056, 0.3, 0.2, 12, 12);
    let b = Binding::new(garment, body, BindOptions::default()).unwrap();
    assert!(b.proxy.is_none());
}

#[test]
fn a_garment_the_simplifier_cannot_reduce_is_dressed_itself() {
    // 400 separate small triangles around the tube (1,200 vertices, no two sharing one).
    let body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    for k in 0..400u32 {
        let (t, a) = (
            (k / 20) as f64 / 20.0,
            (k % 20) as f64 / 20.0 * std::f64::consts::TAU,
        );
        let at = |dt: f64, da: f64| {
            let (t, a) = (t + dt, a + da);
            let c = DVec3::new(0.3 * (1.0 - (0.2 * t).cos()), 0.3 * (0.2 * t).sin(), 0.0);
            let tang = DVec3::new((0.2 * t).sin(), (0.2 * t).cos(), 0.0);
            let n1 = DVec3::new((0.2 * t).cos(), -(0.2 * t).sin(), 0.0);
            c + (n1 * a.cos() + tang.cross(n1) * a.sin()) * 0.056
        };
        let i = positions.len() as u32;
        positions.extend([at(0.0, 0.0), at(0.02, 0.0), at(0.0, 0.1)]);
        faces.push([i, i + 1, i + 2]);
    }
    let garment = redress_core::TriMesh::new(positions, faces, "soup").unwrap();
    let opt = BindOptions {
        proxy_above: 500,
        proxy_vertices: 100,
        ..Default::default()
    };
    let b = Binding::new(garment, body, opt).expect("binds");
    assert!(b.proxy.is_none());
    let out = b
        .dress(
            &b.body.mesh.positions.clone(),
            &DressOptions::default(),
            &mut b.state(),
        )
        .unwrap();
    assert_eq!(out.report.inside, 0);
}
