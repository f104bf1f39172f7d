//! Bind: repair the rest fit, then record the distance map — for every garment vertex the
//! closest body point (triangle + barycentric), the offset to the garment in the body's
//! local frame there, and the body normal.

use crate::collider::{stack, Colliders};
use crate::error::{Error, Result};
use crate::mesh::{edge_lengths, unique_edges, validate, vertex_adjacency, TriMesh};
use crate::position_adjust::{position_adjust, AdjustOptions, Springs};
use crate::proxy_mesh::proxy_mesh;
use crate::recover::{recover_layer_edges, recover_vertices_in};
use crate::search_order::{edges_in_order, morton_order};
use crate::strain_relax::{Acceleration, CHEBYSHEV_RHO};
use crate::surface::Surface;
use crate::wrap::{nearest_proxy_vertex, wrap_map, Proxy};
use crate::wrap_mls::MlsWrap;
use glam::DVec3;
use rayon::prelude::*;

/// Which body point a garment vertex is bound to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnchorRule {
    /// The closest point on the body surface (default).
    Surface,
    /// The closest body vertex (the paper's rule).
    Vertex,
}

/// One garment vertex's entry in the distance map.
#[derive(Debug, Clone, Copy)]
pub struct Anchor {
    /// Body triangle.
    pub tri: u32,
    /// Barycentric coordinates of the body point in it.
    pub bary: [f64; 3],
    /// Offset body point → garment vertex in the local frame (tangent, bitangent, normal).
    pub local: DVec3,
    /// The same offset in world coordinates at rest, metres.
    pub offset: DVec3,
    /// Smooth body normal at the point at rest.
    pub normal: DVec3,
}

/// Options of [`Binding::new`].
#[derive(Debug, Clone, Copy)]
pub struct BindOptions {
    /// Closest surface point or closest vertex.
    pub anchor: AnchorRule,
    /// Distance every garment vertex keeps outside the body, metres.
    pub clearance: f64,
    /// Repair the rest fit (push inside vertices out, smoothly).
    pub repair: bool,
    /// Most push-and-smooth rounds of the repair.
    pub repair_iterations: usize,
    /// Spring threshold used by the repair's position adjustment.
    pub threshold: f64,
    /// Strain-relaxation iterations of the dress the rest fit is settled with (default
    /// [`REST_RELAX_ITERATIONS`]).
    pub relax_iterations: usize,
    /// Garments with more vertices than this are dressed through a proxy of about
    /// `proxy_vertices` vertices and wrapped onto it ([`crate::wrap`]); 0 = never. Not
    /// over layers, nor from given start positions (a layer pressed under another).
    pub proxy_above: usize,
    /// Vertices of the proxy (see `proxy_above`).
    pub proxy_vertices: usize,
}

/// Default [`BindOptions::proxy_above`].
pub const PROXY_ABOVE: usize = 20_000;
/// Default [`BindOptions::proxy_vertices`].
pub const PROXY_VERTICES: usize = 3_000;

/// Relaxation iterations of the rest fit: more than a dress's 25, as the rest fit is made
/// once per garment. Dressing the rest pose still moves the bound garment by under 0.02 mm
/// (`bench/SEQUENCE.md`, frame 0). Measured on the 20 shared cases with dresses of 25
/// iterations: settled with 40, stretch p99 mean 0.1586, 1 edge crossing the body outside
/// self-contact in all (19 cases free of them); settled with 25, 0.1589 and 3 (17 free).
pub const REST_RELAX_ITERATIONS: usize = 40;

impl Default for BindOptions {
    fn default() -> Self {
        Self {
            anchor: AnchorRule::Surface,
            clearance: 0.002,
            repair: true,
            repair_iterations: 40,
            threshold: 0.01,
            relax_iterations: REST_RELAX_ITERATIONS,
            proxy_above: PROXY_ABOVE,
            proxy_vertices: PROXY_VERTICES,
        }
    }
}

/// Vertex pushes out of every surface after the layered settle (see
/// `Binding::out_of_all`).
const REST_LAYER_PUSHES: usize = 4;

/// How much the rest repair moved the garment.
#[derive(Debug, Clone, Copy, Default)]
pub struct RepairReport {
    /// Vertices inside the rest body before (pseudo-normal sign).
    pub inside_before: usize,
    /// Vertices closer than the clearance (or inside) before.
    pub within_clearance_before: usize,
    /// Vertices inside after.
    pub inside_after: usize,
    /// Vertices moved by more than 0.01 mm.
    pub moved: usize,
    /// Mean move of the moved vertices, metres.
    pub mean_move: f64,
    /// Largest move, metres.
    pub max_move: f64,
    /// Push-and-smooth rounds made.
    pub iterations: usize,
}

impl RepairReport {
    /// Record how far `now` `(n, 3)` moved from `from` `(n, 3)`: the vertices moved by more
    /// than 0.01 mm, their mean move and the largest.
    fn record_moves(&mut self, now: &[DVec3], from: &[DVec3]) {
        let moves: Vec<f64> = now
            .iter()
            .zip(from)
            .map(|(a, b)| (*a - *b).length())
            .collect();
        let moved: Vec<f64> = moves.iter().copied().filter(|&d| d > 1e-5).collect();
        self.moved = moved.len();
        self.mean_move = if moved.is_empty() {
            0.0
        } else {
            moved.iter().sum::<f64>() / moved.len() as f64
        };
        self.max_move = moves.iter().copied().fold(0.0, f64::max);
    }
}

/// A garment bound to a rest body: the model that every pose is dressed from.
#[derive(Debug, Clone)]
pub struct Binding {
    /// The rest body.
    pub body: Surface,
    /// Open garment layers worn under this one, inner to outer, at rest (their bound
    /// positions); empty for a single garment.
    pub layers: Vec<Surface>,
    /// With layers: body and layers stacked into one mesh, which the distance map refers
    /// to (an anchor may be on the body or on a layer). `None` without layers. Measured on
    /// the shared layered pairs × 5 poses: outer edges crossing the inner layer outside
    /// self-contact, mean 0.099% with anchors on body + layers, 0.152% on the body alone.
    pub stacked: Option<Surface>,
    /// Garment triangles `(m, 3)`.
    pub faces: Vec<[u32; 3]>,
    /// The garment as given `(n, 3)`, metres: the reference for rest lengths and stretch.
    pub rest: Vec<DVec3>,
    /// The garment after the rest repair `(n, 3)`: what the distance map was taken on.
    pub bound: Vec<DVec3>,
    /// Edge springs with rest lengths from `rest`: what stretch is reported against.
    pub springs: Springs,
    /// The springs position adjustment and the drape hold: each edge's rest length is the
    /// longer of its length as given and as bound. A garment modelled smaller than the body
    /// has to be stretched to fit outside it at rest; holding it to its modelled size would
    /// only pull it into the body in every pose (and move it when the pose is the rest).
    pub working: Springs,
    /// The [`crate::position_adjust::sweep_order`] of `working` `(e,)`, worked out once.
    pub sweep: Vec<u32>,
    /// Vertex adjacency (offsets, neighbours).
    pub adjacency: (Vec<u32>, Vec<u32>),
    /// The distance map `(n,)`.
    pub anchors: Vec<Anchor>,
    /// Per garment face, the side of the body it faces at rest (see [`crate::untangle`]).
    pub facing: Vec<i8>,
    /// What the repair did.
    pub repair: RepairReport,
    /// Options used.
    pub options: BindOptions,
    /// The proxy this garment is dressed through, if it is (see
    /// [`BindOptions::proxy_above`]).
    pub proxy: Option<Box<Proxy>>,
}

impl Binding {
    /// Bind `garment` to `body` (its rest pose).
    pub fn new(garment: TriMesh, body: TriMesh, options: BindOptions) -> Result<Self> {
        Self::new_layered(garment, body, Vec::new(), options)
    }

    /// Bind `garment` over `layers` (open garment surfaces at rest, inner to outer, each
    /// oriented outward) on `body`: the rest repair keeps it outside the body and every
    /// layer; the distance map refers to the closest point of body and layers together.
    pub fn new_layered(
        garment: TriMesh,
        body: TriMesh,
        layers: Vec<TriMesh>,
        options: BindOptions,
    ) -> Result<Self> {
        Self::new_layered_from(garment, None, body, layers, options)
    }

    /// [`Binding::new_layered`] with the rest repair starting from `start` `(n, 3)` instead
    /// of the garment's own positions (a layer pressed under the one over it:
    /// [`crate::layer_yield`]). The garment's positions stay its rest shape, the one its
    /// stretch is measured against; an edge `start` shortened by more than the dress's
    /// default compression gets a working length that allows it (the cloth stays buckled).
    pub fn new_layered_from(
        garment: TriMesh,
        start: Option<Vec<DVec3>>,
        body: TriMesh,
        layers: Vec<TriMesh>,
        options: BindOptions,
    ) -> Result<Self> {
        check_options(&options)?;
        if let Some(s) = &start {
            if s.len() != garment.positions.len() {
                return Err(Error::Mismatch(format!(
                    "the start positions have {} vertices but the garment has {}",
                    s.len(),
                    garment.positions.len()
                )));
            }
            crate::mesh::validate_positions(s, "start positions")?;
        }
        let use_proxy = options.proxy_above > 0
            && garment.positions.len() > options.proxy_above
            && options.proxy_vertices < garment.positions.len()
            && layers.is_empty()
            && start.is_none();
        if use_proxy {
            return Self::new_with_proxy(garment, body, options);
        }
        let body = Surface::new(body);
        check_fitted(&garment, &body)?;
        let layers: Vec<Surface> = layers.into_iter().map(Surface::new).collect();
        let stacked = (!layers.is_empty()).then(|| Surface::new(stack(&body, &layers)));
        let col = Colliders::new(&body, &layers);
        let edges = unique_edges(&garment.faces);
        let rest_len = edge_lengths(&garment.positions, &edges);
        let springs = Springs {
            edges,
            rest: rest_len,
        };
        let adjacency = vertex_adjacency(garment.positions.len(), &springs.edges);
        let start = start.unwrap_or_else(|| garment.positions.clone());
        let working = Springs {
            edges: springs.edges.clone(),
            rest: buckled_lengths(&springs.rest, &edge_lengths(&start, &springs.edges)),
        };
        let (bound, repair) = if options.repair {
            repair_rest(col, &start, &working, &adjacency, &options)
        } else {
            (start, RepairReport::default())
        };
        let anchors = distance_map(stacked.as_ref().unwrap_or(&body), &bound, options.anchor);
        let sweep = crate::position_adjust::sweep_order(&working.edges, bound.len());
        let mut b = Self {
            body,
            layers,
            stacked,
            faces: garment.faces,
            rest: garment.positions,
            bound,
            sweep,
            working: working.clone(),
            springs,
            adjacency,
            anchors,
            facing: Vec::new(),
            repair,
            options,
            proxy: None,
        };
        if options.repair {
            // Once without the drape to fix the working lengths, once with it (the
            // default) so that dressing the rest pose is close to the identity.
            for steps in [0, crate::drape::DrapeOptions::default().steps] {
                b.settle(steps)?;
                let bound_len = edge_lengths(&b.bound, &b.springs.edges);
                for ((w, l), r) in b.working.rest.iter_mut().zip(bound_len).zip(&working.rest) {
                    *w = r.max(l);
                }
                b.facing = crate::untangle::facing(&b.bound, &b.faces, &b.anchor_normals());
            }
        } else {
            b.facing = crate::untangle::facing(&b.bound, &b.faces, &b.anchor_normals());
        }
        Ok(b)
    }

    /// Bind a large garment through its proxy: the proxy ([`proxy_mesh`]) is bound like any
    /// garment (rest repair, settle, distance map); the garment follows its rest repair
    /// through the wrap, is relaxed itself (`relax_iterations`) and is then kept outside the
    /// rest body by the wrapped garment's own recovery ([`Binding::recover_wrapped`]), the
    /// one every dress ends with, so that dressing the rest pose leaves it where it is bound.
    fn new_with_proxy(garment: TriMesh, body: TriMesh, options: BindOptions) -> Result<Self> {
        let proxy_options = BindOptions {
            proxy_above: 0,
            ..options
        };
        let pm = match proxy_mesh(&garment, options.proxy_vertices) {
            Ok(pm) if pm.vertices.len() <= MAX_PROXY_SHARE * options.proxy_vertices => pm,
            // A garment the simplifier cannot reduce (a soup of separate triangles, pieces
            // too small to collapse) is dressed itself: its proxy would cost as much.
            _ => return Self::new_layered_from(garment, None, body, Vec::new(), proxy_options),
        };
        let proxy = Self::new(pm.mesh.clone(), body.clone(), proxy_options)?;
        let mut surface = Surface::new(pm.mesh);
        let n = garment.positions.len();
        let edges = unique_edges(&garment.faces);
        let near = nearest_proxy_vertex(&garment.positions, &edges, &pm.vertices);
        let as_given = wrap_map(&surface, &garment.positions, &near);
        let mls_as_given = MlsWrap::new(&surface, &garment.positions, &as_given);
        surface.set_positions(&proxy.bound, "bound proxy")?;
        let start = if options.repair {
            mls_as_given.place(&surface, &as_given)
        } else {
            garment.positions.clone()
        };
        let body = Surface::new(body);
        let rest_len = edge_lengths(&garment.positions, &edges);
        let springs = Springs {
            edges,
            rest: rest_len,
        };
        let adjacency = vertex_adjacency(n, &springs.edges);
        let anchors = distance_map(&body, &start, options.anchor);
        let sweep = crate::position_adjust::sweep_order(&springs.edges, n);
        let mut b = Self {
            body,
            layers: Vec::new(),
            stacked: None,
            faces: garment.faces,
            rest: garment.positions,
            bound: start,
            sweep,
            working: springs.clone(),
            springs,
            adjacency,
            anchors,
            facing: Vec::new(),
            repair: RepairReport::default(),
            options,
            proxy: None,
        };
        let mut hints = b.first_hints();
        let before = Colliders::body(&b.body).hits(&b.rest, &mut hints, options.clearance);
        let tol = options.clearance * 1e-3;
        b.repair.inside_before = before.iter().filter(|h| h.distance < 0.0).count();
        b.repair.within_clearance_before = before
            .iter()
            .filter(|h| h.distance < options.clearance - tol)
            .count();
        b.repair.iterations = proxy.repair.iterations;
        if options.repair {
            let opt = crate::dress::DressOptions {
                clearance: options.clearance,
                threshold: options.threshold,
                ..Default::default()
            };
            let mut x = b.bound.clone();
            let mut hints = b.first_hints();
            let mut pinned = vec![false; n];
            let body = &b.body;
            // The rest fit relaxed as the wrapped garment itself (once per garment, so with the
            // rest fit's iterations): measured at 110k vertices, stretch p99 0.228 → 0.215
            // (run01) and 0.433 → 0.408 (fight02) in every dress after, bind 1.5 → 3.6 s.
            if options.relax_iterations > 0 {
                let it = options.relax_iterations;
                b.relax_wrapped(body, &mut x, &mut hints, &pinned, &opt, it, &mut None)?;
            }
            let (hits, _) = b.recover_wrapped(body, &mut x, &mut hints, &mut pinned, &opt);
            b.repair.inside_after = hits
                .iter()
                .zip(&pinned)
                .filter(|(h, &p)| !p && h.distance < 0.0)
                .count();
            b.bound = x;
            b.anchors = distance_map(&b.body, &b.bound, options.anchor);
            let bound_len = edge_lengths(&b.bound, &b.springs.edges);
            for (w, l) in b.working.rest.iter_mut().zip(bound_len) {
                *w = w.max(l);
            }
        }
        b.repair.record_moves(&b.bound, &b.rest);
        b.facing = crate::untangle::facing(&b.bound, &b.faces, &b.anchor_normals());
        let wrap = wrap_map(&surface, &b.bound, &near);
        let mls = MlsWrap::new(&surface, &b.bound, &wrap);
        let order = morton_order(&b.bound);
        b.proxy = Some(Box::new(Proxy {
            binding: proxy,
            vertices: pm.vertices,
            surface,
            wrap,
            mls,
            edges: edges_in_order(&b.working.edges, &order),
            order,
        }));
        Ok(b)
    }

    /// Over layers, a dress call keeps the body out exactly but may leave a few vertices
    /// behind an inner layer (measured: up to 10 of the female outer garment's at rest);
    /// the rest fit must have none, so push them out of every surface, a few times if a
    /// push lands behind another fold. Returns the vertices still inside.
    fn out_of_all(&self, x: &mut [DVec3], hints: &mut [u32]) -> usize {
        let col = Colliders::new(&self.body, &self.layers);
        let c = self.options.clearance;
        let mut pinned = vec![false; x.len()];
        let stay: Vec<DVec3> = x.to_vec();
        let keep = |i: usize| stay[i];
        let mut hits = Vec::new();
        for _ in 0..REST_LAYER_PUSHES {
            recover_vertices_in(col, x, hints, &mut pinned, c, &keep);
            hits = col.hits(x, hints, 0.0);
            if hits.iter().all(|h| h.distance >= 0.0) {
                break;
            }
        }
        hits.iter()
            .zip(&pinned)
            .filter(|(h, &p)| !p && h.distance < 0.0)
            .count()
    }

    /// Make the bound garment a fixed point of dressing at rest: run the adjustment and
    /// recovery rounds once on the rest body and bind again to the result, so dressing the
    /// rest pose changes nothing a person could see.
    fn settle(&mut self, drape_steps: usize) -> Result<()> {
        let opt = crate::dress::DressOptions {
            clearance: self.options.clearance,
            threshold: self.options.threshold,
            drape: crate::drape::DrapeOptions {
                steps: drape_steps,
                ..Default::default()
            },
            relax_iterations: self.options.relax_iterations,
            // Settled with the cusp smoothing, the repair compressed edges beyond the
            // compression bound (male_casualsuit01: 11, to 52–74% of their modelled
            // length), which position adjustment then pushed apart in every pose: dressing
            // the rest pose moved 31 vertices by up to 1.2 mm. Giving those edges shorter
            // working lengths instead fixed the rest but took male_casualsuit01 × fly01's
            // stretch max 3.1 → 8.2 (4 edges through the body); so the rest fit has none.
            cusp_steps: 0,
            ..Default::default()
        };
        let mut state = self.state();
        // The Chebyshev iterations here, not a dress's Anderson ones: converged further, the
        // relaxation spreads the repair's pushes over more of the garment as modelled
        // (male_casualsuit03: vertices moved p99 17.6 → 25.2 mm, largest 26.6 → 34.5 mm,
        // for a bound stretch p99 0.0128 → 0.0120); dressing the rest pose still moves the
        // garment settled so by under 0.01 mm.
        state.relax = Some(self.relax_model(Acceleration::Chebyshev(CHEBYSHEV_RHO))?);
        let rest_body = self.body.mesh.positions.clone();
        let rest_layers: Vec<Vec<DVec3>> = self
            .layers
            .iter()
            .map(|l| l.mesh.positions.clone())
            .collect();
        let rest_layers: Vec<&[DVec3]> = rest_layers.iter().map(|l| l.as_slice()).collect();
        let (mut out, _) = self.dress_layered(&rest_body, &rest_layers, &opt, &mut state, None)?;
        if !self.layers.is_empty() && out.report.inside > 0 {
            out.report.inside = self.out_of_all(&mut out.vertices, &mut state.hints);
        }
        self.repair.record_moves(&out.vertices, &self.rest);
        self.repair.inside_after = out.report.inside;
        self.bound = out.vertices;
        self.anchors = distance_map(
            self.stacked.as_ref().unwrap_or(&self.body),
            &self.bound,
            self.options.anchor,
        );
        Ok(())
    }

    /// The rest body normal at every anchor `(n, 3)`.
    fn anchor_normals(&self) -> Vec<DVec3> {
        self.anchors.iter().map(|a| a.normal).collect()
    }

    /// Number of garment vertices.
    pub fn len(&self) -> usize {
        self.rest.len()
    }

    /// True when the garment has no vertices (never, once built).
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
}

/// A proxy more than this many times `proxy_vertices` means the simplifier could not
/// reduce the garment (see `Binding::new_with_proxy`).
const MAX_PROXY_SHARE: usize = 2;

/// The smallest proxy accepted: under it a proxy cannot follow a body's limbs.
pub const MIN_PROXY_VERTICES: usize = 100;

fn check_options(o: &BindOptions) -> Result<()> {
    if !(o.clearance >= 0.0 && o.clearance < 0.1) {
        return Err(Error::InvalidOption(format!(
            "clearance must be in [0, 0.1) metres, got {}",
            o.clearance
        )));
    }
    if !(o.threshold > 0.0 && o.threshold < 1.0) {
        return Err(Error::InvalidOption(format!(
            "threshold must be in (0, 1), got {}",
            o.threshold
        )));
    }
    if o.proxy_above > 0 && o.proxy_vertices < MIN_PROXY_VERTICES {
        return Err(Error::InvalidOption(format!(
            "proxy_vertices must be at least {MIN_PROXY_VERTICES}, got {}",
            o.proxy_vertices
        )));
    }
    let most = crate::dress::MAX_PASSES;
    for (name, n) in [
        ("repair_iterations", o.repair_iterations),
        ("relax_iterations", o.relax_iterations),
    ] {
        if n > most {
            return Err(Error::InvalidOption(format!(
                "{name} must be at most {most}, got {n}"
            )));
        }
    }
    Ok(())
}

/// Garments at most this many times the rest body's size (bounding-box diagonals): a
/// garment given in centimetres on a body in metres is a hundred times it. There is no
/// lower bound: a button or a label may be its own piece of a mesh (`--split-pieces`).
/// Vertices no triangle uses are left out (strays in a file).
const MAX_SIZE: f64 = 3.0;
/// Most median distance of the garment's vertices from the rest body, as a share of the
/// body's bounding-box diagonal: beyond it the garment is not fitted on this body (another
/// frame or unit) and its distance map would be noise. The shared MakeHuman garments'
/// medians are 0.2–0.6% of it (4–12 mm), their sizes 0.74–0.86 times the body's.
const MAX_MEDIAN_DISTANCE: f64 = 0.25;

/// Refuse a garment that is not worn on `body` at rest: of another size (another unit) or
/// away from it (another frame); see [`MAX_SIZE`] and [`MAX_MEDIAN_DISTANCE`].
fn check_fitted(garment: &TriMesh, body: &Surface) -> Result<()> {
    if garment.faces.is_empty() || body.mesh.faces.is_empty() {
        return Ok(()); // refused by the mesh checks
    }
    let diagonal = |m: &TriMesh| {
        let (lo, hi) = m.faces.iter().flatten().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &v| {
                let q = m.positions[v as usize];
                (lo.min(q), hi.max(q))
            },
        );
        (hi - lo).length()
    };
    let (dg, db) = (diagonal(garment), diagonal(&body.mesh));
    let ratio = dg / db;
    if ratio > MAX_SIZE || ratio.is_nan() {
        return Err(Error::Mismatch(format!(
            "the garment is {ratio:.3}× the size of the rest body (bounding-box diagonals \
             {dg:.3} m and {db:.3} m): not fitted on this body (meshes in different units?)"
        )));
    }
    let mut d: Vec<f64> = garment
        .positions
        .par_iter()
        .map(|&p| body.bvh.closest_point(&body.mesh, p, None).sq_dist.sqrt())
        .collect();
    let mid = d.len() / 2;
    let (_, median, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    if *median > MAX_MEDIAN_DISTANCE * db {
        return Err(Error::Mismatch(format!(
            "the garment's vertices lie a median {:.3} m from the rest body, {:.0}% of the \
             body's size: not fitted on this body (another position or frame?)",
            *median,
            100.0 * *median / db
        )));
    }
    Ok(())
}

/// Validate a garment and a body for binding.
pub fn validate_pair(garment: &TriMesh, body: &TriMesh) -> Result<()> {
    validate(&garment.positions, &garment.faces, "garment")?;
    validate(&body.positions, &body.faces, "rest body")
}

/// The distance map of `x` on `body`.
pub fn distance_map(body: &Surface, x: &[DVec3], rule: AnchorRule) -> Vec<Anchor> {
    x.par_iter()
        .map(|&p| {
            let (tri, bary) = match rule {
                AnchorRule::Surface => {
                    let h = body.bvh.closest_point(&body.mesh, p, None);
                    (h.tri, h.bary)
                }
                AnchorRule::Vertex => {
                    let (v, t, _) = body.bvh.closest_vertex(&body.mesh, p);
                    let f = body.mesh.faces[t as usize];
                    let bary = [0, 1, 2].map(|k| if f[k] == v { 1.0 } else { 0.0 });
                    (t, bary)
                }
            };
            anchor_at(body, p, tri, bary)
        })
        .collect()
}

/// The distance-map entry of point `p` bound to the point at `bary` in triangle `tri`.
pub fn anchor_at(body: &Surface, p: DVec3, tri: u32, bary: [f64; 3]) -> Anchor {
    let q = body.point_at(tri, bary);
    let n = body.smooth_normal(tri, bary);
    let t = body.tangent(tri, n);
    let b = n.cross(t);
    let o = p - q;
    Anchor {
        tri,
        bary,
        local: DVec3::new(o.dot(t), o.dot(b), o.dot(n)),
        offset: o,
        normal: n,
    }
}

/// Push every vertex out of the rest body to the clearance, spreading each push over its
/// neighbourhood (Laplacian smoothing of the displacement field) so no cusp remains, then
/// hold the springs with position adjustment; repeat until every vertex is outside.
fn repair_rest(
    col: Colliders<'_>,
    x0: &[DVec3],
    springs: &Springs,
    adjacency: &(Vec<u32>, Vec<u32>),
    opt: &BindOptions,
) -> (Vec<DVec3>, RepairReport) {
    let n = x0.len();
    let mut x = x0.to_vec();
    let mut hints = vec![0u32; n * col.count()];
    let tol = opt.clearance * 1e-3;
    let mut report = RepairReport::default();
    let weight = vec![1.0; n];
    let pa = AdjustOptions {
        threshold: opt.threshold,
        compression: 0.3,
        max_passes: 20,
        ..Default::default()
    };
    for it in 0..opt.repair_iterations {
        let hits = col.hits(&x, &mut hints, opt.clearance);
        if it == 0 {
            report.inside_before = hits.iter().filter(|h| h.distance < 0.0).count();
            report.within_clearance_before = hits
                .iter()
                .filter(|h| h.distance < opt.clearance - tol)
                .count();
        }
        let mut pushed = 0;
        for (xi, h) in x.iter_mut().zip(&hits) {
            if h.distance < opt.clearance - tol {
                *xi = h.hit.point + h.normal * opt.clearance;
                pushed += 1;
            }
        }
        if !col.layers.is_empty() {
            let all = col.all_hits(&x, &mut hints);
            pushed += recover_layer_edges(
                col,
                &mut x,
                &springs.edges,
                &all,
                &vec![false; n],
                opt.clearance,
            );
        }
        report.iterations = it + 1;
        if pushed == 0 {
            break;
        }
        let last = it + 1 == opt.repair_iterations;
        if !last {
            smooth_displacement(&mut x, x0, adjacency, 2);
            position_adjust(&mut x, springs, &weight, &pa);
        }
    }
    let hits = col.hits(&x, &mut hints, 0.0);
    report.inside_after = hits.iter().filter(|h| h.distance < 0.0).count();
    report.record_moves(&x, x0);
    (x, report)
}

/// Working rest lengths `(e,)` of edges whose rest lengths are `rest` `(e,)` and whose
/// lengths at the start of the repair are `start` `(e,)`: the rest length, or where the
/// start is shorter than the dress's default compression allows, the length that allows it.
fn buckled_lengths(rest: &[f64], start: &[f64]) -> Vec<f64> {
    let keep = 1.0 - crate::dress::DressOptions::default().compression;
    rest.iter()
        .zip(start)
        .map(|(&r, &l)| if keep > 0.0 { r.min(l / keep) } else { r })
        .collect()
}

/// `steps` Jacobi steps of `D ← ½ D + ½ mean(D of neighbours)` on `D = x − x0`.
fn smooth_displacement(
    x: &mut [DVec3],
    x0: &[DVec3],
    adjacency: &(Vec<u32>, Vec<u32>),
    steps: usize,
) {
    let (off, nb) = adjacency;
    let mut d: Vec<DVec3> = x.iter().zip(x0).map(|(a, b)| *a - *b).collect();
    for _ in 0..steps {
        let next: Vec<DVec3> = (0..d.len())
            .map(|i| {
                let r = &nb[off[i] as usize..off[i + 1] as usize];
                if r.is_empty() {
                    return d[i];
                }
                let mean = r.iter().map(|&j| d[j as usize]).sum::<DVec3>() / r.len() as f64;
                d[i] * 0.5 + mean * 0.5
            })
            .collect();
        d = next;
    }
    for ((xi, x0i), di) in x.iter_mut().zip(x0).zip(d) {
        *xi = *x0i + di;
    }
}
