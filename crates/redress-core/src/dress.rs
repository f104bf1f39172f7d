//! Dress: conform the bound garment to a posed body, then alternate position adjustment
//! and penetration recovery until both hold, then (optionally) drape.

use crate::bind::Binding;
use crate::collider::{Colliders, HitCache};
use crate::conform::{conform, pin_point, RotationRule};
use crate::crossing_repair::repair_crossing_edges;
use crate::cusp_smooth::CuspModel;
use crate::drape::{drape_in, DrapeModel, DrapeOptions, DrapeReport};
use crate::dress_proxy::ProxyState;
use crate::error::{Error, Result};
use crate::position_adjust::{
    collision_planes, halfway_plane, plane_within_reach, position_adjust_in_order, AdjustOptions,
    Plane,
};
use crate::recover::{
    recover_edge_list, recover_edges, recover_layer_edge_list, recover_layer_edges,
    recover_vertices_from, recover_wrong_side,
};
use crate::strain_relax::{
    Acceleration, Inertia, RelaxModel, RelaxReport, ANDERSON_DEPTH, CHEBYSHEV_RHO,
};
use crate::stretch::{percentile, stretch};
use crate::surface::{SignedHit, Surface};
use crate::untangle::{anchor_normals, untangle};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// Options of [`Binding::dress`].
#[derive(Debug, Clone)]
pub struct DressOptions {
    /// How rest offsets are turned into the pose.
    pub rotation: RotationRule,
    /// Distance kept outside the body, metres.
    pub clearance: f64,
    /// Stretch threshold of position adjustment (0.01 = 1%).
    pub threshold: f64,
    /// Compression allowed by position adjustment and strain control (0.3 = 30%): cloth
    /// buckles below the mesh's resolution instead of compressing; a tight bound here
    /// crumples the mesh and moves the excess length into stretch (measured in the note).
    pub compression: f64,
    /// Most Laplacian steps that turn overturned garment triangles back (0 = off).
    pub untangle_iterations: usize,
    /// Most position-adjustment passes per round.
    pub adjust_passes: usize,
    /// Over-relaxation of position adjustment.
    pub omega: f64,
    /// Most adjustment/recovery rounds.
    pub rounds: usize,
    /// Also keep edges (not only vertices) out of the body.
    pub edge_recovery: bool,
    /// The drape (0 steps = off).
    pub drape: DrapeOptions,
    /// Iterations of the global strain relaxation after the rounds and the drape
    /// ([`crate::strain_relax`]; 0 = off, then one more adjustment round instead).
    pub relax_iterations: usize,
    /// With a warm start only: how strongly the relaxation pulls each vertex toward where
    /// the warm start put it, in [0, 1] (see [`crate::strain_relax::Inertia`]; 0 = off).
    pub inertia: f64,
    /// Stretch cap, single garments: after the closing recovery, edges longer than
    /// `1 + stretch_cap` times their working rest length are shortened (compression left
    /// free) within the collision half-spaces, keeping vertices and edges out of the body
    /// (see [`cap_stretch`]; 0 = off). The relaxation's least-squares spread leaves a few
    /// edges far longer than the rest (its fixed point trades the tail's bulk for them).
    /// Measured on the 20 shared cases (`bench/figures.py`): stretch max median 0.74 →
    /// 0.43, edges beyond 25% outside self-contact 501 → 339 in all, stretch p99 mean
    /// 0.159 → 0.157 (median 0.153 → 0.158), crossing edges and cusps unchanged, +0.6 ms
    /// on female_sportsuit01; caps of 0.15 / 0.25 gave the same max median (what is
    /// left sits in self-contact or where the body's own surface stretched).
    pub stretch_cap: f64,
    /// Most passes of the stretch cap.
    pub cap_passes: usize,
    /// Single garments: steps of cusp smoothing after the relaxation, before the closing
    /// recovery ([`crate::cusp_smooth`]; 0 = off).
    pub cusp_steps: usize,
    /// Last, the edges still crossing the body or a layer beneath get local lifts kept only
    /// where they leave fewer crossings ([`crate::crossing_repair`]; with `edge_recovery`;
    /// through a proxy, the proxy's edges).
    /// Measured on held-out mixed poses (`bench/heldout.py`, seeds 7 and 13): edges
    /// crossing the body outside self-contact 20 → 13 and 5 → 2 in all; on the shared
    /// layered pairs × 5 poses, outer edges through the inner layer mean 0.056% → 0.027%,
    /// worst 0.109% → 0.062%; about 2.5–3 ms (4–5%) more on female_sportsuit01, one core.
    pub crossing_repair: bool,
    /// Garments dressed through a proxy ([`crate::dress_proxy`]): strain-relaxation
    /// iterations of the garment itself once wrapped, before its recovery (0 = off; `None`
    /// = [`WRAP_RELAX_AUTO`] for a garment of at most [`WRAP_RELAX_UP_TO`] vertices, 0 for
    /// a larger one).
    pub wrap_relax_iterations: Option<usize>,
}

/// Iterations of the wrapped garment's own relaxation a proxied garment of at most
/// [`WRAP_RELAX_UP_TO`] vertices gets by default. Measured with the moving-least-squares
/// wrap on the shared garments subdivided past the proxy threshold × 5 poses
/// (`bench/proxy_figures.py`), 3 iterations at every size: stretch p99 mean 0.204 → 0.169,
/// worst stretch 18 → 12, edges crossing the body 2 → 0; at 34–39k vertices 0.140–0.333 →
/// 0.086–0.287 for about 117–160 ms a dress instead of 90–120 (2 cores); at 110k it would
/// add about 80–120 ms (`bench/FLOOR.md`). With this default (none above 50k): 0.183.
pub const WRAP_RELAX_AUTO: usize = 3;

/// Largest proxied garment (vertices) that gets [`WRAP_RELAX_AUTO`] iterations by default:
/// above it the relaxation, whose cost grows with the garment, would take a 100k-vertex
/// dress from about 110 ms past the speed target of 150.
pub const WRAP_RELAX_UP_TO: usize = 50_000;

/// Share of the clearance that a garment edge's middle is pushed out to, and that the
/// relaxation keeps edge middles at. Keeping a coarse garment's long edges a full
/// clearance out over a convex limb lifts their ends by the chord's sagitta plus the
/// clearance and stretches the short edges around them; vertices keep the full clearance.
/// Measured on the 20 shared cases (and again with the clearance 1e-5 m larger), with the
/// relaxation's half-space weights then at 5 / 5 (see
/// [`crate::strain_relax::VERTEX_WEIGHT`]): stretch p99 mean 0.186 / 0.186 at 1,
/// 0.175 / 0.175 at 0.5, 0.171 / 0.171 at 0.25; edges crossing the body outside
/// self-contact, in all, 5 / 6, 5 / 4 and 11 / 11.
pub const EDGE_CLEARANCE_SHARE: f64 = 0.5;

impl DressOptions {
    /// The clearance of edge middles, metres ([`EDGE_CLEARANCE_SHARE`] of `clearance`).
    pub fn edge_clearance(&self) -> f64 {
        self.clearance * EDGE_CLEARANCE_SHARE
    }
}

impl Default for DressOptions {
    fn default() -> Self {
        Self {
            rotation: RotationRule::Frame,
            clearance: 0.002,
            threshold: 0.01,
            compression: 0.3,
            untangle_iterations: 10,
            adjust_passes: 60,
            omega: 1.5,
            rounds: 3,
            edge_recovery: true,
            drape: DrapeOptions::default(),
            relax_iterations: 25,
            inertia: 0.0,
            stretch_cap: 0.2,
            cap_passes: 50,
            cusp_steps: 6,
            crossing_repair: true,
            wrap_relax_iterations: None,
        }
    }
}

/// Quality figures of one dressed pose.
#[derive(Debug, Clone, Default)]
pub struct DressReport {
    /// Vertices inside the posed body (pseudo-normal sign), pinched ones excluded.
    pub inside: usize,
    /// Vertices pinched between overlapping body parts.
    pub pinched: usize,
    /// Over layers, the vertices inside the posed body alone (pseudo-normal sign), pinched
    /// ones excluded (`inside` then also counts vertices behind a layer); else `inside`.
    pub inside_body: usize,
    /// Over layers, the garment edges that cross a layer beneath (0 without layers).
    pub crossing_layer_edges: usize,
    /// 99th percentile of edge stretch `max(l / l0 − 1, 0)`.
    pub stretch_p99: f64,
    /// Largest edge stretch.
    pub stretch_max: f64,
    /// Largest strain beyond the threshold band after position adjustment.
    pub adjust_residual: f64,
    /// Position-adjustment passes, all rounds together.
    pub adjust_passes: usize,
    /// Adjustment/recovery rounds made.
    pub rounds: usize,
    /// Vertex moves made by recovery, all rounds together.
    pub recovered_vertices: usize,
    /// Edge pushes made by recovery, all rounds together.
    pub recovered_edges: usize,
    /// Smallest signed distance of a non-pinched vertex to the body, metres.
    pub min_distance: f64,
    /// The drape's own figures.
    pub drape: DrapeReport,
    /// The strain relaxation's own figures.
    pub relax: RelaxReport,
    /// Vertex moves made by cusp smoothing, all steps together.
    pub cusp_moves: usize,
    /// Vertices moved by the crossing repair ([`DressOptions::crossing_repair`]).
    pub repair_moves: usize,
}

/// A dressed pose.
#[derive(Debug, Clone)]
pub struct DressOutput {
    /// Garment vertices `(n, 3)`, metres, in the garment's order.
    pub vertices: Vec<DVec3>,
    /// Garment vertex velocities after the drape `(n, 3)`, m/s (zeros without drape).
    pub velocities: Vec<DVec3>,
    /// Pinched vertices `(n,)`.
    pub pinched: Vec<bool>,
    /// Milliseconds per stage: refit (body to the pose), conform, position_adjust (the
    /// stretch cap included), recovery (the crossing repair included), drape, relax (cusp
    /// smoothing included), total.
    pub timings_ms: Vec<(&'static str, f64)>,
    /// Quality figures.
    pub report: DressReport,
}

/// Reusable per-pose scratch: the posed body surface and closest-triangle hints.
/// Build once per binding ([`Binding::state`]) and pass to every [`Binding::dress`].
#[derive(Debug, Clone)]
pub struct DressState {
    /// The body in the current pose.
    pub body: Surface,
    /// The layers under the garment in the current pose (empty for a single garment).
    pub layers: Vec<Surface>,
    /// Body and layers stacked, in the current pose (with layers only).
    pub stacked: Option<Surface>,
    /// Per garment vertex and surface `(n, S)`, the triangle last found closest.
    pub hints: Vec<u32>,
    /// The drape model (springs, masses), built on first use.
    pub drape: Option<DrapeModel>,
    /// The strain-relaxation system, built on first use.
    pub relax: Option<RelaxModel>,
    /// The cusp-smoothing model, built on first use.
    pub cusp: Option<CuspModel>,
    /// With a proxy ([`crate::wrap`]), the proxy's scratch.
    pub proxy: Option<Box<ProxyState>>,
}

impl Binding {
    /// The strain-relaxation system of this garment with the given acceleration.
    pub fn relax_model(&self, acceleration: Acceleration) -> Result<RelaxModel> {
        Ok(
            RelaxModel::new(self.len(), &self.working, &self.bound)?
                .with_acceleration(acceleration),
        )
    }
}

/// A warm start for sequences: the previous frame's result.
#[derive(Debug, Clone, Copy)]
pub struct WarmStart<'a> {
    /// Previous frame's dressed vertices `(n, 3)`.
    pub vertices: &'a [DVec3],
    /// Previous frame's conformed vertices `(n, 3)` (before any correction).
    pub conformed: &'a [DVec3],
    /// Previous frame's velocities `(n, 3)`.
    pub velocities: &'a [DVec3],
}

impl Binding {
    /// Fresh scratch for dressing this binding.
    pub fn state(&self) -> DressState {
        DressState {
            body: self.body.clone(),
            layers: self.layers.clone(),
            stacked: self.stacked.clone(),
            hints: self.first_hints(),
            drape: None,
            relax: None,
            cusp: None,
            proxy: self.proxy.as_ref().map(|p| Box::new(ProxyState::new(p))),
        }
    }

    /// Closest-triangle hints `(n, S)` a cold dress starts from: each vertex's bound body
    /// triangle (0 on the layers). A hint only sets a search's first bound, but where two
    /// triangles are equally close (a shared edge, rounded differently) it picks the one
    /// found, so a cold dress that kept the last pose's hints depended on the poses dressed
    /// before it (found on male_casualsuit03 × standing02: one crossing edge on a fresh
    /// binding, none after three other poses).
    pub(crate) fn first_hints(&self) -> Vec<u32> {
        let s = 1 + self.layers.len();
        let nb = self.body.mesh.faces.len() as u32;
        self.anchors
            .iter()
            .flat_map(|a| (0..s).map(move |k| if k == 0 && a.tri < nb { a.tri } else { 0 }))
            .collect()
    }

    /// Dress the posed body `posed` `(nb, 3)` (same topology as the rest body).
    pub fn dress(
        &self,
        posed: &[DVec3],
        opt: &DressOptions,
        state: &mut DressState,
    ) -> Result<DressOutput> {
        self.dress_warm(posed, opt, state, None).map(|(out, _)| out)
    }

    /// [`Binding::dress`] with an optional warm start; also returns the conformed positions.
    pub fn dress_warm(
        &self,
        posed: &[DVec3],
        opt: &DressOptions,
        state: &mut DressState,
        warm: Option<WarmStart<'_>>,
    ) -> Result<(DressOutput, Vec<DVec3>)> {
        self.dress_layered(posed, &[], opt, state, warm)
    }

    /// [`Binding::dress_warm`] over posed layers: `layers[k]` `(n_k, 3)` is layer `k` (as
    /// bound, inner to outer) dressed on the same pose.
    pub fn dress_layered(
        &self,
        posed: &[DVec3],
        layers: &[&[DVec3]],
        opt: &DressOptions,
        state: &mut DressState,
        warm: Option<WarmStart<'_>>,
    ) -> Result<(DressOutput, Vec<DVec3>)> {
        check_options(opt)?;
        if let (Some(proxy), true) = (&self.proxy, layers.is_empty()) {
            return refuse_diverged(self.dress_through_proxy(proxy, posed, opt, state, warm)?);
        }
        let t_total = Instant::now();
        if layers.len() != self.layers.len() {
            return Err(Error::Mismatch(format!(
                "the garment was bound over {} layers but {} posed layers were given",
                self.layers.len(),
                layers.len()
            )));
        }
        state.body.set_positions(posed, "posed body")?;
        check_collapsed(&state.body, "posed body")?;
        check_scale(&self.body, &state.body, "posed body")?;
        crate::mesh::check_handedness(&self.body.mesh, &state.body.mesh.positions, "posed body")?;
        for (k, (l, p)) in state.layers.iter_mut().zip(layers).enumerate() {
            l.set_positions(p, &format!("posed layer {k}"))?;
        }
        if let Some(st) = state.stacked.as_mut() {
            let mut all = posed.to_vec();
            for p in layers {
                all.extend_from_slice(p);
            }
            st.set_positions(&all, "posed layers")?;
        }
        let t_refit = ms(t_total);
        let body = &state.body;
        let col = Colliders::new(body, &state.layers);
        let anchor = state.stacked.as_ref().unwrap_or(body);
        let n = self.len();
        if warm.is_none() || state.hints.len() != n * col.count() {
            state.hints = self.first_hints();
        }

        let t = Instant::now();
        let conformed = conform(anchor, &self.anchors, opt.rotation);
        let mut x = match warm {
            // Carry the previous frame's correction over the conformed pose.
            Some(w) if w.vertices.len() == n && w.conformed.len() == n => conformed
                .iter()
                .zip(w.vertices.iter().zip(w.conformed))
                .map(|(c, (v, pc))| *c + (*v - *pc))
                .collect(),
            _ => conformed.clone(),
        };
        let t_conform = ms(t);
        // The warm start itself, for the relaxation's inertia.
        let start = if warm.is_some() && opt.inertia > 0.0 {
            x.clone()
        } else {
            Vec::new()
        };

        let mut pinned = vec![false; n];
        // Timed with position adjustment, as the untangling within the rounds is.
        let t = Instant::now();
        let normals = if opt.untangle_iterations > 0 && self.facing.len() == self.faces.len() {
            let normals = anchor_normals(anchor, &self.anchors);
            untangle(
                &mut x,
                &self.faces,
                &self.facing,
                &normals,
                &self.adjacency,
                &pinned,
                opt.untangle_iterations,
            );
            Some(normals)
        } else {
            None
        };
        let pin = |i: usize| {
            let p = pin_point(anchor, &self.anchors[i], opt.rotation, opt.clearance);
            if col.layers.is_empty() {
                p
            } else {
                col.out_of_layers(p, opt.clearance)
            }
        };
        let pa = AdjustOptions {
            threshold: opt.threshold,
            compression: opt.compression,
            max_passes: opt.adjust_passes,
            omega: opt.omega,
            tolerance: 1e-4,
            stop_on_stall: true,
        };
        let mut report = DressReport::default();
        let hints = &mut state.hints;
        let mut t_pa = ms(t);
        let mut t_rec = 0.0;
        let ctx = Rounds {
            binding: self,
            col,
            opt,
            pa: &pa,
            pin: &pin,
            normals: normals.as_deref(),
        };
        let relaxed = opt.relax_iterations > 0;
        // With the relaxation to come, the closing edge pushes wait for it: they are done
        // again after it anyway (measured on the 20 shared cases: 7 instead of 8 left with
        // a crossing edge, 3% less time). Skipping the last vertex recovery too is faster
        // still but left 11 with crossing edges: the drape then starts from inside. Over
        // layers without the relaxation the pushes stay: without them more outer edges
        // cross the inner layer (0.60% → 0.82% on female_casualsuit01 × run01).
        let close_now = !relaxed;
        let mut cache = HitCache::default();
        let mut hits = ctx.run(
            &mut x,
            hints,
            &mut pinned,
            opt.rounds,
            close_now,
            &mut report,
            &mut t_pa,
            &mut t_rec,
            &mut cache,
        );

        let t = Instant::now();
        let mut velocities = match warm {
            Some(w) if w.velocities.len() == n => w.velocities.to_vec(),
            _ => vec![DVec3::ZERO; n],
        };
        if opt.drape.steps > 0 {
            let model = state
                .drape
                .get_or_insert_with(|| DrapeModel::new(&self.bound, &self.faces, &self.working));
            model.external = rest_load_compensation(self, anchor, &model.area, &opt.drape);
            report.drape = drape_in(
                model,
                col,
                &mut x,
                &mut velocities,
                hints,
                &pinned,
                opt.clearance,
                opt.threshold,
                &DrapeOptions {
                    compression: opt.compression,
                    ..opt.drape
                },
            );
        }
        let t_drape = ms(t);

        let t = Instant::now();
        // Over layers the relaxation runs as for a single garment (the caller turns it off
        // for layers worn under another: `redress.layers`). Within its half-spaces, fixed
        // for all its iterations, an outer garment shrinking back to size slips through the
        // folds of the one under it, which the closing layer edge pushes must then take
        // out ([`LAYER_EDGE_SWEEPS`]): with 4 of them 5.4% of outer edges crossed the inner
        // layer on female_casualsuit01 over female_sportsuit01 × fight02, against 0.2%
        // unrelaxed; with 16, and the inner layer pressed under the outer at rest
        // ([`crate::layer_yield`]), 0.16% against 0.11% unrelaxed, for an outer stretch
        // p99 of 0.55 against 0.91 (shared pairs × 5 poses: mean 0.30 against 0.47, edges
        // through the inner 0.072% against 0.080%).
        let finish_rounds = if relaxed {
            if state.relax.is_none() {
                // Over layers the Chebyshev iterations (see `ANDERSON_DEPTH`).
                let acceleration = if col.count() == 1 {
                    Acceleration::Anderson(ANDERSON_DEPTH)
                } else {
                    Acceleration::Chebyshev(CHEBYSHEV_RHO)
                };
                state.relax = Some(self.relax_model(acceleration)?);
            }
            if let Some(model) = state.relax.as_ref() {
                let inertia = Inertia {
                    anchor: &start,
                    share: opt.inertia,
                };
                report.relax =
                    relax_in_planes(self, col, model, &mut x, hints, &pinned, opt, inertia);
            }
            // The relaxed garment keeps its spread: only the edge pushes and the last
            // vertex recovery follow, no adjustment round to pile the stretch up again
            // (with one, the stretch p99 gain of the relaxation was lost: 0.15 → 0.22 on
            // female_sportsuit01 × fight01).
            // Over layers too: one round after it (run01, standing02 and fight02 of the shared
            // pairs, 4 closing sweeps) took the outer layer's stretch p99 mean from 0.31 to
            // 0.44 for 17% fewer edges through the inner one (the core's count); three
            // rounds, 0.44 and 22% fewer.
            0
        } else {
            usize::from(opt.drape.steps > 0)
        };
        // Over layers no cusp smoothing either: like the relaxation, nothing in it keeps the
        // garment in front of the layer beneath (measured with it on outer layers too, shared
        // pairs × 5 poses: outer cusp shares lower, male × fight02 3.26% → 2.79%, but outer
        // edges crossing the inner 0.093% → 0.111% on average, standing02 0.31% → 0.58%).
        let smoothed = opt.cusp_steps > 0 && col.count() == 1;
        if smoothed {
            let model = state
                .cusp
                .get_or_insert_with(|| CuspModel::new(&self.bound, &self.faces, &self.working));
            let h: &[u32] = hints;
            let outside = |v: usize, p: DVec3| {
                col.body.signed_closest(p, Some(h[v])).distance >= opt.clearance
            };
            report.cusp_moves =
                model.smooth(&mut x, &self.working, &pinned, opt.cusp_steps, outside);
        }
        let t_relax = ms(t);
        if opt.drape.steps > 0 || relaxed || smoothed {
            // The drape and the relaxation keep vertices out only approximately; the
            // closing pass keeps vertices and edges out exactly.
            hits = ctx.run(
                &mut x,
                hints,
                &mut pinned,
                finish_rounds,
                true,
                &mut report,
                &mut t_pa,
                &mut t_rec,
                &mut cache,
            );
        }
        // Over layers the cap is off: its undo guards the body only, not the layers beneath.
        if opt.stretch_cap > 0.0 && opt.cap_passes > 0 && col.count() == 1 {
            let t = Instant::now();
            cap_stretch(self, col, &mut x, hints, &pinned, &mut hits, opt);
            t_pa += ms(t);
        }
        if opt.edge_recovery && opt.crossing_repair {
            let t = Instant::now();
            let s = col.count();
            // Every surface's distances: over layers a vertex's deciding hit can be a layer's.
            let d: Vec<f64> = if s > 1 {
                cache
                    .every(&col, &x, hints)
                    .iter()
                    .map(|h| h.distance)
                    .collect()
            } else {
                hits.iter().map(|h| h.distance).collect()
            };
            let moved = repair_crossing_edges(
                col,
                &mut x,
                &self.working,
                &d,
                &pinned,
                opt.clearance,
                opt.edge_clearance(),
            );
            if s == 1 {
                searched_again_at(col, &x, hints, &mut hits, &moved);
            }
            report.repair_moves = moved.len();
            t_rec += ms(t);
        }
        let s = col.count();
        let layered = if s > 1 {
            // Over layers the report's hits decide with no clearance; every surface's rows
            // of the last run, searched again where a vertex moved since.
            let all = cache.every(&col, &x, hints);
            hits = all.par_chunks(s).map(|hs| col.pick(hs, 0.0)).collect();
            Some(layer_figures(col, &x, all, &self.springs.edges, &pinned))
        } else {
            None
        };
        closing_figures(&mut report, &hits, &pinned, &x, &self.springs);
        if let Some((inside, crossing)) = layered {
            report.inside_body = inside;
            report.crossing_layer_edges = crossing;
        }
        let timings_ms = vec![
            ("refit", t_refit),
            ("conform", t_conform),
            ("position_adjust", t_pa),
            ("recovery", t_rec),
            ("drape", t_drape),
            ("relax", t_relax),
            ("total", ms(t_total)),
        ];
        refuse_diverged((
            DressOutput {
                vertices: x,
                velocities,
                pinched: pinned,
                timings_ms,
                report,
            },
            conformed,
        ))
    }
}

/// `out` as it is, or an error when a vertex of its garment is not finite or beyond ±1e6 m:
/// options far outside what the solvers hold (a drape step of 1e300 s, say) overflow, and
/// such a result must never reach the caller.
fn refuse_diverged(out: (DressOutput, Vec<DVec3>)) -> Result<(DressOutput, Vec<DVec3>)> {
    let wild = |p: &DVec3| !p.is_finite() || p.abs().max_element() > 1e6;
    match out.0.vertices.iter().position(wild) {
        Some(i) => Err(Error::InvalidOption(format!(
            "the dress diverged: garment vertex {i} became non-finite or left ±1e6 m (drape \
             options such as dt, the stiffnesses, density or gravity are beyond what the \
             solver holds)"
        ))),
        None => Ok(out),
    }
}

/// Shorten the edges beyond [`DressOptions::stretch_cap`] (Gauss–Seidel position
/// adjustment of stretch only, within the collision half-spaces of `hits`), then undo the
/// moves of vertices it takes within half the clearance of the body and of the ends of edges
/// it takes through the body, so the closing recovery's guarantees still hold. `hits` are
/// updated for the vertices that moved.
fn cap_stretch(
    b: &Binding,
    col: Colliders<'_>,
    x: &mut [DVec3],
    hints: &[u32],
    pinned: &[bool],
    hits: &mut [SignedHit],
    opt: &DressOptions,
) {
    let planes = collision_planes(hits, pinned, opt.clearance);
    let weight: Vec<f64> = pinned.iter().map(|&p| if p { 0.0 } else { 1.0 }).collect();
    let cap = AdjustOptions {
        threshold: opt.stretch_cap,
        compression: 1.0,
        max_passes: opt.cap_passes,
        omega: 1.0,
        tolerance: 1e-4,
        stop_on_stall: true,
    };
    let prev = x.to_vec();
    position_adjust_in_order(x, &b.working, &b.sweep, &weight, &cap, &planes);
    let moved: Vec<usize> = (0..x.len()).filter(|&i| x[i] != prev[i]).collect();
    let fresh: Vec<SignedHit> = moved
        .par_iter()
        .map(|&i| col.closest(x[i], &hints[i..i + 1], opt.clearance))
        .collect();
    for (&i, h) in moved.iter().zip(fresh) {
        if h.distance < opt.clearance * 0.5 {
            x[i] = prev[i];
        } else {
            hits[i] = h;
        }
    }
    let body = col.body;
    // Undoing a vertex can take another edge at it through the body: a few times over.
    for _ in 0..CAP_UNDO_SWEEPS {
        let list = edges_at_moved(&b.working.edges, x, &prev);
        let crossing: Vec<[u32; 2]> = list
            .par_iter()
            .filter(|e| {
                let (i, j) = (e[0] as usize, e[1] as usize);
                body.bvh.segment_crosses(&body.mesh, x[i], x[j])
                    && !body.bvh.segment_crosses(&body.mesh, prev[i], prev[j])
            })
            .copied()
            .collect();
        if crossing.is_empty() {
            break;
        }
        for e in crossing {
            for v in e {
                let v = v as usize;
                if x[v] != prev[v] {
                    x[v] = prev[v];
                    hits[v] = col.closest(x[v], &hints[v..v + 1], opt.clearance);
                }
            }
        }
    }
}

/// Sweeps of [`cap_stretch`]'s undo of edges taken through the body.
const CAP_UNDO_SWEEPS: usize = 4;

/// The force that held the garment in its rest shape against gravity, turned with the
/// body: `−R_i m_i g`, `R_i` the rotation of the body's local frame at vertex `i`'s anchor
/// from rest to pose. At rest the drape is then in equilibrium (dressing the rest pose
/// moves nothing); in a pose only the change of gravity relative to the body acts.
fn rest_load_compensation(
    b: &Binding,
    posed: &Surface,
    area: &[f64],
    opt: &DrapeOptions,
) -> Vec<DVec3> {
    let rest = b.stacked.as_ref().unwrap_or(&b.body);
    let g = DVec3::from_array(opt.gravity);
    b.anchors
        .iter()
        .zip(area)
        .map(|(a, &ar)| {
            let frame = |s: &Surface| {
                let n = s.smooth_normal(a.tri, a.bary);
                let t = s.tangent(a.tri, n);
                (t, n.cross(t), n)
            };
            let (t0, b0, n0) = frame(rest);
            let (t1, b1, n1) = frame(posed);
            let local = DVec3::new(t0.dot(g), b0.dot(g), n0.dot(g));
            -(t1 * local.x + b1 * local.y + n1 * local.z) * (ar * opt.density)
        })
        .collect()
}

/// Relax `x` with [`RelaxModel::relax`] inside the half-spaces of the closest points of its
/// vertices and of its edge middles (one search each, at the start).
#[allow(clippy::too_many_arguments)]
pub(crate) fn relax_in_planes(
    b: &Binding,
    col: Colliders<'_>,
    model: &RelaxModel,
    x: &mut [DVec3],
    hints: &mut [u32],
    pinned: &[bool],
    opt: &DressOptions,
    inertia: Inertia<'_>,
) -> RelaxReport {
    let hits = col.hits(x, hints, opt.clearance);
    let vertex_planes = collision_planes(&hits, pinned, opt.clearance);
    let s = col.count();
    let hints: &[u32] = hints;
    let middle_planes: Vec<Option<Plane>> = b
        .working
        .edges
        .par_iter()
        .map(|e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            if pinned[i] || pinned[j] {
                return None;
            }
            let (hi, hj) = (&hits[i], &hits[j]);
            let len = (x[j] - x[i]).length();
            if hi.distance + hj.distance > len + 4.0 * opt.clearance {
                // Too far from the body for the middle to reach it: the half-space halfway
                // between the two ends' will do.
                return halfway_plane(hi, hj, opt.edge_clearance());
            }
            let h = col.closest(
                0.5 * (x[i] + x[j]),
                &hints[i * s..(i + 1) * s],
                opt.clearance,
            );
            plane_within_reach(h.distance, h.hit.point, h.normal, opt.edge_clearance())
        })
        .collect();
    let band = (1.0 - opt.compression, 1.0 + opt.threshold);
    model.relax(
        x,
        &vertex_planes,
        &middle_planes,
        pinned,
        band,
        opt.relax_iterations,
        inertia,
    )
}

/// A single garment's `hits` `(n,)` found at `searched` `(n, 3)`, with the points of `x`
/// `(n, 3)` that moved since searched again (their `hints` `(n,)` updated): what
/// [`Colliders::hits`] gives at `x`, a search's answer not depending on its hint. (Not a
/// [`HitCache`]: its second array of rows slowed the default dress by 4–6%, session 15.)
pub(crate) fn moved_searched_again(
    col: Colliders<'_>,
    x: &[DVec3],
    hints: &mut [u32],
    searched: &[DVec3],
    mut hits: Vec<SignedHit>,
) -> Vec<SignedHit> {
    let moved: Vec<usize> = (0..x.len()).filter(|&i| x[i] != searched[i]).collect();
    searched_again_at(col, x, hints, &mut hits, &moved);
    hits
}

/// Lower bounds `(n,)` of the distances of `x` `(n, 3)` to the body from `hits` `(n,)`
/// that bound them at `at` `(n, 3)`: each less how far its point moved since (a point
/// within `d` of a point `d` from the body is not inside it), never below 0.
pub(crate) fn distance_bounds(hits: &[SignedHit], at: &[DVec3], x: &[DVec3]) -> Vec<f64> {
    hits.iter()
        .zip(at.iter().zip(x))
        .map(|(h, (a, p))| (h.distance - (*p - *a).length()).max(0.0))
        .collect()
}

/// Search the body again at the vertices `at` of `x` (`hits` and `hints` `(n,)` updated).
pub(crate) fn searched_again_at(
    col: Colliders<'_>,
    x: &[DVec3],
    hints: &mut [u32],
    hits: &mut [SignedHit],
    at: &[usize],
) {
    let found: Vec<SignedHit> = at
        .par_iter()
        .map(|&i| col.body.signed_closest(x[i], Some(hints[i])))
        .collect();
    for (&i, h) in at.iter().zip(found) {
        hints[i] = h.hit.tri;
        hits[i] = h;
    }
}

/// The edges at the vertices `at` (sorted), each once: `adjacency` is the garment's
/// (offsets, neighbours) ([`crate::mesh::vertex_adjacency`]).
pub(crate) fn edges_at(adjacency: &(Vec<u32>, Vec<u32>), at: &[usize]) -> Vec<[u32; 2]> {
    let (offsets, neighbours) = adjacency;
    let mut out = Vec::new();
    for &v in at {
        let row = &neighbours[offsets[v] as usize..offsets[v + 1] as usize];
        for &w in row {
            // An edge between two of them comes once, from its lower end.
            if (w as usize) > v || at.binary_search(&(w as usize)).is_err() {
                out.push([v as u32, w]);
            }
        }
    }
    out
}

/// Extra pushes for the edges still crossing the body after the rounds.
const EDGE_SWEEPS: usize = 4;

/// Extra pushes for the edges still crossing a layer beneath, at the close and again after
/// the last vertex recovery. An outer layer relaxed over a tight inner one (the two within
/// a few millimetres of the body, a coarse outer edge's chord dipping below the gap) needs
/// more of them than the body does: measured on the shared layered pairs × 5 poses (outer
/// relaxed, inner pressed under it at rest), outer edges through the inner outside
/// self-contact mean / worst 0.128% / 0.622% with 4, 0.091% / 0.311% with 16 at the close
/// only, 0.072% / 0.155% with 16 at both, 0.075% / 0.155% with 32 at both; more sweeps
/// on the body's edges cost the inner layer stretch (p99 mean 0.254 → 0.267).
const LAYER_EDGE_SWEEPS: usize = 16;

/// Push the crossing edges of `edges`, then again the ones still crossing, up to
/// [`EDGE_SWEEPS`] more times; with `retest_moved`, every edge at a vertex that moved is
/// tested again, not only the pushed ones (a push that takes an edge out of a layer can
/// drag a neighbouring edge in: measured on the shared layered pairs × 5 poses, outer edges
/// crossing the inner layer, mean 0.32% → 0.20% (female) and 0.09% → 0.06% (male); for the
/// body the re-test left more crossings on the 20 single-garment cases, 33 → 36 edges).
/// `push(x, list)` pushes the crossing edges of `list` and returns their indices in it.
/// Returns the pushes made and the edges pushed last (those that may still cross).
fn sweep_crossing_edges(
    x: &mut [DVec3],
    edges: &[[u32; 2]],
    retest_moved: bool,
    sweeps: usize,
    mut push: impl FnMut(&mut [DVec3], &[[u32; 2]]) -> Vec<usize>,
) -> (usize, Vec<[u32; 2]>) {
    let mut before = if retest_moved { x.to_vec() } else { Vec::new() };
    let mut todo = push(x, edges);
    let mut total = todo.len();
    let mut list: Vec<[u32; 2]> = todo.iter().map(|&k| edges[k]).collect();
    for _ in 0..sweeps {
        if todo.is_empty() {
            break;
        }
        if retest_moved {
            let moved: Vec<bool> = x.iter().zip(&before).map(|(a, b)| a != b).collect();
            list = edges
                .iter()
                .filter(|e| moved[e[0] as usize] || moved[e[1] as usize])
                .copied()
                .collect();
            before.copy_from_slice(x);
        }
        let again = push(x, &list);
        total += again.len();
        list = again.iter().map(|&k| list[k]).collect();
        todo = again;
    }
    (total, list)
}

/// The adjustment/recovery rounds of one dress call.
struct Rounds<'a> {
    binding: &'a Binding,
    col: Colliders<'a>,
    opt: &'a DressOptions,
    pa: &'a AdjustOptions,
    pin: &'a (dyn Fn(usize) -> DVec3 + Sync),
    normals: Option<&'a [DVec3]>,
}

impl Rounds<'_> {
    /// Up to `rounds` rounds of (adjustment within collision planes, vertex recovery, edge
    /// recovery), then (with `close`) more pushes of the edges still crossing, then a last
    /// vertex recovery that guarantees every free vertex is outside.
    /// Returns the deciding hits of the final `x` (see [`Colliders::hits`]).
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &mut [bool],
        rounds: usize,
        close: bool,
        report: &mut DressReport,
        t_pa: &mut f64,
        t_rec: &mut f64,
        cache: &mut HitCache,
    ) -> Vec<SignedHit> {
        let (col, opt, springs) = (self.col, self.opt, &self.binding.working);
        let s = col.count();
        // One closest-point sweep a round: the hits found by recovery give the next
        // round's collision planes and the edge pass's distances.
        // Over layers: every surface's hits in `cache`, searched again only where a vertex
        // moved (the caller's, so that the report after the last run reuses them).
        // A single garment: where the last round searched, so that the last recovery after
        // the rounds searches again only what moved since (the round's recovery and edge
        // pushes, the closing edge sweeps); the round's hits stay exact for the others.
        let mut searched_at: Vec<DVec3> = Vec::new();
        // Where `hits` bound the distances to the body (after a round's vertex recovery).
        let mut hit_at: Vec<DVec3> = Vec::new();
        // The first round's collision planes: a search of every vertex, timed as recovery
        // (it was in no stage: about a third of the total of a minimal dress at 110k
        // vertices went unaccounted for).
        let t = Instant::now();
        let mut hits = match rounds {
            0 => Vec::new(),
            _ if s > 1 => cache.picked(&col, x, hints, opt.clearance),
            _ => col.hits(x, hints, opt.clearance),
        };
        *t_rec += ms(t);
        for _ in 0..rounds {
            let t = Instant::now();
            let weight: Vec<f64> = pinned.iter().map(|&p| if p { 0.0 } else { 1.0 }).collect();
            let planes = collision_planes(&hits, pinned, opt.clearance);
            let r = position_adjust_in_order(
                x,
                springs,
                &self.binding.sweep,
                &weight,
                self.pa,
                &planes,
            );
            if let Some(normals) = self.normals {
                let b = self.binding;
                untangle(
                    x,
                    &b.faces,
                    &b.facing,
                    normals,
                    &b.adjacency,
                    pinned,
                    opt.untangle_iterations,
                );
            }
            report.adjust_passes += r.passes;
            report.adjust_residual = r.residual;
            *t_pa += ms(t);

            let t = Instant::now();
            // Over layers the hits on every surface are kept for the layer edge pass: only
            // the rows of the vertices moved in between are searched again.
            let found = if s > 1 {
                cache.picked(&col, x, hints, opt.clearance)
            } else {
                searched_at = x.to_vec();
                col.hits(x, hints, opt.clearance)
            };
            let (c, after) =
                recover_vertices_from(col, x, hints, pinned, opt.clearance, self.pin, found);
            hits = after;
            hit_at.clear();
            hit_at.extend_from_slice(x);
            let mut edges = 0;
            if opt.edge_recovery {
                // Bounds of the distances to the body itself: over layers a vertex's
                // deciding hit can be a layer's.
                let d: Vec<f64> = if s > 1 {
                    let all = cache.every(&col, x, hints);
                    all.iter().step_by(s).map(|h| h.distance).collect()
                } else {
                    hits.iter().map(|h| h.distance).collect()
                };
                edges = recover_edges(
                    col.body,
                    x,
                    &springs.edges,
                    &d,
                    pinned,
                    opt.edge_clearance(),
                );
                if s > 1 {
                    let all = cache.every(&col, x, hints);
                    edges +=
                        recover_layer_edges(col, x, &springs.edges, all, pinned, opt.clearance);
                }
            }
            *t_rec += ms(t);
            report.recovered_vertices += c.vertices;
            report.recovered_edges += edges;
            report.rounds += 1;
            if c.vertices == 0 && c.pinched == 0 && edges == 0 && r.violations == 0 {
                break;
            }
        }
        let t = Instant::now();
        let mut suspects = Vec::new();
        let at_sweeps = x.to_vec();
        if opt.edge_recovery && close {
            // The edges still crossing after the rounds get a few more pushes of their own,
            // without adjustment pulling them back. A single garment's edges are culled and
            // cut to their part outside their ends' clear balls by bounds on the ends'
            // distances: the last round's, less how far each end moved since; with no
            // round before (after the relaxation), a search now, which the last recovery
            // then reuses for every vertex the sweeps leave where they are.
            if s == 1 && rounds == 0 {
                searched_at = x.to_vec();
                hits = col.hits(x, hints, opt.clearance);
                hit_at.clone_from(&searched_at);
            }
            let bounded = s == 1 && hits.len() == x.len() && hit_at.len() == x.len();
            let (pushes, left) =
                sweep_crossing_edges(x, &springs.edges, false, EDGE_SWEEPS, |x, list| {
                    let d = if bounded {
                        distance_bounds(&hits, &hit_at, x)
                    } else {
                        vec![0.0; x.len()]
                    };
                    recover_edge_list(col.body, x, list, &d, pinned, opt.edge_clearance())
                });
            report.recovered_edges += pushes;
            suspects = left;
            if col.count() > 1 {
                // Likewise for the edges still crossing a layer below.
                report.recovered_edges += self.sweep_layer_edges(x, hints, pinned, cache);
            }
        }
        let before = x.to_vec();
        let found = if s > 1 {
            cache.picked(&col, x, hints, opt.clearance)
        } else if searched_at.len() == x.len() {
            moved_searched_again(col, x, hints, &searched_at, std::mem::take(&mut hits))
        } else {
            col.hits(x, hints, opt.clearance)
        };
        let (c, mut hits) =
            recover_vertices_from(col, x, hints, pinned, opt.clearance, self.pin, found);
        report.recovered_vertices += c.vertices;
        if s > 1 {
            if opt.edge_recovery && close && c.vertices > 0 {
                report.recovered_vertices += self.layers_last(x, hints, pinned, report, cache);
            }
            if opt.edge_recovery && close {
                // What the edge pushes leave behind a layer with most of its edges through
                // it goes back in front ([`recover_wrong_side`]).
                let all = cache.every(&col, x, hints);
                report.recovered_vertices +=
                    recover_wrong_side(col, x, &springs.edges, all, pinned, opt.clearance);
            }
            *t_rec += ms(t);
            // Over layers the caller searches again (its report decides with no clearance).
            return hits;
        }
        if opt.edge_recovery && close && (c.vertices > 0 || x != &at_sweeps[..]) {
            report.recovered_vertices +=
                self.body_last(x, hints, pinned, &at_sweeps, suspects, &mut hits, report);
        }
        // The moved vertices' hits are only bounds: search again for the exact ones.
        let hints: &[u32] = hints;
        hits.par_iter_mut().enumerate().for_each(|(i, h)| {
            if x[i] != before[i] {
                *h = col.closest(x[i], &hints[i * s..(i + 1) * s], opt.clearance);
            }
        });
        *t_rec += ms(t);
        hits
    }

    /// For a single garment, after the last vertex recovery: its pushes out of the body
    /// can drag the edges at the moved vertices through it, so those edges (and the ones
    /// the edge sweeps left crossing) get their pushes once more, and the vertices these
    /// pushes move are recovered again. Measured on the 20 shared cases: edges crossing the
    /// body outside self-contact 33 → 6 in all, crossing-free cases 13 → 16, stretch p99
    /// mean 0.195 → 0.200, for 2–3% more time (a full extra sweep of every edge did about
    /// the same for 5 ms more per pose; repeating this step gained one edge more).
    /// The edge sweeps' own pushes drag edges in too (a 65 mm edge on female_sportsuit01 ×
    /// fight02, its end moved 0.3 mm by a neighbour's push), so the edges at the vertices
    /// they moved are taken as well: crossing edges on the 20 shared cases 3 → 2.
    /// `before` `(n, 3)` is `x` before the closing edge sweeps, `suspects` the edges the
    /// sweeps left crossing, `hits` the last recovery's result, updated. Returns the
    /// vertices moved.
    #[allow(clippy::too_many_arguments)]
    fn body_last(
        &self,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &mut [bool],
        before: &[DVec3],
        suspects: Vec<[u32; 2]>,
        hits: &mut Vec<SignedHit>,
        report: &mut DressReport,
    ) -> usize {
        let (col, opt, springs) = (self.col, self.opt, &self.binding.working);
        let s = col.count();
        let mut list = edges_at_moved(&springs.edges, x, before);
        list.extend(suspects);
        list.sort_unstable();
        list.dedup();
        if list.is_empty() {
            return 0;
        }
        let at_push = x.to_vec();
        let bounds: &[SignedHit] = hits;
        report.recovered_edges += sweep_crossing_edges(x, &list, false, EDGE_SWEEPS, |x, l| {
            let d = distance_bounds(bounds, &at_push, x);
            recover_edge_list(col.body, x, l, &d, pinned, opt.edge_clearance())
        })
        .0;
        let mut found = hits.clone();
        {
            let hints: &[u32] = hints;
            found.par_iter_mut().enumerate().for_each(|(i, h)| {
                if x[i] != at_push[i] {
                    *h = col.closest(x[i], &hints[i * s..(i + 1) * s], opt.clearance);
                }
            });
        }
        let at_recover = x.to_vec();
        let (c, after) =
            recover_vertices_from(col, x, hints, pinned, opt.clearance, self.pin, found);
        *hits = after;
        self.guarded_pushes(x, hints, pinned, &at_recover, hits, report);
        c.vertices
    }

    /// The edges at the vertices the last recovery moved, which it may have dragged
    /// through the body again, get one more push, undone for any vertex it takes within
    /// half the clearance of the body (so no vertex recovery has to follow it). Measured on
    /// the 20 shared cases (and with the clearance 1e-5 m larger): edges crossing the body
    /// outside self-contact 4 → 1 (5 → 1) in all, 19 of 20 cases free of them; stretch p99
    /// mean 0.163 → 0.165. `before` `(n, 3)` is `x` before that recovery; `hits` are
    /// updated for the vertices the push moved.
    fn guarded_pushes(
        &self,
        x: &mut [DVec3],
        hints: &[u32],
        pinned: &[bool],
        before: &[DVec3],
        hits: &mut [SignedHit],
        report: &mut DressReport,
    ) {
        let (col, opt, springs) = (self.col, self.opt, &self.binding.working);
        let s = col.count();
        let list = edges_at_moved(&springs.edges, x, before);
        if list.is_empty() {
            return;
        }
        let prev = x.to_vec();
        let d: Vec<f64> = hits.iter().map(|h| h.distance.max(0.0)).collect();
        report.recovered_edges +=
            recover_edge_list(col.body, x, &list, &d, pinned, opt.edge_clearance()).len();
        let moved: Vec<usize> = (0..x.len()).filter(|&i| x[i] != prev[i]).collect();
        let fresh: Vec<(usize, SignedHit)> = moved
            .par_iter()
            .map(|&i| {
                (
                    i,
                    col.closest(x[i], &hints[i * s..(i + 1) * s], opt.clearance),
                )
            })
            .collect();
        for (i, h) in fresh {
            if h.distance < opt.clearance * 0.5 {
                x[i] = prev[i];
            } else {
                hits[i] = h;
            }
        }
    }

    /// Over layers: [`LAYER_EDGE_SWEEPS`] sweeps of pushes for the edges crossing a layer
    /// beneath, then every vertex they carried farther than the collider's reach (the
    /// distance within which a layer's side is trusted, [`crate::collider::LAYER_REACH`])
    /// goes back to where the sweeps found it. Such a vertex was not taken out of the layer
    /// beneath but carried across it, push after push, where the layer folds on itself (at
    /// a bent knee: the thigh's and the calf's sheets of an inner trouser leg): it ends
    /// 5–12 cm from its neighbours, its edges chords through the body. Measured on the
    /// shared layered pairs × 5 poses (`bench/layer_figures.py`): outer edges through the
    /// inner layer outside self-contact mean 0.062% → 0.056%, worst 0.140% → 0.109%, poses
    /// ≤ 0.1% 8 → 9 of 10 (female × fight02 0.124% → 0.078%), outer stretch p99 mean
    /// 0.304 → 0.288, max median 4.54 → 3.79; on 32 held-out mixed poses 0.088% → 0.072%,
    /// 23 → 24 ≤ 0.1%, outer edges through the body outside self-contact 71 → 52 in all.
    /// Returns the pushes made.
    fn sweep_layer_edges(
        &self,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &[bool],
        cache: &mut HitCache,
    ) -> usize {
        let (col, opt, springs) = (self.col, self.opt, &self.binding.working);
        let start = x.to_vec();
        let pushes = sweep_crossing_edges(x, &springs.edges, true, LAYER_EDGE_SWEEPS, |x, list| {
            let all = cache.at(&col, x, hints, list);
            recover_layer_edge_list(col, x, list, all, pinned, opt.clearance)
        })
        .0;
        for (p, p0) in x.iter_mut().zip(&start) {
            if (*p - *p0).length() > col.reach {
                *p = *p0;
            }
        }
        pushes
    }

    /// Over layers, after the last vertex recovery: its pushes out of a layer can drag
    /// the edges at the moved vertices back through it, so the layer-crossing edges get
    /// their pushes once more, and then only the body is kept out exactly (a push out of
    /// a layer here would start again). Measured on the shared layered pairs × 5 poses:
    /// outer edges crossing the inner layer outside self-contact, mean 0.74% → 0.37%
    /// (female) and 0.16% → 0.09% (male). `cache` holds the closing sweeps' hits.
    /// Returns the vertices moved.
    fn layers_last(
        &self,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &mut [bool],
        report: &mut DressReport,
        cache: &mut HitCache,
    ) -> usize {
        let (col, opt) = (self.col, self.opt);
        let s = col.count();
        report.recovered_edges += self.sweep_layer_edges(x, hints, pinned, cache);
        let body = Colliders::body(col.body);
        let mut body_hints: Vec<u32> = hints.iter().step_by(s).copied().collect();
        let found = body.hits(x, &mut body_hints, opt.clearance);
        let (c, _) = recover_vertices_from(
            body,
            x,
            &mut body_hints,
            pinned,
            opt.clearance,
            self.pin,
            found,
        );
        for (h, b) in hints.iter_mut().step_by(s).zip(body_hints) {
            *h = b;
        }
        c.vertices
    }
}

/// Over layers: `(vertices inside the body alone, edges crossing any layer)`, pinched
/// vertices left out of the first; `all` `(n, S)` every surface's current hits (a
/// [`HitCache`]'s rows), so that neither count searches again (they were three searches of
/// every vertex and a segment test of every edge per layered dress).
fn layer_figures(
    col: Colliders<'_>,
    x: &[DVec3],
    all: &[SignedHit],
    edges: &[[u32; 2]],
    pinned: &[bool],
) -> (usize, usize) {
    let s = col.count();
    let inside = (0..x.len())
        .filter(|&i| !pinned[i] && all[i * s].distance < 0.0)
        .count();
    let crossing = edges
        .par_iter()
        .filter(|e| {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let (a, b) = (x[i], x[j]);
            let len = (b - a).length();
            col.layers.iter().enumerate().any(|(k, l)| {
                col.may_reach(all, i, j, k + 1, len) && l.bvh.segment_crosses(&l.mesh, a, b)
            })
        })
        .count();
    (inside, crossing)
}

/// The report's figures of the dressed `x` `(n, 3)` from its final `hits` `(n,)`:
/// pinched and inside vertices (`inside_body` the same; a layered dress sets its own after),
/// the smallest distance of a free vertex, and the stretch of `springs` (p99, largest).
pub(crate) fn closing_figures(
    report: &mut DressReport,
    hits: &[SignedHit],
    pinned: &[bool],
    x: &[DVec3],
    springs: &crate::position_adjust::Springs,
) {
    report.pinched = pinned.iter().filter(|&&p| p).count();
    report.inside = hits
        .iter()
        .zip(pinned)
        .filter(|(h, &p)| !p && h.distance < 0.0)
        .count();
    report.inside_body = report.inside;
    report.min_distance = hits
        .iter()
        .zip(pinned)
        .filter(|(_, &p)| !p)
        .map(|(h, _)| h.distance)
        .fold(f64::INFINITY, f64::min);
    let s = stretch(x, springs);
    report.stretch_p99 = percentile(&s, 99.0);
    report.stretch_max = s.iter().copied().fold(0.0, f64::max);
}

pub(crate) fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Share of zero-area triangles beyond which a posed surface is refused: skinning folds a
/// few triangles flat at extreme joint angles, but a pose with many is broken input (a
/// collapsed or wrongly scaled pose) on which the signed distance means nothing.
const MAX_COLLAPSED_SHARE: f64 = 0.01;

fn check_collapsed(s: &Surface, what: &str) -> Result<()> {
    let m = s.normals.face.len();
    let flat = s.normals.face.iter().filter(|n| **n == DVec3::ZERO).count();
    if m > 0 && flat as f64 > MAX_COLLAPSED_SHARE * m as f64 {
        return Err(Error::InvalidMesh(format!(
            "{what} has {flat} of {m} triangles with zero area: a collapsed pose?"
        )));
    }
    Ok(())
}

/// How much longer or shorter than the rest body's a pose's edges may be on average: a pose
/// keeps its limbs' lengths, so beyond this the positions are of something else (another
/// unit, another body, an export that collapsed: dressing one took 11 s for nothing).
const POSE_SCALE_RANGE: (f64, f64) = (0.5, 2.0);

/// Mean length of the triangle sides of `s` (interior edges counted twice), over every
/// [`SCALE_STRIDE`]-th triangle: a size check needs no more, and it runs every pose.
fn mean_side(s: &Surface) -> f64 {
    let (total, count) = (0..s.mesh.faces.len())
        .step_by(SCALE_STRIDE)
        .map(|t| {
            let [a, b, c] = s.mesh.corners(t);
            (b - a).length() + (c - b).length() + (a - c).length()
        })
        .fold((0.0, 0usize), |(sum, k), l| (sum + l, k + 3));
    total / count.max(1) as f64
}

/// See [`mean_side`].
const SCALE_STRIDE: usize = 8;

fn check_scale(rest: &Surface, posed: &Surface, what: &str) -> Result<()> {
    let ratio = mean_side(posed) / mean_side(rest);
    if !(POSE_SCALE_RANGE.0..=POSE_SCALE_RANGE.1).contains(&ratio) {
        return Err(Error::InvalidMesh(format!(
            "{what} has edges {ratio:.3}× as long as the rest body's on average: not a pose \
             of that body (another unit, or a collapsed export?)"
        )));
    }
    Ok(())
}

pub(crate) fn check_options(o: &DressOptions) -> Result<()> {
    let bad = |m: String| Err(Error::InvalidOption(m));
    if !(o.clearance >= 0.0 && o.clearance < 0.1) {
        return bad(format!(
            "clearance must be in [0, 0.1) metres, got {}",
            o.clearance
        ));
    }
    if !(o.threshold > 0.0 && o.threshold < 1.0) {
        return bad(format!("threshold must be in (0, 1), got {}", o.threshold));
    }
    if !(0.0..1.0).contains(&o.compression) {
        return bad(format!(
            "compression must be in [0, 1), got {}",
            o.compression
        ));
    }
    if !(1.0..2.0).contains(&o.omega) {
        return bad(format!("omega must be in [1, 2), got {}", o.omega));
    }
    if !(0.0..=1.0).contains(&o.inertia) {
        return bad(format!("inertia must be in [0, 1], got {}", o.inertia));
    }
    if !(o.stretch_cap >= 0.0 && o.stretch_cap.is_finite()) {
        return bad(format!(
            "stretch_cap must be finite and >= 0 (0 = off), got {}",
            o.stretch_cap
        ));
    }
    let counts = [
        ("rounds", o.rounds, MAX_ROUNDS),
        ("adjust_passes", o.adjust_passes, MAX_PASSES),
        ("untangle_iterations", o.untangle_iterations, MAX_PASSES),
        ("relax_iterations", o.relax_iterations, MAX_PASSES),
        ("cap_passes", o.cap_passes, MAX_PASSES),
        ("cusp_steps", o.cusp_steps, MAX_PASSES),
        (
            "wrap_relax_iterations",
            o.wrap_relax_iterations.unwrap_or(0),
            MAX_PASSES,
        ),
        ("drape_steps", o.drape.steps, MAX_PASSES),
        ("cg_iterations", o.drape.cg_iterations, MAX_PASSES),
        ("strain_passes", o.drape.strain_passes, MAX_PASSES),
    ];
    for (name, n, most) in counts {
        if n > most {
            // A typo (1e9 for 1e3) would otherwise run for hours in a call Ctrl-C cannot stop.
            return bad(format!("{name} must be at most {most}, got {n}"));
        }
    }
    o.drape.check()
}

/// Most adjustment/recovery rounds [`check_options`] accepts (the default is 3).
pub const MAX_ROUNDS: usize = 100;
/// Most passes, iterations or steps of any other loop [`check_options`] accepts.
pub const MAX_PASSES: usize = 10_000;

/// The edges of `edges` with an end that `x` moved away from `before` (both `(n, 3)`).
pub(crate) fn edges_at_moved(edges: &[[u32; 2]], x: &[DVec3], before: &[DVec3]) -> Vec<[u32; 2]> {
    edges
        .iter()
        .filter(|e| e.iter().any(|&v| x[v as usize] != before[v as usize]))
        .copied()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::edges_at;
    use crate::mesh::{unique_edges, vertex_adjacency};

    #[test]
    fn edges_at_some_vertices_are_those_of_a_loop_over_every_edge() {
        // Two triangles sharing an edge, and a fan around vertex 0.
        let faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [4, 3, 5]];
        let edges = unique_edges(&faces);
        let adjacency = vertex_adjacency(6, &edges);
        for at in [vec![], vec![0], vec![2, 3], vec![0, 3, 5], (0..6).collect()] {
            let mut got: Vec<[u32; 2]> = edges_at(&adjacency, &at)
                .into_iter()
                .map(|[a, b]| [a.min(b), a.max(b)])
                .collect();
            got.sort_unstable();
            let mut want: Vec<[u32; 2]> = edges
                .iter()
                .filter(|e| e.iter().any(|&v| at.contains(&(v as usize))))
                .map(|&[a, b]| [a.min(b), a.max(b)])
                .collect();
            want.sort_unstable();
            assert_eq!(got, want, "at {at:?}");
        }
    }
}
