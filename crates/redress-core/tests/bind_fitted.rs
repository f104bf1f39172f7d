//! Bind refuses a garment that is not worn on the rest body (another unit, another place)
//! and names the problem; a sleeve on its tube binds. Regression of the foundation issue's
//! bad-input rule: before, such a garment was bound and dressed into noise without a word.

mod common;

use common::{bent_tube, sphere};
use redress_core::{BindOptions, Binding, DVec3, Error};

fn sleeve_and_tube() -> (redress_core::TriMesh, redress_core::TriMesh) {
    (
        bent_tube(0.056, 0.3, 0.2, 12, 12),
        bent_tube(0.05, 0.3, 0.2, 24, 16),
    )
}

fn mismatch(r: Result<Binding, Error>) -> String {
    match r {
        Err(Error::Mismatch(m)) => m,
        other => panic!("expected a mismatch error, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn a_fitted_sleeve_binds() {
    let (g, body) = sleeve_and_tube();
    assert!(Binding::new(g, body, BindOptions::default()).is_ok());
}

#[test]
fn a_garment_a_hundred_times_the_body_is_refused() {
    let (mut g, body) = sleeve_and_tube();
    g.positions.iter_mut().for_each(|p| *p *= 100.0);
    let m = mismatch(Binding::new(g, body, BindOptions::default()));
    assert!(m.contains("the size of the rest body"), "{m}");
}

#[test]
fn a_garment_away_from_the_body_is_refused() {
    let (mut g, body) = sleeve_and_tube();
    // Two metres from a tube a fraction of a metre long: far beyond a quarter of its size.
    g.positions
        .iter_mut()
        .for_each(|p| *p += DVec3::new(2.0, 0.0, 0.0));
    let m = mismatch(Binding::new(g, body, BindOptions::default()));
    assert!(m.contains("median"), "{m}");
}

#[test]
fn a_small_piece_on_the_body_binds() {
    // A button: a hundredth of the body's size, on its surface (no lower size bound).
    let body = sphere(DVec3::ZERO, 0.3, 24, 32);
    let button = sphere(DVec3::new(0.0, 0.0, 0.305), 0.004, 6, 8);
    assert!(Binding::new(button, body, BindOptions::default()).is_ok());
}
