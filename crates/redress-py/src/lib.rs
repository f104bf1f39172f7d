//! Python bindings of redress-core (`redress._core`): extract arrays, check shapes, call
//! one core function with the GIL released, convert the result. Every core error becomes
//! `CoreError("<kind>: <message>")`, mapped to typed exceptions by `redress.errors`;
//! a panic is caught and reported the same way, never as a Rust panic.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use redress_core as core;
use redress_core::{DVec3, TriMesh};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};

/// A 1-D numpy array owned by Python.
type Arr1<'py, T> = Bound<'py, PyArray1<T>>;
/// A 2-D numpy array owned by Python.
type Arr2<'py, T> = Bound<'py, PyArray2<T>>;

create_exception!(
    _core,
    CoreError,
    PyException,
    "An error reported by the redress core."
);

fn err(e: core::Error) -> PyErr {
    CoreError::new_err(e.to_string())
}

fn opt_err(m: String) -> PyErr {
    CoreError::new_err(format!("invalid_option: {m}"))
}

/// Run `f` without the GIL, turning a panic into a `CoreError`.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> core::Result<T> + Send) -> PyResult<T> {
    py.allow_threads(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|p| {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
            CoreError::new_err(format!(
                "internal: {} (a defect of redress: please report it with the input)",
                msg.unwrap_or_else(|| "unexpected failure".into())
            ))
        })?
        .map_err(err)
}

fn points(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<DVec3>> {
    let s = a.shape();
    if s[1] != 3 {
        return Err(CoreError::new_err(format!(
            "invalid_mesh: {what} must have shape (n, 3), got ({}, {})",
            s[0], s[1]
        )));
    }
    let v = a.as_array();
    Ok((0..s[0])
        .map(|i| DVec3::new(v[[i, 0]], v[[i, 1]], v[[i, 2]]))
        .collect())
}

fn faces(a: &PyReadonlyArray2<'_, i64>, what: &str) -> PyResult<Vec<[u32; 3]>> {
    let s = a.shape();
    if s[1] != 3 {
        return Err(CoreError::new_err(format!(
            "invalid_mesh: {what} faces must have shape (m, 3), got ({}, {})",
            s[0], s[1]
        )));
    }
    let f = a.as_array();
    let mut out = Vec::with_capacity(s[0]);
    for t in 0..s[0] {
        let mut tri = [0u32; 3];
        for k in 0..3 {
            let i = f[[t, k]];
            if !(0..u32::MAX as i64).contains(&i) {
                return Err(CoreError::new_err(format!(
                    "invalid_mesh: {what} face {t} has an invalid index {i}"
                )));
            }
            tri[k] = i as u32;
        }
        out.push(tri);
    }
    Ok(out)
}

fn to_py<'py>(py: Python<'py>, v: &[DVec3]) -> PyResult<Arr2<'py, f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|p| p.to_array()).collect();
    flat.into_pyarray(py).reshape([v.len(), 3])
}

fn mesh(
    v: &PyReadonlyArray2<'_, f64>,
    f: &PyReadonlyArray2<'_, i64>,
    what: &str,
) -> PyResult<TriMesh> {
    TriMesh::new(points(v, what)?, faces(f, what)?, what).map_err(err)
}

/// What an option of type `T` must be, in words (for the wrong-type error).
fn expected<T>() -> &'static str {
    match std::any::type_name::<T>() {
        "usize" | "u32" | "u64" => "a whole number >= 0",
        "core::option::Option<usize>" => "a whole number >= 0 or None",
        "f64" | "f32" => "a number",
        "bool" => "true or false",
        "alloc::string::String" => "a string",
        "[f64; 3]" => "three numbers (x, y, z)",
        _ => "of another type",
    }
}

/// Read options from a dict, refusing unknown keys.
struct Opts<'a, 'py> {
    d: Option<&'a Bound<'py, PyDict>>,
    used: Vec<String>,
}

impl<'a, 'py> Opts<'a, 'py> {
    fn new(d: Option<&'a Bound<'py, PyDict>>) -> Self {
        Self {
            d,
            used: Vec::new(),
        }
    }
    fn get<T: for<'b> FromPyObject<'b>>(&mut self, key: &str, default: T) -> PyResult<T> {
        self.used.push(key.to_string());
        match self.d.map(|d| d.get_item(key)).transpose()?.flatten() {
            Some(v) if !v.is_none() => v.extract().map_err(|_| {
                let got = v.repr().map(|r| r.to_string()).unwrap_or_default();
                opt_err(format!(
                    "option {key} must be {}, got {got}",
                    expected::<T>()
                ))
            }),
            _ => Ok(default),
        }
    }
    fn finish(self) -> PyResult<()> {
        if let Some(d) = self.d {
            for k in d.keys() {
                let k: String = k.extract()?;
                if !self.used.contains(&k) {
                    return Err(opt_err(format!("unknown option {k:?}")));
                }
            }
        }
        Ok(())
    }
}

fn bind_options(o: Option<&Bound<'_, PyDict>>) -> PyResult<core::BindOptions> {
    let mut r = Opts::new(o);
    let d = core::BindOptions::default();
    let anchor: String = r.get("anchor", "surface".to_string())?;
    let anchor = match anchor.as_str() {
        "surface" => core::AnchorRule::Surface,
        "vertex" => core::AnchorRule::Vertex,
        a => {
            return Err(opt_err(format!(
                "anchor must be 'surface' or 'vertex', got {a:?}"
            )))
        }
    };
    let out = core::BindOptions {
        anchor,
        clearance: r.get("clearance", d.clearance)?,
        repair: r.get("repair", d.repair)?,
        repair_iterations: r.get("repair_iterations", d.repair_iterations)?,
        threshold: r.get("threshold", d.threshold)?,
        relax_iterations: r.get("relax_iterations", d.relax_iterations)?,
        proxy_above: r.get("proxy_above", d.proxy_above)?,
        proxy_vertices: r.get("proxy_vertices", d.proxy_vertices)?,
    };
    r.finish()?;
    Ok(out)
}

fn drape_options(r: &mut Opts<'_, '_>) -> PyResult<core::DrapeOptions> {
    let preset: String = r.get("fabric", "woven".to_string())?;
    let d = match preset.as_str() {
        "woven" => core::DrapeOptions::woven(),
        "stretchy" => core::DrapeOptions::stretchy(),
        p => {
            return Err(opt_err(format!(
                "fabric must be 'woven' or 'stretchy', got {p:?}"
            )))
        }
    };
    Ok(core::DrapeOptions {
        steps: r.get("drape_steps", d.steps)?,
        dt: r.get("dt", d.dt)?,
        density: r.get("density", d.density)?,
        stretch_stiffness: r.get("stretch_stiffness", d.stretch_stiffness)?,
        shear_stiffness: r.get("shear_stiffness", d.shear_stiffness)?,
        bend_stiffness: r.get("bend_stiffness", d.bend_stiffness)?,
        damping: r.get("damping", d.damping)?,
        gravity: r.get("gravity", d.gravity)?,
        friction: r.get("friction", d.friction)?,
        cg_iterations: r.get("cg_iterations", d.cg_iterations)?,
        cg_tolerance: r.get("cg_tolerance", d.cg_tolerance)?,
        strain_passes: r.get("strain_passes", d.strain_passes)?,
        compression: r.get("compression", d.compression)?,
        compression_stiffness: r.get("compression_stiffness", d.compression_stiffness)?,
    })
}

fn dress_options(o: Option<&Bound<'_, PyDict>>) -> PyResult<(core::DressOptions, usize)> {
    let mut r = Opts::new(o);
    let d = core::DressOptions::default();
    let rotation: String = r.get("rotation", "frame".to_string())?;
    let rotation = match rotation.as_str() {
        "frame" => core::RotationRule::Frame,
        "normal" => core::RotationRule::Normal,
        a => {
            return Err(opt_err(format!(
                "rotation must be 'frame' or 'normal', got {a:?}"
            )))
        }
    };
    let out = core::DressOptions {
        rotation,
        clearance: r.get("clearance", d.clearance)?,
        threshold: r.get("threshold", d.threshold)?,
        compression: r.get("compression", d.compression)?,
        untangle_iterations: r.get("untangle_iterations", d.untangle_iterations)?,
        adjust_passes: r.get("adjust_passes", d.adjust_passes)?,
        omega: r.get("omega", d.omega)?,
        rounds: r.get("rounds", d.rounds)?,
        edge_recovery: r.get("edge_recovery", d.edge_recovery)?,
        drape: drape_options(&mut r)?,
        relax_iterations: r.get("relax_iterations", d.relax_iterations)?,
        inertia: r.get("inertia", d.inertia)?,
        stretch_cap: r.get("stretch_cap", d.stretch_cap)?,
        cap_passes: r.get("cap_passes", d.cap_passes)?,
        cusp_steps: r.get("cusp_steps", d.cusp_steps)?,
        crossing_repair: r.get("crossing_repair", d.crossing_repair)?,
        wrap_relax_iterations: r.get("wrap_relax_iterations", d.wrap_relax_iterations)?,
    };
    let threads: usize = r.get("threads", 0usize)?;
    r.finish()?;
    let most = most_threads();
    if threads > most {
        // Each dress starts its own pool: a million threads hung the call.
        return Err(opt_err(format!(
            "threads must be at most {most} (0 = every core), got {threads}"
        )));
    }
    Ok((out, threads))
}

/// The most threads a call may ask for: four per core, and at least 64 (more than the
/// cores never speeds a dress up; each thread costs a stack and a start).
fn most_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (4 * cores).max(64)
}

/// Thread pools kept for reuse, by thread count. Starting a pool per call (as before) cost
/// its start outside the dress and fresh threads inside it, paid again by every frame of a
/// sequence: female_sportsuit01 × run01 with the paper's steps on 2 cores, median wall time
/// of 40 calls, old and new interleaved twice: `threads=2` 10.70 / 10.86 → 9.94 / 9.91 ms,
/// `threads=16` 11.45 / 10.98 → 10.45 / 10.56 ms, `threads=1` 15.16 / 15.04 → 14.86 /
/// 14.93 ms. A process asks for a handful of counts; past [`KEPT_POOLS`] a pool is started
/// for the call and dropped after it.
static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());

/// Most thread pools [`POOLS`] keeps.
const KEPT_POOLS: usize = 8;

/// A pool of `threads` threads, kept in [`POOLS`] while there is room.
fn pool(threads: usize) -> core::Result<Arc<rayon::ThreadPool>> {
    let mut kept = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = kept.iter().find(|(n, _)| *n == threads) {
        return Ok(Arc::clone(p));
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Arc::new)
        .map_err(|e| core::Error::InvalidOption(format!("cannot start {threads} threads: {e}")))?;
    if kept.len() < KEPT_POOLS {
        kept.push((threads, Arc::clone(&p)));
    }
    Ok(p)
}

/// Run `f` on `threads` threads (0 = all cores).
fn with_threads<T: Send>(
    threads: usize,
    f: impl FnOnce() -> core::Result<T> + Send,
) -> core::Result<T> {
    if threads == 0 {
        return f();
    }
    pool(threads)?.install(f)
}

/// A garment bound to a rest body (see `redress.Binding`, which wraps this).
#[pyclass(module = "redress._core")]
struct Binding {
    inner: core::Binding,
    state: Mutex<core::DressState>,
}

fn report_dict<'py>(py: Python<'py>, out: &core::DressOutput) -> PyResult<Bound<'py, PyDict>> {
    let r = &out.report;
    let d = PyDict::new(py);
    d.set_item("inside", r.inside)?;
    d.set_item("inside_body", r.inside_body)?;
    d.set_item("crossing_layer_edges", r.crossing_layer_edges)?;
    d.set_item("pinched", r.pinched)?;
    d.set_item("stretch_p99", r.stretch_p99)?;
    d.set_item("stretch_max", r.stretch_max)?;
    d.set_item("adjust_residual", r.adjust_residual)?;
    d.set_item("adjust_passes", r.adjust_passes)?;
    d.set_item("rounds", r.rounds)?;
    d.set_item("recovered_vertices", r.recovered_vertices)?;
    d.set_item("recovered_edges", r.recovered_edges)?;
    d.set_item(
        "min_distance",
        if r.min_distance.is_finite() {
            r.min_distance
        } else {
            0.0
        },
    )?;
    d.set_item("drape_steps", r.drape.steps)?;
    d.set_item("cg_iterations", r.drape.cg_iterations.clone())?;
    d.set_item("cg_residuals", r.drape.cg_residuals.clone())?;
    d.set_item("drape_contacts", r.drape.contacts.clone())?;
    d.set_item("drape_step_ms", r.drape.step_ms.clone())?;
    d.set_item("relax_iterations", r.relax.iterations)?;
    d.set_item("relax_cg_iterations", r.relax.cg_iterations)?;
    d.set_item("relax_cg_residual", r.relax.cg_residual)?;
    d.set_item("relax_restarts", r.relax.restarts)?;
    d.set_item("cusp_moves", r.cusp_moves)?;
    d.set_item("repair_moves", r.repair_moves)?;
    Ok(d)
}

#[pymethods]
impl Binding {
    /// Bind garment `(n, 3)` float64 / `(m, 3)` int64 to the rest body `(nb, 3)` / `(mb, 3)`.
    #[new]
    /// `layers`: garments worn underneath at rest, inner to outer, as `(vertices (n_k, 3),
    /// faces (m_k, 3))` (their bound positions), each oriented outward.
    /// `start`: positions `(n, 3)` the rest repair starts from (default: the garment's own).
    #[pyo3(signature = (garment_vertices, garment_faces, body_vertices, body_faces, options=None, layers=None, start=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        garment_vertices: PyReadonlyArray2<'_, f64>,
        garment_faces: PyReadonlyArray2<'_, i64>,
        body_vertices: PyReadonlyArray2<'_, f64>,
        body_faces: PyReadonlyArray2<'_, i64>,
        options: Option<&Bound<'_, PyDict>>,
        layers: Option<Vec<(PyReadonlyArray2<'_, f64>, PyReadonlyArray2<'_, i64>)>>,
        start: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<Self> {
        let g = mesh(&garment_vertices, &garment_faces, "garment")?;
        let start = start.map(|s| points(&s, "start positions")).transpose()?;
        let b = mesh(&body_vertices, &body_faces, "rest body")?;
        let mut ls = Vec::new();
        for (k, (v, f)) in layers.iter().flatten().enumerate() {
            ls.push(mesh(v, f, &format!("layer {k}"))?);
        }
        let opt = bind_options(options)?;
        let inner = run(py, move || {
            core::Binding::new_layered_from(g, start, b, ls, opt)
        })?;
        let state = Mutex::new(inner.state());
        Ok(Self { inner, state })
    }

    /// The garment after the rest repair `(n, 3)` float64, metres.
    #[getter]
    fn bound_vertices<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py, f64>> {
        to_py(py, &self.inner.bound)
    }

    /// Unique garment edges `(e, 2)` int64.
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py, i64>> {
        let flat: Vec<i64> = self
            .inner
            .springs
            .edges
            .iter()
            .flat_map(|e| [e[0] as i64, e[1] as i64])
            .collect();
        flat.into_pyarray(py)
            .reshape([self.inner.springs.edges.len(), 2])
    }

    /// Distance map: body triangle `(n,)`, barycentric `(n, 3)`, local offset `(n, 3)`.
    #[getter]
    fn anchors<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Arr1<'py, i64>, Arr2<'py, f64>, Arr2<'py, f64>)> {
        let a = &self.inner.anchors;
        let tri: Vec<i64> = a.iter().map(|x| x.tri as i64).collect();
        let bary: Vec<DVec3> = a.iter().map(|x| DVec3::from_array(x.bary)).collect();
        let local: Vec<DVec3> = a.iter().map(|x| x.local).collect();
        Ok((tri.into_pyarray(py), to_py(py, &bary)?, to_py(py, &local)?))
    }

    /// What the rest repair did, as a dict.
    #[getter]
    fn repair_report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.inner.repair;
        let d = PyDict::new(py);
        d.set_item("inside_before", r.inside_before)?;
        d.set_item("within_clearance_before", r.within_clearance_before)?;
        d.set_item("inside_after", r.inside_after)?;
        d.set_item("moved", r.moved)?;
        d.set_item("mean_move", r.mean_move)?;
        d.set_item("max_move", r.max_move)?;
        d.set_item("iterations", r.iterations)?;
        Ok(d)
    }

    /// Vertices of the proxy the garment is dressed through (0: dressed itself).
    #[getter]
    fn proxy_vertex_count(&self) -> usize {
        self.inner.proxy.as_ref().map_or(0, |p| p.vertices.len())
    }

    /// The proxy: garment vertex of each proxy vertex `(p,)` int64 and its triangles
    /// `(q, 3)` int64 over them; `None` without a proxy.
    #[getter]
    fn proxy<'py>(&self, py: Python<'py>) -> PyResult<Option<(Arr1<'py, i64>, Arr2<'py, i64>)>> {
        let Some(p) = self.inner.proxy.as_ref() else {
            return Ok(None);
        };
        let ids: Vec<i64> = p.vertices.iter().map(|&i| i as i64).collect();
        let flat: Vec<i64> = p
            .surface
            .mesh
            .faces
            .iter()
            .flat_map(|f| f.map(|i| i as i64))
            .collect();
        let faces = flat
            .into_pyarray(py)
            .reshape([p.surface.mesh.faces.len(), 3])?;
        Ok(Some((ids.into_pyarray(py), faces)))
    }

    /// Number of layers the garment was bound over.
    #[getter]
    fn layer_count(&self) -> usize {
        self.inner.layers.len()
    }

    /// Number of body vertices the binding expects in a pose.
    #[getter]
    fn body_vertex_count(&self) -> usize {
        self.inner.body.mesh.positions.len()
    }

    /// Dress posed body `(nb, 3)`. With `warm` = (vertices, conformed, velocities) of the
    /// previous frame, start from it. `layers`: the layers under the garment dressed on the
    /// same pose, `(n_k, 3)` each, inner to outer. Returns a dict of arrays and figures.
    #[pyo3(signature = (body_vertices, options=None, warm=None, layers=None))]
    fn dress<'py>(
        &self,
        py: Python<'py>,
        body_vertices: PyReadonlyArray2<'py, f64>,
        options: Option<&Bound<'py, PyDict>>,
        warm: Option<(
            PyReadonlyArray2<'py, f64>,
            PyReadonlyArray2<'py, f64>,
            PyReadonlyArray2<'py, f64>,
        )>,
        layers: Option<Vec<PyReadonlyArray2<'py, f64>>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let posed = points(&body_vertices, "posed body")?;
        let mut ls = Vec::new();
        for (k, v) in layers.iter().flatten().enumerate() {
            ls.push(points(v, &format!("posed layer {k}"))?);
        }
        let (opt, threads) = dress_options(options)?;
        let warm = match warm {
            Some((v, c, u)) => Some((
                points(&v, "warm vertices")?,
                points(&c, "warm conformed")?,
                points(&u, "warm velocities")?,
            )),
            None => None,
        };
        let inner = &self.inner;
        let state = &self.state;
        let (out, conformed) = run(py, move || {
            with_threads(threads, || {
                let mut st = state
                    .lock()
                    .map_err(|_| core::Error::InvalidOption("binding state poisoned".into()))?;
                let w = warm.as_ref().map(|(v, c, u)| core::WarmStart {
                    vertices: v,
                    conformed: c,
                    velocities: u,
                });
                let ls: Vec<&[DVec3]> = ls.iter().map(|l| l.as_slice()).collect();
                inner.dress_layered(&posed, &ls, &opt, &mut st, w)
            })
        })?;
        output_dict(py, &out, &conformed)
    }

    /// Dress every pose of `bodies` `(k, nb, 3)` cold, in parallel over the poses (see
    /// `Binding::dress_batch` in the core). Returns one dict per pose, as `dress`.
    #[pyo3(signature = (bodies, options=None))]
    fn dress_batch<'py>(
        &self,
        py: Python<'py>,
        bodies: PyReadonlyArray3<'py, f64>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let s = bodies.shape();
        if s[2] != 3 {
            return Err(CoreError::new_err(format!(
                "invalid_mesh: posed bodies must have shape (k, nb, 3), got ({}, {}, {})",
                s[0], s[1], s[2]
            )));
        }
        let a = bodies.as_array();
        let poses: Vec<Vec<DVec3>> = (0..s[0])
            .map(|k| {
                (0..s[1])
                    .map(|i| DVec3::new(a[[k, i, 0]], a[[k, i, 1]], a[[k, i, 2]]))
                    .collect()
            })
            .collect();
        let (opt, threads) = dress_options(options)?;
        let inner = &self.inner;
        let outs = run(py, move || {
            with_threads(threads, || {
                let refs: Vec<&[DVec3]> = poses.iter().map(|p| p.as_slice()).collect();
                inner.dress_batch(&refs, &opt)
            })
        })?;
        outs.iter()
            .map(|(out, conformed)| output_dict(py, out, conformed))
            .collect()
    }
}

/// One dress's output as the dict `Binding.dress` returns.
fn output_dict<'py>(
    py: Python<'py>,
    out: &core::DressOutput,
    conformed: &[DVec3],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("vertices", to_py(py, &out.vertices)?)?;
    d.set_item("velocities", to_py(py, &out.velocities)?)?;
    d.set_item("conformed", to_py(py, conformed)?)?;
    d.set_item("pinched", out.pinched.clone().into_pyarray(py))?;
    let t = PyDict::new(py);
    for (k, v) in &out.timings_ms {
        t.set_item(*k, *v)?;
    }
    d.set_item("timings_ms", t)?;
    d.set_item("report", report_dict(py, out)?)?;
    Ok(d)
}

/// Signed distance from `points` `(p, 3)` to a closed mesh: `(distance (p,), triangle (p,),
/// closest (p, 3))`, negative inside (pseudo-normal sign).
#[pyfunction]
fn signed_distance<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces_: PyReadonlyArray2<'py, i64>,
    query: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Arr1<'py, f64>, Arr1<'py, i64>, Arr2<'py, f64>)> {
    let m = mesh(&vertices, &faces_, "mesh")?;
    let q = points(&query, "points")?;
    let hits = run(py, move || {
        core::mesh::validate_positions(&q, "points")?;
        let s = core::surface::Surface::new(m);
        let mut hints = vec![0u32; q.len()];
        Ok(core::recover::signed_hits(&s, &q, &mut hints))
    })?;
    let d: Vec<f64> = hits.iter().map(|h| h.distance).collect();
    let t: Vec<i64> = hits.iter().map(|h| h.hit.tri as i64).collect();
    let c: Vec<DVec3> = hits.iter().map(|h| h.hit.point).collect();
    Ok((d.into_pyarray(py), t.into_pyarray(py), to_py(py, &c)?))
}

/// Refuse `posed` `(n, 3)`, positions of the rest body's triangles, that are the rest
/// body's mirror image (the core's rule, for the paths that do not dress: a report).
#[pyfunction]
fn check_handedness(
    py: Python<'_>,
    vertices: PyReadonlyArray2<'_, f64>,
    faces_: PyReadonlyArray2<'_, i64>,
    posed: PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<()> {
    let m = mesh(&vertices, &faces_, "rest body")?;
    let p = points(&posed, what)?;
    if p.len() != m.positions.len() {
        return Err(err(core::Error::Mismatch(format!(
            "{what} has {} vertices but the rest body has {}",
            p.len(),
            m.positions.len()
        ))));
    }
    let what = what.to_string();
    run(py, move || core::mesh::check_handedness(&m, &p, &what))
}

/// Generalized winding number of a mesh at `points` `(p, 3)` → `(p,)`.
#[pyfunction]
fn winding_number<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces_: PyReadonlyArray2<'py, i64>,
    query: PyReadonlyArray2<'py, f64>,
) -> PyResult<Arr1<'py, f64>> {
    let m = mesh(&vertices, &faces_, "mesh")?;
    let q = points(&query, "points")?;
    let w = run(py, move || {
        Ok(core::winding_number::winding_numbers(&m, &q))
    })?;
    Ok(w.into_pyarray(py))
}

/// Whether each segment `a[k] → b[k]` `(k, 3)` crosses a triangle of the mesh → `(k,)` bool.
#[pyfunction]
fn segments_cross<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces_: PyReadonlyArray2<'py, i64>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
) -> PyResult<Arr1<'py, bool>> {
    let m = mesh(&vertices, &faces_, "mesh")?;
    let (a, b) = (points(&a, "segment starts")?, points(&b, "segment ends")?);
    if a.len() != b.len() {
        return Err(CoreError::new_err(
            "mismatch: segment starts and ends differ in count",
        ));
    }
    let out = run(py, move || {
        use rayon::prelude::*;
        let bvh = core::bvh::Bvh::build(&m);
        Ok(a.par_iter()
            .zip(b.par_iter())
            .map_init(Vec::new, |buf, (p, q)| {
                bvh.segment_hits(&m, *p, *q, buf);
                !buf.is_empty()
            })
            .collect::<Vec<bool>>())
    })?;
    Ok(out.into_pyarray(py))
}

/// An inner garment layer `(inner_vertices (n, 3), inner_faces)` pressed under the outer
/// layer `(outer_vertices, outer_faces)` (faces wound away from the body) and kept
/// outside the closed body, metres (see `redress_core::layer_yield`). Returns `(x (n, 3),
/// dict)` with `pressed`, `above_after`, `max_move`, `iterations`.
#[pyfunction]
#[pyo3(signature = (inner_vertices, inner_faces, outer_vertices, outer_faces, body_vertices, body_faces, layer_clearance=0.001, body_clearance=0.002))]
#[allow(clippy::too_many_arguments)]
fn layer_yield<'py>(
    py: Python<'py>,
    inner_vertices: PyReadonlyArray2<'py, f64>,
    inner_faces: PyReadonlyArray2<'py, i64>,
    outer_vertices: PyReadonlyArray2<'py, f64>,
    outer_faces: PyReadonlyArray2<'py, i64>,
    body_vertices: PyReadonlyArray2<'py, f64>,
    body_faces: PyReadonlyArray2<'py, i64>,
    layer_clearance: f64,
    body_clearance: f64,
) -> PyResult<(Arr2<'py, f64>, Bound<'py, PyDict>)> {
    let inner = mesh(&inner_vertices, &inner_faces, "inner layer")?;
    let outer = mesh(&outer_vertices, &outer_faces, "outer layer")?;
    let body = mesh(&body_vertices, &body_faces, "body")?;
    let (x, rep) = run(py, move || {
        let edges = core::mesh::unique_edges(&inner.faces);
        let rest = core::mesh::edge_lengths(&inner.positions, &edges);
        let springs = core::position_adjust::Springs { edges, rest };
        let opt = core::layer_yield::YieldOptions {
            layer_clearance,
            body_clearance,
            ..Default::default()
        };
        core::layer_yield::layer_yield(
            &inner.positions,
            &springs,
            &core::surface::Surface::new(outer),
            &core::surface::Surface::new(body),
            &opt,
        )
    })?;
    let d = PyDict::new(py);
    d.set_item("pressed", rep.pressed)?;
    d.set_item("above_after", rep.above_after)?;
    d.set_item("max_move", rep.max_move)?;
    d.set_item("iterations", rep.iterations)?;
    Ok((to_py(py, &x)?, d))
}

/// Provot position adjustment of `x` `(n, 3)` on `edges` `(e, 2)` with `rest` `(e,)`
/// lengths; `weight` `(n,)` (0 = pinned). Returns `(x, dict)`.
#[pyfunction]
#[pyo3(signature = (x, edges, rest, weight, threshold=0.01, max_passes=200, omega=1.5))]
#[allow(clippy::too_many_arguments)]
fn position_adjust<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    edges: PyReadonlyArray2<'py, i64>,
    rest: PyReadonlyArray1<'py, f64>,
    weight: PyReadonlyArray1<'py, f64>,
    threshold: f64,
    max_passes: usize,
    omega: f64,
) -> PyResult<(Arr2<'py, f64>, Bound<'py, PyDict>)> {
    let mut p = points(&x, "positions")?;
    let n = p.len();
    let e = edges.as_array();
    if e.shape()[1] != 2 {
        return Err(CoreError::new_err(
            "invalid_mesh: edges must have shape (e, 2)",
        ));
    }
    let mut list = Vec::with_capacity(e.shape()[0]);
    for k in 0..e.shape()[0] {
        let (i, j) = (e[[k, 0]], e[[k, 1]]);
        if i < 0 || j < 0 || i as usize >= n || j as usize >= n {
            return Err(CoreError::new_err(format!(
                "invalid_mesh: edge {k} indexes past the {n} vertices"
            )));
        }
        list.push([i as u32, j as u32]);
    }
    let rest = rest.as_array().to_vec();
    let w = weight.as_array().to_vec();
    if rest.len() != list.len() || w.len() != n {
        return Err(CoreError::new_err(
            "mismatch: rest lengths must be (e,) and weights (n,)",
        ));
    }
    if rest.iter().any(|&l| !(l > 0.0 && l.is_finite())) {
        return Err(CoreError::new_err(
            "invalid_mesh: rest lengths must be positive and finite",
        ));
    }
    if threshold <= 0.0 || threshold >= 1.0 || threshold.is_nan() || !(1.0..2.0).contains(&omega) {
        return Err(opt_err(
            "threshold must be in (0, 1) and omega in [1, 2)".into(),
        ));
    }
    if max_passes > core::dress::MAX_PASSES {
        return Err(opt_err(format!(
            "max_passes must be at most {}, got {max_passes}",
            core::dress::MAX_PASSES
        )));
    }
    let rep = run(py, || {
        core::mesh::validate_positions(&p, "positions")?;
        let springs = core::position_adjust::Springs { edges: list, rest };
        let opt = core::position_adjust::AdjustOptions {
            threshold,
            compression: threshold,
            max_passes,
            omega,
            tolerance: 1e-4,
            stop_on_stall: false,
        };
        Ok(core::position_adjust::position_adjust(
            &mut p, &springs, &w, &opt,
        ))
    })?;
    let d = PyDict::new(py);
    d.set_item("passes", rep.passes)?;
    d.set_item("residual", rep.residual)?;
    d.set_item("violations", rep.violations)?;
    Ok((to_py(py, &p)?, d))
}

/// Drape a garment state against a body. `rest` `(n, 3)` with `faces` `(m, 3)` defines the
/// springs; `x`, `v` `(n, 3)` are positions and velocities; `pinned` `(n,)` bool. Returns
/// `(x, v, dict)`.
#[pyfunction]
#[pyo3(signature = (rest, faces_, x, v, body_vertices, body_faces, pinned, options=None))]
#[allow(clippy::too_many_arguments)]
fn drape<'py>(
    py: Python<'py>,
    rest: PyReadonlyArray2<'py, f64>,
    faces_: PyReadonlyArray2<'py, i64>,
    x: PyReadonlyArray2<'py, f64>,
    v: PyReadonlyArray2<'py, f64>,
    body_vertices: PyReadonlyArray2<'py, f64>,
    body_faces: PyReadonlyArray2<'py, i64>,
    pinned: PyReadonlyArray1<'py, bool>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Arr2<'py, f64>, Arr2<'py, f64>, Bound<'py, PyDict>)> {
    let g = mesh(&rest, &faces_, "garment")?;
    let body = mesh(&body_vertices, &body_faces, "body")?;
    let mut px = points(&x, "positions")?;
    let mut pv = points(&v, "velocities")?;
    let pin = pinned.as_array().to_vec();
    let n = g.positions.len();
    if px.len() != n || pv.len() != n || pin.len() != n {
        return Err(CoreError::new_err(format!(
            "mismatch: positions, velocities and pinned must all have {n} rows"
        )));
    }
    let mut r = Opts::new(options);
    let opt = drape_options(&mut r)?;
    let clearance: f64 = r.get("clearance", 0.002)?;
    let threshold: f64 = r.get("threshold", 0.01)?;
    r.finish()?;
    let rep = run(py, || {
        opt.check()?;
        core::mesh::validate_positions(&px, "positions")?;
        core::mesh::validate_positions(&pv, "velocities")?;
        let edges = core::mesh::unique_edges(&g.faces);
        let springs = core::position_adjust::Springs {
            rest: core::mesh::edge_lengths(&g.positions, &edges),
            edges,
        };
        let mut model = core::drape::DrapeModel::new(&g.positions, &g.faces, &springs);
        let surface = core::surface::Surface::new(body);
        let mut hints = vec![0u32; n];
        Ok(core::drape::drape(
            &mut model, &surface, &mut px, &mut pv, &mut hints, &pin, clearance, threshold, &opt,
        ))
    })?;
    let d = PyDict::new(py);
    d.set_item("steps", rep.steps)?;
    d.set_item("cg_iterations", rep.cg_iterations)?;
    d.set_item("cg_residuals", rep.cg_residuals)?;
    d.set_item("contacts", rep.contacts)?;
    d.set_item("step_ms", rep.step_ms)?;
    Ok((to_py(py, &px)?, to_py(py, &pv)?, d))
}

/// The native module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // A panic is caught by `run` and raised with its message; the default hook would also
    // print it, with a backtrace, on the user's terminal (this library's std only).
    std::panic::set_hook(Box::new(|_| {}));
    m.add("CoreError", m.py().get_type::<CoreError>())?;
    m.add("PROXY_ABOVE", core::bind::PROXY_ABOVE)?;
    m.add("PROXY_VERTICES", core::bind::PROXY_VERTICES)?;
    m.add_class::<Binding>()?;
    m.add_function(wrap_pyfunction!(signed_distance, m)?)?;
    m.add_function(wrap_pyfunction!(check_handedness, m)?)?;
    m.add_function(wrap_pyfunction!(winding_number, m)?)?;
    m.add_function(wrap_pyfunction!(segments_cross, m)?)?;
    m.add_function(wrap_pyfunction!(position_adjust, m)?)?;
    m.add_function(wrap_pyfunction!(drape, m)?)?;
    m.add_function(wrap_pyfunction!(layer_yield, m)?)?;
    Ok(())
}
