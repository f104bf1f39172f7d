//! Many poses of one garment at once: independent cold dresses spread over the cores, one
//! pose per task.
//!
//! A cold dress does not depend on the poses dressed before it (the closest-triangle hints
//! restart from the distance map, the cached models are functions of the binding alone),
//! so every result is bit-identical to a [`Binding::dress`] of that pose on its own. One
//! pose per core scales where one dress does not: a 2,000-vertex garment has too little
//! work per stage to keep several cores busy (see `bench/BATCH.md`).

use crate::bind::Binding;
use crate::dress::{DressOptions, DressOutput};
use crate::error::{Error, Result};
use glam::DVec3;
use rayon::prelude::*;

impl Binding {
    /// Dress every pose of `poses` (each `(nb, 3)` body positions, metres, in the rest
    /// body's vertex order) cold, in parallel over the poses on the current rayon pool.
    ///
    /// Returns, in the order of `poses`, each pose's output and its conformed garment
    /// `(n, 3)` (as [`Binding::dress_warm`]). Fails with the first failing pose's error,
    /// its message prefixed by `pose <index>`; every pose is checked before any is dressed.
    pub fn dress_batch(
        &self,
        poses: &[&[DVec3]],
        opt: &DressOptions,
    ) -> Result<Vec<(DressOutput, Vec<DVec3>)>> {
        crate::dress::check_options(opt)?;
        let nb = self.body.mesh.positions.len();
        for (k, p) in poses.iter().enumerate() {
            if p.len() != nb {
                return Err(Error::Mismatch(format!(
                    "pose {k}: posed body has {} vertices but the rest body has {nb}",
                    p.len()
                )));
            }
            crate::mesh::validate_positions(p, "posed body").map_err(|e| e.in_pose(k))?;
        }
        let outs: Vec<Result<(DressOutput, Vec<DVec3>)>> = poses
            .par_iter()
            .map_init(
                || self.state(),
                |state, posed| self.dress_warm(posed, opt, state, None),
            )
            .collect();
        outs.into_iter()
            .enumerate()
            .map(|(k, r)| r.map_err(|e| e.in_pose(k)))
            .collect()
    }
}
