//! `Binding::dress_batch`: many poses at once equal one dress per pose, bad poses named.

mod common;

use common::bent_tube;
use redress_core::{BindOptions, Binding, DVec3, DressOptions, Error};

/// A loose sleeve over a tube at rest, and the tube bent further in each pose.
fn case() -> (Binding, Vec<Vec<DVec3>>) {
    let body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    let garment = bent_tube(0.056, 0.3, 0.2, 12, 12);
    let b = Binding::new(garment, body, BindOptions::default()).expect("binds");
    let poses = (1..6)
        .map(|k| bent_tube(0.05, 0.3, 0.2 + 0.15 * k as f64, 24, 16).positions)
        .collect();
    (b, poses)
}

#[test]
fn batch_equals_one_dress_per_pose() {
    let (b, poses) = case();
    let opt = DressOptions::default();
    let refs: Vec<&[DVec3]> = poses.iter().map(|p| p.as_slice()).collect();
    let batch = b.dress_batch(&refs, &opt).expect("dresses");
    assert_eq!(batch.len(), poses.len());
    // One state for all the single dresses, in reverse order: a cold dress must not depend
    // on the poses dressed before it.
    let mut state = b.state();
    for (p, (out, _)) in poses.iter().zip(&batch).rev() {
        let one = b.dress(p, &opt, &mut state).expect("dresses");
        assert_eq!(one.vertices, out.vertices);
        assert_eq!(one.pinched, out.pinched);
    }
    let bent = &batch[4].0;
    assert!(
        bent.vertices != batch[0].0.vertices,
        "poses differ, so must the garments"
    );
}

#[test]
fn a_bad_pose_is_named_and_nothing_is_dressed() {
    let (b, mut poses) = case();
    poses[3][7].x = f64::NAN;
    let refs: Vec<&[DVec3]> = poses.iter().map(|p| p.as_slice()).collect();
    let e = b.dress_batch(&refs, &DressOptions::default()).unwrap_err();
    assert!(matches!(e, Error::InvalidMesh(_)), "{e}");
    assert!(e.to_string().contains("pose 3"), "{e}");
    poses[3].pop();
    let refs: Vec<&[DVec3]> = poses.iter().map(|p| p.as_slice()).collect();
    let e = b.dress_batch(&refs, &DressOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Mismatch(_)), "{e}");
    assert!(e.to_string().contains("pose 3: posed body has"), "{e}");
}

#[test]
fn an_empty_batch_is_empty() {
    let (b, _) = case();
    assert!(b
        .dress_batch(&[], &DressOptions::default())
        .expect("ok")
        .is_empty());
}

#[test]
fn a_mirrored_pose_is_refused() {
    // Regression (foundation issue, bad input): a pose with one axis flipped (left- and
    // right-handed exports) was dressed into a garment turned inside out.
    let (b, poses) = case();
    let mirrored: Vec<DVec3> = poses[1]
        .iter()
        .map(|p| DVec3::new(p.x, p.y, -p.z))
        .collect();
    let mut state = b.state();
    let e = b
        .dress(&mirrored, &DressOptions::default(), &mut state)
        .unwrap_err();
    assert!(matches!(e, Error::InvalidMesh(_)), "{e}");
    assert!(e.to_string().contains("mirror image"), "{e}");
    // The same pose unmirrored, turned half a turn about an axis, dresses.
    let turned: Vec<DVec3> = poses[1]
        .iter()
        .map(|p| DVec3::new(-p.x, p.y, -p.z))
        .collect();
    assert!(b
        .dress(&turned, &DressOptions::default(), &mut state)
        .is_ok());
}
