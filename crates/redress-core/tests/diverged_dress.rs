//! Regression (robustness sweep, session 24): a drape step of 1e300 s overflowed the solve,
//! and the collision query of a non-finite point indexed triangle `u32::MAX` (a panic
//! inside rayon). A dress that diverges is refused by name; it never returns NaN.

mod common;

use common::bent_tube;
use redress_core::{BindOptions, Binding, DrapeOptions, DressOptions, Error};

#[test]
fn a_diverging_drape_is_refused_not_a_panic() {
    let body = bent_tube(0.05, 0.3, 0.2, 24, 16);
    let garment = bent_tube(0.056, 0.3, 0.2, 12, 12);
    let b = Binding::new(garment, body, BindOptions::default()).expect("binds");
    let pose = bent_tube(0.05, 0.3, 0.5, 24, 16).positions;
    let mut state = b.state();
    for drape in [
        DrapeOptions {
            dt: 1e300,
            ..DrapeOptions::default()
        },
        DrapeOptions {
            gravity: [0.0, -1e300, 0.0],
            ..DrapeOptions::default()
        },
    ] {
        let opt = DressOptions {
            drape,
            ..DressOptions::default()
        };
        match b.dress(&pose, &opt, &mut state) {
            Err(Error::InvalidOption(m)) => assert!(m.contains("diverged"), "{m}"),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
    // The state is still good for a sound dress.
    let out = b
        .dress(&pose, &DressOptions::default(), &mut state)
        .expect("dresses");
    assert!(out.vertices.iter().all(|p| p.is_finite()));
}
