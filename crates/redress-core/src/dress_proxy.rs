//! Dressing a large garment through its proxy: the proxy is dressed with the whole
//! pipeline, the garment is wrapped onto it ([`crate::wrap`]), and the wrapped garment is
//! kept outside the posed body by a recovery of its own vertices and edges.
//!
//! Everything that needs many iterations over the garment (adjustment rounds, drape,
//! relaxation, cusp smoothing) runs on the proxy; the garment itself is searched about
//! once. Its stretch follows the proxy's, as each of its edges moves with the proxy
//! triangles under it.

use crate::bind::Binding;
use crate::collider::Colliders;
use crate::conform::pin_point;
use crate::dress::{
    closing_figures, edges_at, ms, searched_again_at, DressOptions, DressOutput, DressState,
    WarmStart, WRAP_RELAX_AUTO, WRAP_RELAX_UP_TO,
};
use crate::error::{Error, Result};
use crate::position_adjust::{collision_planes, halfway_plane, Plane};
use crate::recover::{
    recover_edge_list, recover_vertices_at, recover_vertices_from, signed_hits_in_order,
};
use crate::strain_relax::{Acceleration, Inertia, RelaxModel, ANDERSON_DEPTH};
use crate::surface::{SignedHit, Surface};
use crate::wrap::Proxy;
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// Edge pushes of the wrapped garment's recovery, each followed by the vertex recovery of
/// what it moved.
const WRAP_EDGE_SWEEPS: usize = 4;

/// The proxy's part of a [`DressState`].
#[derive(Debug, Clone)]
pub struct ProxyState {
    /// The proxy binding's own scratch (its body is the posed body, refitted per pose).
    pub state: DressState,
    /// The proxy surface, moved to the dressed proxy of the last call.
    pub surface: Surface,
    /// The last call's proxy result, for the next warm start: the garment's vertices at the
    /// proxy's vertices `(p, 3)` (to recognise the warm start as that call's), and the
    /// proxy's dressed vertices, conformed vertices and velocities `(p, 3)`.
    pub last: Option<[Vec<DVec3>; 4]>,
}

impl ProxyState {
    /// Fresh scratch for `proxy`.
    pub fn new(proxy: &Proxy) -> Self {
        Self {
            state: proxy.binding.state(),
            surface: proxy.surface.clone(),
            last: None,
        }
    }
}

/// What the wrapped garment's recovery (`Binding::recover_wrapped`) moved.
#[derive(Debug, Clone, Copy, Default)]
pub struct WrapRecovery {
    /// Vertex pushes.
    pub vertices: usize,
    /// Edge pushes.
    pub edges: usize,
}

impl Binding {
    /// Keep the wrapped garment `x` `(n, 3)` outside `body` (posed): push every vertex
    /// within the clearance out (a pinched one to its pin point, `pinned` set), then, with
    /// the edge recovery, push the edges whose chords pass through the body and recover the
    /// vertices those pushes moved, a few times. Returns the hits of the final `x`: exact,
    /// but for a vertex a vertex recovery pushed and nothing moved since, whose distance is
    /// a lower bound (see [`recover_vertices_from`]).
    pub(crate) fn recover_wrapped(
        &self,
        body: &Surface,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &mut [bool],
        opt: &DressOptions,
    ) -> (Vec<SignedHit>, WrapRecovery) {
        let col = Colliders::body(body);
        let pin = |i: usize| pin_point(body, &self.anchors[i], opt.rotation, opt.clearance);
        let mut count = WrapRecovery::default();
        let found = match self.proxy.as_deref() {
            Some(p) if p.order.len() == x.len() => signed_hits_in_order(body, x, hints, &p.order),
            _ => col.hits(x, hints, opt.clearance),
        };
        // A pushed vertex's hit keeps a bound of its distance (the push's check): not
        // searched again here (11 ms of a 220 ms dress at 110k vertices), only after an
        // edge push moves it. The search goes in the garment's Morton order (`Proxy::order`).
        let (c, mut hits) =
            recover_vertices_from(col, x, hints, pinned, opt.clearance, &pin, found);
        count.vertices += c.vertices;
        if !opt.edge_recovery {
            return (hits, count);
        }
        // The first sweep tests every edge that could reach the body; the later ones only
        // the edges at the vertices the last sweep moved, and each searches and recovers
        // only those (a sweep over all 110k vertices and 330k edges cost 3.3 ms for the
        // ~100 edges it pushed).
        let mut list = match self.proxy.as_deref() {
            Some(p) if p.edges.len() == self.working.edges.len() => p.edges.clone(),
            _ => self.working.edges.clone(),
        };
        let mut distance: Vec<f64> = hits.iter().map(|h| h.distance).collect();
        for _ in 0..WRAP_EDGE_SWEEPS {
            let pushed = recover_edge_list(body, x, &list, &distance, pinned, opt.edge_clearance());
            count.edges += pushed.len();
            if pushed.is_empty() {
                break;
            }
            let mut moved: Vec<usize> = pushed
                .iter()
                .flat_map(|&k| list[k])
                .map(|v| v as usize)
                .collect();
            moved.sort_unstable();
            moved.dedup();
            searched_again_at(col, x, hints, &mut hits, &moved);
            let (c, recovered) = recover_vertices_at(
                col,
                x,
                hints,
                pinned,
                opt.clearance,
                &pin,
                &mut hits,
                &moved,
            );
            count.vertices += c.vertices;
            searched_again_at(col, x, hints, &mut hits, &recovered);
            for &i in &moved {
                distance[i] = hits[i].distance;
            }
            list = edges_at(&self.adjacency, &moved);
        }
        (hits, count)
    }

    /// Relax the wrapped garment `x` `(n, 3)` `iterations` times
    /// ([`DressOptions::wrap_relax_iterations`]):
    /// the proxy holds its own edges to the band but not the garment's, which cross its
    /// triangles in every direction; one closest-point search of the garment gives the
    /// half-spaces (each edge middle gets the half-space halfway between its ends', no
    /// search of its own), the recovery after it takes out what the relaxation left inside.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn relax_wrapped(
        &self,
        body: &Surface,
        x: &mut [DVec3],
        hints: &mut [u32],
        pinned: &[bool],
        opt: &DressOptions,
        iterations: usize,
        model: &mut Option<RelaxModel>,
    ) -> Result<()> {
        if model.is_none() {
            *model = Some(self.relax_model(Acceleration::Anderson(ANDERSON_DEPTH))?);
        }
        let Some(model) = model.as_ref() else {
            return Ok(());
        };
        let hits = Colliders::body(body).hits(x, hints, opt.clearance);
        let vertex_planes = collision_planes(&hits, pinned, opt.clearance);
        let middle_planes: Vec<Option<Plane>> = self
            .working
            .edges
            .par_iter()
            .map(|e| {
                let (i, j) = (e[0] as usize, e[1] as usize);
                if pinned[i] || pinned[j] {
                    return None;
                }
                halfway_plane(&hits[i], &hits[j], opt.edge_clearance())
            })
            .collect();
        let band = (1.0 - opt.compression, 1.0 + opt.threshold);
        model.relax(
            x,
            &vertex_planes,
            &middle_planes,
            pinned,
            band,
            iterations,
            Inertia::NONE,
        );
        Ok(())
    }

    /// [`Binding::dress_warm`] of a garment bound through `proxy`.
    pub(crate) fn dress_through_proxy(
        &self,
        proxy: &Proxy,
        posed: &[DVec3],
        opt: &DressOptions,
        state: &mut DressState,
        warm: Option<WarmStart<'_>>,
    ) -> Result<(DressOutput, Vec<DVec3>)> {
        let t_total = Instant::now();
        let n = self.len();
        let ps = state
            .proxy
            .get_or_insert_with(|| Box::new(ProxyState::new(proxy)));
        let last = ps.last.take();
        let ids = &proxy.vertices;
        let at = |a: &[DVec3]| -> Vec<DVec3> { ids.iter().map(|&i| a[i as usize]).collect() };
        let restricted = match warm {
            Some(w)
                if w.vertices.len() == n && w.conformed.len() == n && w.velocities.len() == n =>
            {
                match last {
                    // The warm start is the last call's result: carry the proxy's own.
                    Some([seen, v, c, u]) if seen == at(w.vertices) => Some([v, c, u]),
                    _ => Some([at(w.vertices), at(w.conformed), at(w.velocities)]),
                }
            }
            _ => None,
        };
        let proxy_warm = restricted.as_ref().map(|[v, c, u]| WarmStart {
            vertices: v,
            conformed: c,
            velocities: u,
        });
        let (pout, pconformed) = proxy
            .binding
            .dress_warm(posed, opt, &mut ps.state, proxy_warm)?;

        let t = Instant::now();
        ps.surface.set_positions(&pout.vertices, "dressed proxy")?;
        let mut x = proxy.mls.place(&ps.surface, &proxy.wrap);
        let conformed = x.clone();
        let velocities = proxy
            .mls
            .velocities(&ps.surface, &proxy.wrap, &pout.velocities);
        let t_wrap = ms(t);

        let t = Instant::now();
        if warm.is_none() || state.hints.len() != n {
            state.hints = self.first_hints();
        }
        let mut pinned = vec![false; n];
        let body = &ps.state.body;
        let iterations = opt
            .wrap_relax_iterations
            .unwrap_or(if n <= WRAP_RELAX_UP_TO {
                WRAP_RELAX_AUTO
            } else {
                0
            });
        if iterations > 0 {
            self.relax_wrapped(
                body,
                &mut x,
                &mut state.hints,
                &pinned,
                opt,
                iterations,
                &mut state.relax,
            )?;
        }
        let t_relax = ms(t);
        let t = Instant::now();
        let (hits, moved) = self.recover_wrapped(body, &mut x, &mut state.hints, &mut pinned, opt);
        let t_rec = ms(t);
        if x.iter().any(|p| !p.is_finite()) {
            return Err(Error::InvalidMesh(
                "the wrapped garment has non-finite positions (a collapsed proxy triangle?)".into(),
            ));
        }

        let mut report = pout.report.clone();
        report.recovered_vertices += moved.vertices;
        report.recovered_edges += moved.edges;
        closing_figures(&mut report, &hits, &pinned, &x, &self.springs);

        ps.last = Some([at(&x), pout.vertices, pconformed, pout.velocities]);
        let mut timings_ms = pout.timings_ms;
        for (k, v) in timings_ms.iter_mut() {
            match *k {
                "recovery" => *v += t_rec,
                "relax" => *v += t_relax,
                "total" => *v = ms(t_total),
                _ => {}
            }
        }
        timings_ms.insert(timings_ms.len() - 1, ("wrap", t_wrap));
        Ok((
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
