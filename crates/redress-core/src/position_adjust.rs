//! Provot (1995) position adjustment: every garment edge is a spring that may not leave
//! `[1 − threshold, 1 + threshold]` times its rest length.
//!
//! The paper's 2–3 Jacobi-style passes leave real garments far outside the band, so this
//! runs Gauss–Seidel passes (each correction sees the previous ones) with over-relaxation,
//! until no spring is beyond the band by more than `tolerance` or `max_passes` is reached.
//! Pinned vertices (weight 0) do not move; their neighbours take the whole correction.

use crate::surface::SignedHit;
use glam::DVec3;

/// Passes within which the worst violation must reach a new low (by [`STALL_RATIO`]).
const STALL_WINDOW: usize = 10;
/// See [`STALL_WINDOW`].
const STALL_RATIO: f64 = 0.995;

/// Springs: vertex pairs with rest lengths.
#[derive(Debug, Clone)]
pub struct Springs {
    /// End points `(e, 2)`.
    pub edges: Vec<[u32; 2]>,
    /// Rest lengths `(e,)`, metres.
    pub rest: Vec<f64>,
}

/// Options of [`position_adjust`].
#[derive(Debug, Clone, Copy)]
pub struct AdjustOptions {
    /// Allowed relative stretch (0.01 = 1%).
    pub threshold: f64,
    /// Allowed relative compression. Cloth buckles rather than compresses: holding
    /// compression as tightly as stretch forces mesh-scale crumples (cusps) and pushes
    /// the excess length into stretch elsewhere (see the dress defaults).
    pub compression: f64,
    /// Most passes over all springs.
    pub max_passes: usize,
    /// Over-relaxation factor in `[1, 2)`: a correction overshoots into the band.
    pub omega: f64,
    /// Relative strain beyond the band still accepted as converged.
    pub tolerance: f64,
    /// Stop when the worst violation makes no new low for a while (dressing, where the
    /// constraints often conflict); off, the passes run until converged or `max_passes`.
    pub stop_on_stall: bool,
}

impl Default for AdjustOptions {
    fn default() -> Self {
        Self {
            threshold: 0.01,
            compression: 0.01,
            max_passes: 200,
            omega: 1.5,
            tolerance: 1e-4,
            stop_on_stall: false,
        }
    }
}

/// What a run of [`position_adjust`] did.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdjustReport {
    /// Passes made.
    pub passes: usize,
    /// Largest relative strain beyond the band after the last pass (0 = all within).
    pub residual: f64,
    /// Springs still beyond the band by more than the tolerance.
    pub violations: usize,
}

/// A half-space a vertex must stay in: `(x − point) · normal ≥ offset`. Collision planes
/// from the body's closest points let adjustment slide the garment along the body instead
/// of pulling it through, so adjustment and recovery stop fighting.
#[derive(Debug, Clone, Copy)]
pub struct Plane {
    /// A point on the body, metres.
    pub point: DVec3,
    /// Outward unit normal there.
    pub normal: DVec3,
    /// Distance to keep, metres.
    pub offset: f64,
}

/// How far from the body (metres) a vertex gets a collision half-space.
pub const COLLISION_REACH: f64 = 0.03;

/// Half-spaces `(n,)` from the closest points `hits` (body, or the layer that decides) for
/// every free vertex within [`COLLISION_REACH`] of them.
pub fn collision_planes(hits: &[SignedHit], pinned: &[bool], clearance: f64) -> Vec<Option<Plane>> {
    hits.iter()
        .zip(pinned)
        .map(|(h, &p)| {
            if p {
                return None;
            }
            plane_within_reach(h.distance, h.hit.point, h.normal, clearance)
        })
        .collect()
}

/// The half-space `(y − point) · normal ≥ clearance`, for a point `distance` from the body
/// that is within [`COLLISION_REACH`] of it.
pub fn plane_within_reach(
    distance: f64,
    point: DVec3,
    normal: DVec3,
    clearance: f64,
) -> Option<Plane> {
    (distance < COLLISION_REACH).then_some(Plane {
        point,
        normal,
        offset: clearance,
    })
}

/// The half-space halfway between those of an edge's two ends `a` and `b` (mean normal
/// through the middle of their closest points, within reach of the nearer end), kept
/// `clearance` out: an edge middle's half-space without a search of its own.
pub fn halfway_plane(a: &SignedHit, b: &SignedHit, clearance: f64) -> Option<Plane> {
    let normal = (a.normal + b.normal).try_normalize()?;
    let point = 0.5 * (a.hit.point + b.hit.point);
    plane_within_reach(a.distance.min(b.distance), point, normal, clearance)
}

/// Adjust `x` `(n, 3)` in place. `weight` `(n,)` is each vertex's share of a correction
/// (inverse mass; 0 = pinned).
pub fn position_adjust(
    x: &mut [DVec3],
    springs: &Springs,
    weight: &[f64],
    opt: &AdjustOptions,
) -> AdjustReport {
    position_adjust_in(x, springs, weight, opt, &[])
}

/// [`position_adjust`] with per-vertex half-space constraints `planes` `(n,)` (or empty),
/// enforced after every pass.
pub fn position_adjust_in(
    x: &mut [DVec3],
    springs: &Springs,
    weight: &[f64],
    opt: &AdjustOptions,
    planes: &[Option<Plane>],
) -> AdjustReport {
    let order = sweep_order(&springs.edges, weight.len());
    position_adjust_in_order(x, springs, &order, weight, opt, planes)
}

/// [`position_adjust_in`] with the springs' [`sweep_order`] `order` `(e,)` worked out by the
/// caller once for all its calls (the order depends on the edges alone; working it out took
/// 234 µs of the 296 µs a call spends before its first pass, on 10.4k springs).
pub fn position_adjust_in_order(
    x: &mut [DVec3],
    springs: &Springs,
    order: &[u32],
    weight: &[f64],
    opt: &AdjustOptions,
    planes: &[Option<Plane>],
) -> AdjustReport {
    if order.len() != springs.edges.len() {
        // Not these springs' order: work it out rather than index past them.
        return position_adjust_in(x, springs, weight, opt, planes);
    }
    let mut report = AdjustReport::default();
    // Stop early once the worst violation stalls: where the constraints conflict (a
    // garment that must stretch over an LBS artefact) more passes only cost time.
    let mut history: Vec<f64> = Vec::with_capacity(opt.max_passes.min(1024));
    let (lo, hi) = ((1.0 - opt.compression).max(0.0), 1.0 + opt.threshold);
    let prepared = prepared_springs(springs, order, weight, lo, hi);
    let overshoot = (opt.omega - 1.0).clamp(0.0, 0.99);
    for pass in 0..opt.max_passes {
        let mut worst = 0.0f64;
        let mut violations = 0;
        for s in &prepared {
            let (i, j) = (s.ends[0] as usize, s.ends[1] as usize);
            let d = x[j] - x[i];
            let l2 = d.length_squared();
            if l2 <= s.max2 && l2 >= s.min2 {
                continue;
            }
            let l = l2.sqrt();
            let long = l2 > s.max2;
            let target = if long { s.longest } else { s.shortest };
            let excess = (l - target).abs() * s.inv_rest;
            worst = worst.max(excess);
            if excess > opt.tolerance {
                violations += 1;
            }
            if !s.movable || l <= 0.0 {
                continue;
            }
            // Overshoot into the band, never past its middle.
            let goal = target + (target - l) * overshoot;
            let goal = if long {
                goal.max(s.rest)
            } else {
                goal.min(s.rest)
            };
            let corr = d * ((l - goal) / l);
            x[i] += corr * s.share[0];
            x[j] -= corr * s.share[1];
        }
        for (xi, p) in x.iter_mut().zip(planes) {
            if let Some(p) = p {
                let h = (*xi - p.point).dot(p.normal);
                if h < p.offset {
                    *xi += p.normal * (p.offset - h);
                }
            }
        }
        report = AdjustReport {
            passes: pass + 1,
            residual: worst,
            violations,
        };
        if violations == 0 {
            break;
        }
        history.push(worst);
        if opt.stop_on_stall && pass >= 2 * STALL_WINDOW {
            let (before, recent) = history.split_at(history.len() - STALL_WINDOW);
            let best = |h: &[f64]| h.iter().copied().fold(f64::INFINITY, f64::min);
            if best(recent) > STALL_RATIO * best(before) {
                break;
            }
        }
    }
    report.residual = residual(x, springs, opt.threshold, opt.compression);
    report
}

/// A spring as a pass reads it: in [`sweep_order`], with its band and the shares of a
/// correction its two ends take worked out once per call rather than once per pass.
struct Prepared {
    ends: [u32; 2],
    /// Squared band limits, m².
    min2: f64,
    max2: f64,
    /// Band limits and rest length, metres, and the rest length's inverse.
    shortest: f64,
    longest: f64,
    rest: f64,
    inv_rest: f64,
    /// Each end's share of a correction (its weight over the two weights' sum).
    share: [f64; 2],
    /// Whether either end may move.
    movable: bool,
}

fn prepared_springs(
    springs: &Springs,
    order: &[u32],
    weight: &[f64],
    lo: f64,
    hi: f64,
) -> Vec<Prepared> {
    order
        .iter()
        .map(|&k| {
            let (e, l0) = (springs.edges[k as usize], springs.rest[k as usize]);
            let (wi, wj) = (weight[e[0] as usize], weight[e[1] as usize]);
            let wsum = wi + wj;
            let movable = wsum > 0.0;
            Prepared {
                ends: e,
                min2: lo * lo * l0 * l0,
                max2: hi * hi * l0 * l0,
                shortest: lo * l0,
                longest: hi * l0,
                rest: l0,
                inv_rest: 1.0 / l0,
                share: if movable {
                    [wi / wsum, wj / wsum]
                } else {
                    [0.0; 2]
                },
                movable,
            }
        })
        .collect()
}

/// Springs per block of [`sweep_order`]: a block's end points stay in the L1 cache, and it
/// holds a few independent groups.
const SWEEP_CHUNK: usize = 64;

/// The order `(e,)` in which a pass visits the springs `edges` `(e, 2)` of `n` vertices:
/// block by block of 64 springs in their own order, and within a block grouped
/// by a greedy edge colouring, so that no two springs of a group share an end point.
///
/// Sorted edges put the springs of a vertex next to each other, and each correction then
/// waits on the store of the one before (a chain of square roots and divisions); grouped,
/// the processor overlaps them. Blocks keep the memory access local: colouring the whole
/// list at once cut the time of position adjustment by 20% on female_sportsuit01 but not
/// at all on the larger male_casualsuit03. Measured in one process, the variants
/// interleaved (median of 60 runs of 60 passes from the conformed fight01 / run01 pose,
/// ms per pass, two runs of the program): female_sportsuit01 (5,236 springs) sorted
/// 0.085 / 0.097, in this order 0.062 / 0.084, with the springs prepared once per call
/// as well 0.056 / 0.075; male_casualsuit03 (7,301) 0.099 / 0.102, 0.075 / 0.077, 0.069 /
/// 0.070. The quality figures of the 20 shared cases moved as from any reordering, a little for the
/// better (`bench/figures.py`: stretch p99 mean 0.1574 → 0.1568, stretch max median 0.42
/// → 0.35, crossing edges 2 → 0, cusp mean 0.81% → 0.83%; with the clearance 1e-5 m
/// larger, 0.1571 → 0.1560, 0.38 → 0.34, 2 → 0, 0.81% → 0.81%); a stretched strip
/// converges in 220 passes instead of 216.
pub fn sweep_order(edges: &[[u32; 2]], n: usize) -> Vec<u32> {
    // Colours taken, per vertex, within the current block (a vertex has far fewer than 64
    // springs; past 63 colours the rest share the last one, which is only slower).
    let mut used = vec![0u64; n];
    let mut order = Vec::with_capacity(edges.len());
    for (b, block) in edges.chunks(SWEEP_CHUNK).enumerate() {
        let mut coloured: Vec<(u32, u32)> = block
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let (i, j) = (e[0] as usize, e[1] as usize);
                let taken = used.get(i).copied().unwrap_or(0) | used.get(j).copied().unwrap_or(0);
                let c = (!taken).trailing_zeros().min(63);
                for v in [i, j] {
                    if let Some(u) = used.get_mut(v) {
                        *u |= 1 << c;
                    }
                }
                (c, (b * SWEEP_CHUNK + k) as u32)
            })
            .collect();
        for e in block {
            for &v in e {
                if let Some(u) = used.get_mut(v as usize) {
                    *u = 0;
                }
            }
        }
        coloured.sort_unstable();
        order.extend(coloured.into_iter().map(|(_, k)| k));
    }
    order
}

/// Largest relative strain beyond `[1 − threshold, 1 + threshold]` over all springs.
pub fn residual(x: &[DVec3], springs: &Springs, threshold: f64, compression: f64) -> f64 {
    springs
        .edges
        .iter()
        .zip(&springs.rest)
        .map(|(e, &l0)| {
            let l = (x[e[1] as usize] - x[e[0] as usize]).length();
            let s = l / l0 - 1.0;
            if s > 0.0 {
                (s - threshold).max(0.0)
            } else {
                (-s - compression).max(0.0)
            }
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A strip of `n` quads (two rows of vertices), rest edge length 1, its vertices
    /// spread `stretch` times along x.
    pub(crate) fn strip(n: usize, stretch: f64) -> (Vec<DVec3>, Springs) {
        let mut x = Vec::new();
        for i in 0..=n {
            x.push(DVec3::new(i as f64 * stretch, 0.0, 0.0));
            x.push(DVec3::new(i as f64 * stretch, 1.0, 0.0));
        }
        let mut edges = Vec::new();
        let mut rest = Vec::new();
        for i in 0..n as u32 {
            let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
            edges.extend([[a, c], [b, d], [a, b], [a, d]]);
            rest.extend([1.0, 1.0, 1.0, 2f64.sqrt()]);
        }
        edges.push([2 * n as u32, 2 * n as u32 + 1]);
        rest.push(1.0);
        (x, Springs { edges, rest })
    }

    #[test]
    fn stretched_strip_ends_within_threshold() {
        let (mut x, springs) = strip(20, 1.3);
        let w = vec![1.0; x.len()];
        // Uniform contraction travels through the strip one Gauss–Seidel pass at a time:
        // about 220 passes until no spring is beyond the band.
        let opt = AdjustOptions {
            max_passes: 1000,
            ..Default::default()
        };
        let r = position_adjust(&mut x, &springs, &w, &opt);
        assert!(r.violations == 0 && r.passes < 1000, "{r:?}");
        assert!(r.residual <= 1e-4, "{r:?}");
        for (e, &l0) in springs.edges.iter().zip(&springs.rest) {
            let l = (x[e[1] as usize] - x[e[0] as usize]).length();
            assert!(
                (l / l0 - 1.0).abs() <= 0.01 + 1e-4,
                "strain {}",
                l / l0 - 1.0
            );
        }
    }

    #[test]
    fn sweep_order_is_a_permutation_of_independent_groups() {
        let (x, springs) = strip(200, 1.0);
        let order = sweep_order(&springs.edges, x.len());
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..springs.edges.len() as u32).collect::<Vec<_>>());
        for (b, block) in order.chunks(SWEEP_CHUNK).enumerate() {
            assert!(block.iter().all(|&k| k as usize / SWEEP_CHUNK == b));
        }
        // Neighbours in the order share an end point only where a colour group ends: far
        // less often than in the sorted order.
        let shared = |o: &[u32]| {
            o.windows(2)
                .filter(|w| {
                    let (a, b) = (springs.edges[w[0] as usize], springs.edges[w[1] as usize]);
                    a.iter().any(|v| b.contains(v))
                })
                .count()
        };
        let sorted: Vec<u32> = (0..springs.edges.len() as u32).collect();
        assert!(
            shared(&order) * 4 < shared(&sorted),
            "{} vs {}",
            shared(&order),
            shared(&sorted)
        );
    }

    #[test]
    fn pinned_vertices_do_not_move() {
        let (mut x, springs) = strip(5, 1.2);
        let mut w = vec![1.0; x.len()];
        w[0] = 0.0;
        let x0 = x[0];
        position_adjust(&mut x, &springs, &w, &AdjustOptions::default());
        assert_eq!(x[0], x0);
    }
}
