//! Conform: place each garment vertex from its distance-map entry on the posed body.

use crate::bind::Anchor;
use crate::rotation::rotate_between;
use crate::surface::Surface;
use glam::DVec3;
use rayon::prelude::*;

/// How the rest offset is turned into the pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationRule {
    /// The full local frame (normal + triangle tangent): follows twist about the normal
    /// and makes a rigid motion of the body move the garment rigidly (default).
    Frame,
    /// The paper's minimal rotation taking the rest normal to the posed normal.
    Normal,
}

/// Posed position of one anchor on `body` (already moved to the pose).
#[inline]
pub fn conform_point(body: &Surface, a: &Anchor, rule: RotationRule) -> DVec3 {
    let q = body.point_at(a.tri, a.bary);
    let n = body.smooth_normal(a.tri, a.bary);
    match rule {
        RotationRule::Frame => {
            let t = body.tangent(a.tri, n);
            let b = n.cross(t);
            q + t * a.local.x + b * a.local.y + n * a.local.z
        }
        RotationRule::Normal => q + rotate_between(a.normal, n, a.offset),
    }
}

/// Conform every garment vertex `(n, 3)`.
pub fn conform(body: &Surface, anchors: &[Anchor], rule: RotationRule) -> Vec<DVec3> {
    anchors
        .par_iter()
        .map(|a| conform_point(body, a, rule))
        .collect()
}

/// Where a vertex pinched in a body self-contact goes: its conformed position, lifted
/// along the bound point's normal to at least `clearance` above the part it is bound to.
#[inline]
pub fn pin_point(body: &Surface, a: &Anchor, rule: RotationRule, clearance: f64) -> DVec3 {
    let q = body.point_at(a.tri, a.bary);
    let n = body.smooth_normal(a.tri, a.bary);
    let x = conform_point(body, a, rule);
    let h = (x - q).dot(n);
    if h < clearance {
        x + n * (clearance - h)
    } else {
        x
    }
}
