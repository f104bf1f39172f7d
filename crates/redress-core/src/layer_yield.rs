//! Layer yield: at rest, an inner garment gives way under the garment worn over it.
//!
//! Two garments not made to be worn together cross at rest (the shared pairs: 41% and 14%
//! of the outer layer's edges). The rest repair of the outer layer pushes it out of the
//! inner one; where the inner is the looser of the two (a wide sleeve under a narrow cuff),
//! that stretches the outer by as much as the inner is loose: on the male pair the outer's
//! bound stretch p99 was 46% and its max 387% at rest, against 1.3% and 19% bound alone.
//! Cloth under cloth gives way instead: here the inner layer is pressed toward the body
//! wherever the outer layer (as modelled, before any repair) lies beneath it, down to the
//! body clearance, its edges free to shorten (the cloth buckles below the mesh's
//! resolution) to `1 − compression` of their length and held within `1 + threshold`
//! (Gauss–Seidel position adjustment between the pushes). The outer layer's repair then
//! pushes out only what is left.

use crate::collider::LAYER_REACH;
use crate::error::{Error, Result};
use crate::position_adjust::{position_adjust, AdjustOptions, Springs};
use crate::surface::Surface;
use glam::DVec3;
use rayon::prelude::*;

/// Options of [`layer_yield`].
#[derive(Debug, Clone, Copy)]
pub struct YieldOptions {
    /// Gap kept under the outer layer, metres.
    pub layer_clearance: f64,
    /// Gap kept outside the body, metres.
    pub body_clearance: f64,
    /// Shortest edge allowed, as a share of its rest length taken off (0.5 = half).
    pub compression: f64,
    /// Longest edge allowed, as a share of its rest length added.
    pub threshold: f64,
    /// Most push-and-adjust rounds.
    pub iterations: usize,
    /// Position-adjustment passes per round.
    pub passes: usize,
}

impl Default for YieldOptions {
    fn default() -> Self {
        Self {
            layer_clearance: 0.001,
            body_clearance: 0.002,
            compression: YIELD_COMPRESSION,
            threshold: 0.01,
            iterations: 40,
            passes: 10,
        }
    }
}

/// Compression the yielding layer may take. The dress afterwards allows its own
/// compression (30% by default) on top of the binding's working lengths, which start at
/// the yielded lengths (see `Binding::new_layered_from`).
pub const YIELD_COMPRESSION: f64 = 0.5;

/// What [`layer_yield`] did.
#[derive(Debug, Clone, Copy, Default)]
pub struct YieldReport {
    /// Vertices pressed under the outer layer at least once.
    pub pressed: usize,
    /// Vertices still above the outer layer (or within the gap) at the end.
    pub above_after: usize,
    /// Largest move, metres.
    pub max_move: f64,
    /// Rounds made.
    pub iterations: usize,
}

/// The inner layer `x0` `(n, 3)` (metres, with its edge `springs`) pressed under `outer`
/// (an open surface wound to face away from the body) and kept outside `body`. Returns the
/// yielded positions `(n, 3)` and what moved.
pub fn layer_yield(
    x0: &[DVec3],
    springs: &Springs,
    outer: &Surface,
    body: &Surface,
    opt: &YieldOptions,
) -> Result<(Vec<DVec3>, YieldReport)> {
    check(opt)?;
    let n = x0.len();
    let mut x = x0.to_vec();
    let mut outer_hints = vec![0u32; n];
    let mut body_hints = vec![0u32; n];
    let mut pressed = vec![false; n];
    let weight = vec![1.0; n];
    let pa = AdjustOptions {
        threshold: opt.threshold,
        compression: opt.compression,
        max_passes: opt.passes,
        omega: 1.0,
        tolerance: 1e-4,
        stop_on_stall: false,
    };
    let tol = opt.layer_clearance * 1e-2;
    let mut report = YieldReport::default();
    for it in 0..opt.iterations {
        let above = press_under(&mut x, &mut outer_hints, outer, opt.layer_clearance, tol);
        report.iterations = it + 1;
        for &i in &above {
            pressed[i] = true;
        }
        keep_out(&mut x, &mut body_hints, body, opt.body_clearance);
        if above.is_empty() {
            break;
        }
        position_adjust(&mut x, springs, &weight, &pa);
    }
    keep_out(&mut x, &mut body_hints, body, opt.body_clearance);
    report.above_after = above_count(&x, &mut outer_hints, outer, opt.layer_clearance, tol);
    report.pressed = pressed.iter().filter(|&&p| p).count();
    report.max_move = x
        .iter()
        .zip(x0)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    Ok((x, report))
}

fn check(opt: &YieldOptions) -> Result<()> {
    let bad = |m: String| Err(Error::InvalidOption(m));
    if !(opt.layer_clearance >= 0.0 && opt.layer_clearance < LAYER_REACH) {
        return bad(format!(
            "layer clearance must be in [0, {LAYER_REACH}) m, got {}",
            opt.layer_clearance
        ));
    }
    if !(opt.body_clearance >= 0.0 && opt.body_clearance < 0.1) {
        return bad(format!(
            "body clearance must be in [0, 0.1) m, got {}",
            opt.body_clearance
        ));
    }
    if !(opt.compression >= 0.0 && opt.compression < 1.0) {
        return bad(format!(
            "yield compression must be in [0, 1), got {}",
            opt.compression
        ));
    }
    if !(opt.threshold >= 0.0 && opt.threshold.is_finite()) {
        return bad(format!(
            "yield threshold must be >= 0, got {}",
            opt.threshold
        ));
    }
    Ok(())
}

/// Where `p`'s side of `outer` is to be believed: within reach and off its border.
fn under_target(outer: &Surface, p: DVec3, hint: u32, gap: f64) -> (u32, Option<DVec3>) {
    let h = outer.signed_closest(p, Some(hint));
    let believed = h.distance.abs() < LAYER_REACH && !outer.on_border(&h.hit);
    let target = (believed && h.distance > -gap).then(|| p - h.normal * (h.distance + gap));
    (h.hit.tri, target)
}

/// Press every vertex of `x` above `outer` (or within `gap` under it) to `gap` under it;
/// returns those moved by more than `tol`.
fn press_under(
    x: &mut [DVec3],
    hints: &mut [u32],
    outer: &Surface,
    gap: f64,
    tol: f64,
) -> Vec<usize> {
    let found: Vec<(u32, Option<DVec3>)> = x
        .par_iter()
        .zip(hints.par_iter())
        .map(|(p, &h)| under_target(outer, *p, h, gap))
        .collect();
    let mut moved = Vec::new();
    for (i, (tri, target)) in found.into_iter().enumerate() {
        hints[i] = tri;
        if let Some(t) = target {
            if (t - x[i]).length() > tol {
                moved.push(i);
            }
            x[i] = t;
        }
    }
    moved
}

fn above_count(x: &[DVec3], hints: &mut [u32], outer: &Surface, gap: f64, tol: f64) -> usize {
    x.iter()
        .zip(hints.iter())
        .filter(|(p, &h)| {
            under_target(outer, **p, h, gap)
                .1
                .is_some_and(|t| (t - **p).length() > tol)
        })
        .count()
}

/// Every vertex of `x` closer to `body` than `clearance` (or inside) put at `clearance`
/// outside its closest point.
fn keep_out(x: &mut [DVec3], hints: &mut [u32], body: &Surface, clearance: f64) {
    x.par_iter_mut()
        .zip(hints.par_iter_mut())
        .for_each(|(p, hint)| {
            let h = body.signed_closest(*p, Some(*hint));
            *hint = h.hit.tri;
            if h.distance < clearance {
                *p = h.hit.point + h.normal * clearance;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{edge_lengths, unique_edges, TriMesh};

    /// An open cylinder of `radius` around the y axis, `rings` × `around` vertices, faces
    /// wound outward; and a closed one (capped) for a body.
    fn cylinder(radius: f64, rings: usize, around: usize, closed: bool) -> TriMesh {
        let mut positions = Vec::new();
        for r in 0..rings {
            let y = -0.5 + r as f64 / (rings - 1) as f64;
            for a in 0..around {
                let t = std::f64::consts::TAU * a as f64 / around as f64;
                positions.push(DVec3::new(radius * t.cos(), y, radius * t.sin()));
            }
        }
        let mut faces = Vec::new();
        let id = |r: usize, a: usize| (r * around + a % around) as u32;
        for r in 0..rings - 1 {
            for a in 0..around {
                // Counter-clockwise seen from outside (+radial).
                faces.push([id(r, a), id(r + 1, a), id(r, a + 1)]);
                faces.push([id(r, a + 1), id(r + 1, a), id(r + 1, a + 1)]);
            }
        }
        if closed {
            let (bottom, top) = (positions.len() as u32, positions.len() as u32 + 1);
            positions.push(DVec3::new(0.0, -0.5, 0.0));
            positions.push(DVec3::new(0.0, 0.5, 0.0));
            for a in 0..around {
                faces.push([bottom, id(0, a), id(0, a + 1)]);
                faces.push([top, id(rings - 1, a + 1), id(rings - 1, a)]);
            }
        }
        TriMesh::new(positions, faces, "cylinder").unwrap()
    }

    fn springs(m: &TriMesh) -> Springs {
        let edges = unique_edges(&m.faces);
        let rest = edge_lengths(&m.positions, &edges);
        Springs { edges, rest }
    }

    #[test]
    fn a_loose_inner_sleeve_is_pressed_under_a_tight_outer_one() {
        let body = Surface::new(cylinder(0.04, 21, 48, true));
        let inner = cylinder(0.06, 21, 48, false);
        let outer = Surface::new(cylinder(0.05, 11, 32, false));
        let s = springs(&inner);
        let opt = YieldOptions::default();
        let (x, rep) = layer_yield(&inner.positions, &s, &outer, &body, &opt).unwrap();
        assert_eq!(rep.above_after, 0, "{rep:?}");
        assert_eq!(rep.pressed, inner.positions.len());
        for p in &x {
            let r = (p.x * p.x + p.z * p.z).sqrt();
            // Analytic: under the outer cylinder by the gap (its chords sit inside the
            // true circle by at most r (1 − cos(π/32)) ≈ 0.24 mm), outside the body.
            assert!(r <= 0.05 - opt.layer_clearance + 1e-6, "r = {r}");
            assert!(r >= 0.04 + opt.body_clearance - 1e-6, "r = {r}");
        }
        // Shortened around (by up to a fifth), never stretched beyond the threshold.
        for (e, &l0) in s.edges.iter().zip(&s.rest) {
            let l = (x[e[1] as usize] - x[e[0] as usize]).length();
            assert!(l <= l0 * (1.0 + opt.threshold) + 1e-4, "{l} vs {l0}");
            assert!(l >= l0 * (1.0 - opt.compression) - 1e-4, "{l} vs {l0}");
        }
    }

    #[test]
    fn an_inner_layer_already_under_the_outer_one_does_not_move() {
        let body = Surface::new(cylinder(0.04, 21, 48, true));
        let inner = cylinder(0.045, 21, 48, false);
        let outer = Surface::new(cylinder(0.055, 11, 32, false));
        let (x, rep) = layer_yield(
            &inner.positions,
            &springs(&inner),
            &outer,
            &body,
            &YieldOptions::default(),
        )
        .unwrap();
        assert_eq!(rep.pressed, 0);
        assert_eq!(x, inner.positions);
    }

    #[test]
    fn where_the_body_leaves_no_room_the_inner_stays_outside_it() {
        let body = Surface::new(cylinder(0.04, 21, 48, true));
        let inner = cylinder(0.06, 21, 48, false);
        // The outer layer dips into the body: the inner cannot go under it.
        let outer = Surface::new(cylinder(0.039, 11, 32, false));
        let opt = YieldOptions::default();
        let (x, rep) =
            layer_yield(&inner.positions, &springs(&inner), &outer, &body, &opt).unwrap();
        assert!(rep.above_after > 0);
        for p in &x {
            let d = body.signed_closest(*p, None).distance;
            assert!(d >= opt.body_clearance - 1e-9, "d = {d}");
        }
    }

    #[test]
    fn bad_yield_options_are_refused() {
        let body = Surface::new(cylinder(0.04, 5, 8, true));
        let inner = cylinder(0.06, 5, 8, false);
        let outer = Surface::new(cylinder(0.05, 5, 8, false));
        let s = springs(&inner);
        for opt in [
            YieldOptions {
                compression: 1.0,
                ..Default::default()
            },
            YieldOptions {
                layer_clearance: f64::NAN,
                ..Default::default()
            },
            YieldOptions {
                threshold: -0.1,
                ..Default::default()
            },
        ] {
            assert!(layer_yield(&inner.positions, &s, &outer, &body, &opt).is_err());
        }
    }
}
