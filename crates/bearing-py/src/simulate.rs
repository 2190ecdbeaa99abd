//! `bearingrs._core.simulate` and the scenario it is built from.

use crate::convert::{flat1, flat2, matrix, shaped2, to_py2, trajectory_dict};
use crate::errors::{guard, internal_error, run, to_pyerr};
use crate::formation::PyFormation;
use crate::leader::PyLeaderSystem;
use crate::models::PyModel;
use crate::watching::watched;
use bearing_core::analysis::certificate::Certificate;
use bearing_core::engine::dense_run::Method;
use bearing_core::engine::ensemble::{simulate_ensemble, Keep};
use bearing_core::engine::prepared::Prepared;
use bearing_core::engine::simulate::V2Along;
use bearing_core::engine::watch::simulate_dense_watched;
use bearing_core::generators::LatticeLeaders;
use bearing_core::paper::models::FollowerModels;
use bearing_core::paper::scenario::{InitialObserver, InitialParameters, InitialVelocity};
use bearing_core::{Controller, CoreError, Initial, Scenario, SimOptions};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Which of two initial quantities a tagged choice gives: `Ok(true)` for `names.0`,
/// `Ok(false)` for `names.1`. That at most one is given is `Initial`'s rule (Python), which
/// hands over one tagged value; a tag outside the two is refused.
fn which(tag: &str, names: (&str, &str)) -> bearing_core::Result<bool> {
    if tag == names.0 || tag == names.1 {
        Ok(tag == names.0)
    } else {
        Err(CoreError::invalid(
            "initial",
            format!("{tag:?}; expected {:?} or {:?}", names.0, names.1),
        ))
    }
}

/// The initial state from its Python-side parts (arrays checked for shape by the scenario);
/// parts left out take the defaults of `Initial`: `s(0) = 0`, `eta_tilde(0) = 0`,
/// `theta_hat(0) = 0` (`n_params(i)` values for follower `i`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn initial_from(
    nf: usize,
    d: usize,
    w: usize,
    n_params: &dyn Fn(usize) -> usize,
    leader_positions: &PyReadonlyArray2<'_, f64>,
    follower_positions: &PyReadonlyArray2<'_, f64>,
    velocity: Option<&(String, PyReadonlyArray2<'_, f64>)>,
    observer: Option<&(String, PyReadonlyArray2<'_, f64>)>,
    parameters: Option<&(String, Vec<PyReadonlyArray1<'_, f64>>)>,
) -> bearing_core::Result<Initial> {
    let velocity = match velocity {
        Some((tag, v)) if which(tag, ("follower_velocities", "s"))? => {
            InitialVelocity::Velocities(flat2(v).0)
        }
        Some((_, v)) => InitialVelocity::Sliding(flat2(v).0),
        None => InitialVelocity::Sliding(vec![0.0; nf * d]),
    };
    let observer = match observer {
        Some((tag, v)) if which(tag, ("eta_hat", "eta_tilde"))? => {
            InitialObserver::EtaHat(flat2(v).0)
        }
        Some((_, v)) => InitialObserver::EtaTilde(flat2(v).0),
        None => InitialObserver::EtaTilde(vec![0.0; nf * w]),
    };
    let to_vecs = |v: &Vec<PyReadonlyArray1<'_, f64>>| v.iter().map(flat1).collect::<Vec<_>>();
    let parameters = match parameters {
        Some((tag, v)) if which(tag, ("theta_hat", "theta_tilde"))? => {
            InitialParameters::ThetaHat(to_vecs(v))
        }
        Some((_, v)) => InitialParameters::ThetaTilde(to_vecs(v)),
        None => InitialParameters::ThetaHat((0..nf).map(|i| vec![0.0; n_params(i)]).collect()),
    };
    Ok(Initial {
        leader_positions: flat2(leader_positions).0,
        follower_positions: flat2(follower_positions).0,
        velocity,
        observer,
        parameters,
    })
}

/// Builds and checks the core scenario from Python-side parts.
#[allow(clippy::too_many_arguments)]
pub(crate) fn build(
    formation: &PyFormation,
    leader: &PyLeaderSystem,
    models: &[PyRef<'_, PyModel>],
    observer_gain: f64,
    k_s: &[PyReadonlyArray2<'_, f64>],
    k_theta: &[PyReadonlyArray2<'_, f64>],
    leader_positions: &PyReadonlyArray2<'_, f64>,
    follower_positions: &PyReadonlyArray2<'_, f64>,
    velocity: Option<&(String, PyReadonlyArray2<'_, f64>)>,
    observer: Option<&(String, PyReadonlyArray2<'_, f64>)>,
    parameters: Option<&(String, Vec<PyReadonlyArray1<'_, f64>>)>,
) -> bearing_core::Result<Scenario> {
    let fm = formation.inner.clone();
    let nf = fm.n_followers();
    let (w, d) = (leader.inner.w(), fm.dim());
    let controller = Controller::new(
        observer_gain,
        k_s.iter().map(matrix).collect(),
        k_theta.iter().map(matrix).collect(),
    )?;
    let initial = initial_from(
        nf,
        d,
        w,
        &|i| models[i.min(models.len() - 1)].inner.n_params_(),
        leader_positions,
        follower_positions,
        velocity,
        observer,
        parameters,
    )?;
    Scenario::new(
        fm,
        leader.inner.clone(),
        follower_models(models, nf),
        controller,
        initial,
    )
}

/// The followers' models from Python: one model for several followers crosses once and is
/// stored once, shared.
pub(crate) fn follower_models(models: &[PyRef<'_, PyModel>], nf: usize) -> FollowerModels {
    if models.len() == 1 {
        FollowerModels::shared(models[0].inner.clone(), nf)
    } else {
        FollowerModels::each(models.iter().map(|m| m.inner.clone()).collect())
    }
}

pub(crate) trait NParams {
    fn n_params_(&self) -> usize;
}
impl NParams for bearing_core::Model {
    fn n_params_(&self) -> usize {
        bearing_core::ElModel::n_params(self)
    }
}

/// A checked scenario held by the core: built once from the Python-side parts, then
/// simulated, checked and certified without re-validating.
#[pyclass(frozen, name = "Scenario", module = "bearingrs._core")]
pub struct PyScenario {
    pub inner: Scenario,
    /// The runs' shared set-up, made by the first run (the scenario never changes).
    prepared: OnceLock<Arc<Prepared>>,
    /// Proposition 1 at `gamma = 0`, made by the first `certificate` call: every later one,
    /// at any `gamma`, is read off it ([`Certificate::at`]).
    certificate: OnceLock<Certificate>,
}

impl PyScenario {
    /// The set-up of this scenario's runs, computed on first use with the GIL released.
    pub(crate) fn prepared(&self, py: Python<'_>) -> PyResult<Arc<Prepared>> {
        if let Some(p) = self.prepared.get() {
            return Ok(p.clone());
        }
        let sc = &self.inner;
        let made = Arc::new(run(py, || Prepared::new(sc))?);
        // two threads preparing at once both succeed; the first one set is kept
        Ok(self.prepared.get_or_init(|| made).clone())
    }
}

/// The run options of a Python call (`simulate`, `simulate_ensemble`); `diagnostics` is
/// the core's choice of when to evaluate `V2`.
fn run_options(
    py: Python<'_>,
    t_final: f64,
    dt: f64,
    sample_every: i64,
    max_output_bytes: Option<usize>,
    diagnostics: Option<bool>,
) -> PyResult<SimOptions> {
    if sample_every < 1 {
        return Err(to_pyerr(
            py,
            CoreError::invalid("sample_every", format!("{sample_every}; expected >= 1")),
        ));
    }
    let mut opts = SimOptions::new(t_final, dt, sample_every as usize);
    if let Some(b) = max_output_bytes {
        opts.max_output_bytes = b;
    }
    opts.v2 = match diagnostics {
        None => V2Along::WhereCheap,
        Some(true) => V2Along::Always,
        Some(false) => V2Along::Never,
    };
    Ok(opts)
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (formation, leader, models, observer_gain, k_s, k_theta, leader_positions,
        follower_positions, velocity=None, observer=None, parameters=None))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        formation: PyRef<'py, PyFormation>,
        leader: PyRef<'py, PyLeaderSystem>,
        models: Vec<PyRef<'py, PyModel>>,
        observer_gain: f64,
        k_s: Vec<PyReadonlyArray2<'py, f64>>,
        k_theta: Vec<PyReadonlyArray2<'py, f64>>,
        leader_positions: PyReadonlyArray2<'py, f64>,
        follower_positions: PyReadonlyArray2<'py, f64>,
        velocity: Option<(String, PyReadonlyArray2<'py, f64>)>,
        observer: Option<(String, PyReadonlyArray2<'py, f64>)>,
        parameters: Option<(String, Vec<PyReadonlyArray1<'py, f64>>)>,
    ) -> PyResult<Self> {
        let built = guard(|| {
            build(
                &formation,
                &leader,
                &models,
                observer_gain,
                &k_s,
                &k_theta,
                &leader_positions,
                &follower_positions,
                velocity.as_ref(),
                observer.as_ref(),
                parameters.as_ref(),
            )
        })
        .map_err(|m| internal_error(py, m))?;
        Ok(PyScenario {
            inner: built.map_err(|e| to_pyerr(py, e))?,
            prepared: OnceLock::new(),
            certificate: OnceLock::new(),
        })
    }

    /// Simulates the closed loop with fixed-step RK4 and returns every sampled array in a
    /// dict. `progress(step, total)` is called from time to time with the GIL held; Ctrl-C
    /// stops the run with `SimulationInterrupted` (carrying the samples so far). An exception
    /// raised by `progress`, or by a signal handler other than Ctrl-C's, stops the run and
    /// propagates as itself (`SystemExit` and `KeyboardInterrupt` included), with a note
    /// saying where the run stopped.
    ///
    /// `diagnostics`: evaluate `V2` at every sample (`True`), never (`False`, NaN), or only
    /// for small formations (`None`).
    ///
    /// `method` `"rk4"` or `"dopri5"` (with `rtol`, `atol`; `dt` is then the largest step),
    /// `t_eval` output times, `events` tuples `(kind, threshold, agents, terminal)`: the dict
    /// also holds `events` (occurrences), `stats` and `terminated_by`.
    #[pyo3(signature = (t_final, dt, sample_every=1, max_output_bytes=None, progress=None,
        diagnostics=None, method="rk4", rtol=1e-6, atol=1e-9, t_eval=None, events=Vec::new(),
        communication=None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        t_final: f64,
        dt: f64,
        sample_every: i64,
        max_output_bytes: Option<usize>,
        progress: Option<Py<PyAny>>,
        diagnostics: Option<bool>,
        method: &str,
        rtol: f64,
        atol: f64,
        t_eval: Option<Vec<f64>>,
        events: Vec<crate::dense::EventArgs>,
        communication: Option<crate::communication::CommunicationArgs>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let opts = run_options(py, t_final, dt, sample_every, max_output_bytes, diagnostics)?;
        let dense = crate::dense::dense_options(method, rtol, atol, t_eval, events)
            .map_err(|e| to_pyerr(py, e))?;
        let comm = communication
            .map(crate::communication::communication)
            .transpose()
            .map_err(|e| to_pyerr(py, e))?
            .filter(|c| !c.is_ideal());
        let sc = &self.inner;
        let prepared = self.prepared(py)?;
        if let Some(comm) = comm {
            if dense.method != Method::Rk4 || dense.t_eval.is_some() {
                return Err(to_pyerr(
                    py,
                    CoreError::invalid(
                        "communication",
                        "a run with communication takes RK4 steps and samples at its own \
                         times: method=\"dopri5\" and t_eval are not available with it",
                    ),
                ));
            }
            let events = &dense.events;
            return crate::communication::simulate(
                py, sc, &prepared, &opts, &comm, events, progress,
            );
        }
        // the watcher is called on this thread at most ten times a second, while a large
        // run's time loop works on the thread pool: for Ctrl-C, which only this thread
        // sees, and the progress bar
        let mut run = watched(py, progress, |watch| {
            simulate_dense_watched(
                sc,
                &prepared,
                &opts,
                &dense,
                Duration::from_millis(100),
                watch,
            )
        })?;
        let trajectory = std::mem::take(&mut run.trajectory);
        let out = trajectory_dict(py, trajectory)?;
        crate::dense::add_outcome(py, &out, &run)?;
        Ok(out)
    }

    /// Simulates every member of an ensemble (tuples of the parts of an `Initial` and
    /// optionally the followers' models) with this scenario's set-up, side by side on the
    /// thread pool. Returns `{"members": [outcome, ...], "samples": {...}}` with every
    /// array stacked along a leading member axis, or `"metrics"` (arrays over members) with
    /// `metrics_only`. A member that diverges keeps its samples up to there (NaN after) and
    /// does not stop the others; Ctrl-C stops the whole ensemble with
    /// `SimulationInterrupted`.
    #[pyo3(signature = (members, t_final, dt, sample_every=1, metrics_only=false,
        tolerance=1.0, diagnostics=None, max_output_bytes=None, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate_ensemble<'py>(
        &self,
        py: Python<'py>,
        members: Vec<crate::ensemble::MemberArgs<'py>>,
        t_final: f64,
        dt: f64,
        sample_every: i64,
        metrics_only: bool,
        tolerance: f64,
        diagnostics: Option<bool>,
        max_output_bytes: Option<usize>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let opts = run_options(py, t_final, dt, sample_every, max_output_bytes, diagnostics)?;
        let sc = &self.inner;
        let members = crate::ensemble::members(sc, &members).map_err(|e| to_pyerr(py, e))?;
        let prepared = self.prepared(py)?;
        let keep = if metrics_only {
            Keep::Metrics { tolerance }
        } else {
            Keep::Samples
        };
        let runs = watched(py, progress, |watch| {
            bearing_core::engine::watch::watched(Duration::from_millis(100), watch, |reporter| {
                simulate_ensemble(sc, &prepared, &members, &opts, keep, reporter)
            })
        })?;
        crate::ensemble::to_py(py, runs, keep, opts.n_samples())
    }

    /// Every assumption of the paper: a list of dicts with `name`, `condition`, `value`,
    /// `relation`, `threshold`, `passed`, `detail`.
    #[pyo3(signature = (samples=1000))]
    fn check<'py>(&self, py: Python<'py>, samples: usize) -> PyResult<Bound<'py, PyList>> {
        let sc = &self.inner;
        // Ctrl-C stops the property samples (their number is the caller's)
        let items =
            crate::errors::run_interruptible(py, Duration::from_millis(100), move |keep| {
                bearing_core::analysis::check::check_interruptible(sc, samples, keep)
            })?;
        crate::certify::items_to_py(py, items)
    }

    /// Proposition 1 with every term, as a dict.
    fn certificate<'py>(
        &self,
        py: Python<'py>,
        safety_distance: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        // a bad gamma is refused before the certificate is computed
        bearing_core::analysis::certificate::check_safety_distance(safety_distance)
            .map_err(|e| to_pyerr(py, e))?;
        let base = match self.certificate.get() {
            Some(c) => c,
            None => {
                let sc = &self.inner;
                let made = run(py, move || {
                    bearing_core::analysis::certificate::certificate(sc, 0.0)
                })?;
                self.certificate.get_or_init(|| made)
            }
        };
        let c = base.at(safety_distance).map_err(|e| to_pyerr(py, e))?;
        crate::certify::certificate_to_py(py, &c)
    }
}

/// The seed example's data, from the core's canonical problem, as plain arrays.
/// Number of RK4 steps of `dt` that reach `t_final` (the core's rule).
#[pyfunction]
pub fn step_count(t_final: f64, dt: f64) -> usize {
    bearing_core::engine::simulate::step_count(t_final, dt)
}

#[pyfunction]
pub fn seed_example_data(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let sc = run(py, bearing_core::problems::seed_example)?;
    scenario_dict(py, &sc)
}

/// A canonical problem's data by name (`seed_example`, `heterogeneous_planar`,
/// `lattice_3d`, `planar_lattice` with `nx`, `ny`, `seed` and `leader_spacing`: `None` for
/// the two corners).
#[pyfunction]
#[pyo3(signature = (name, nx=10, ny=10, seed=1, leader_spacing=None))]
pub fn canonical_problem<'py>(
    py: Python<'py>,
    name: &str,
    nx: usize,
    ny: usize,
    seed: u64,
    leader_spacing: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let name = name.to_string();
    let sc = run(py, move || canonical(&name, nx, ny, seed, leader_spacing))?;
    scenario_dict(py, &sc)
}

fn canonical(
    name: &str,
    nx: usize,
    ny: usize,
    seed: u64,
    leader_spacing: Option<usize>,
) -> bearing_core::Result<Scenario> {
    let leaders = leader_spacing.map_or(LatticeLeaders::Corners, LatticeLeaders::Spaced);
    match name {
        "seed_example" => bearing_core::problems::seed_example(),
        "heterogeneous_planar" => bearing_core::problems::heterogeneous_planar(),
        "lattice_3d" => bearing_core::problems::lattice_3d(3, 3, 2, 4),
        "planar_lattice" => bearing_core::problems::planar_lattice_with(nx, ny, leaders, seed),
        other => Err(CoreError::invalid(
            "name",
            format!("unknown problem {other:?}"),
        )),
    }
}

/// A canonical problem built and checked in the core, returned as the core scenario itself
/// (nothing crosses as lists and is rebuilt) with the parts the Python wrapper shows: the
/// formation, the leader system, the distinct models (one spec when all are equal, else one
/// per follower), the gains and the initial arrays (parameter vectors as one `(n_f, r)`
/// array when every follower has `r` of them).
#[pyfunction]
#[pyo3(signature = (name, nx=10, ny=10, seed=1, leader_spacing=None))]
pub fn canonical_scenario<'py>(
    py: Python<'py>,
    name: &str,
    nx: usize,
    ny: usize,
    seed: u64,
    leader_spacing: Option<usize>,
) -> PyResult<(PyScenario, Bound<'py, PyDict>)> {
    let name = name.to_string();
    let sc = run(py, move || canonical(&name, nx, ny, seed, leader_spacing))?;
    let out = PyDict::new(py);
    out.set_item(
        "formation",
        PyFormation {
            inner: Arc::clone(&sc.formation),
        },
    )?;
    if sc.models.stored().len() == 1 {
        out.set_item("model", model_spec(&sc.models[0]))?;
    } else {
        out.set_item(
            "models",
            sc.models.iter().map(model_spec).collect::<Vec<_>>(),
        )?;
    }
    put_leader_gains_and_initial(py, &out, &sc)?;
    let (key, list) = initial_parameters(&sc);
    let r = list.first().map_or(0, |v| v.len());
    if list.iter().all(|v| v.len() == r) {
        out.set_item(
            key,
            shaped2(py, list.concat(), sc.formation.n_followers(), r),
        )?;
    } else {
        out.set_item(key, list.clone())?;
    }
    Ok((
        PyScenario {
            inner: sc,
            prepared: OnceLock::new(),
            certificate: OnceLock::new(),
        },
        out,
    ))
}

/// `sc` as plain lists and arrays: the formation as `n`, `edges`, `bearings`, `leaders`,
/// one model spec per follower and the parameter vectors as a list.
fn scenario_dict<'py>(py: Python<'py>, sc: &Scenario) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let fm = &sc.formation;
    out.set_item("n", fm.n())?;
    out.set_item(
        "edges",
        fm.edges()
            .iter()
            .map(|e| vec![e.0, e.1])
            .collect::<Vec<_>>(),
    )?;
    out.set_item(
        "bearings",
        shaped2(py, fm.bearings().to_vec(), fm.edges().len(), fm.dim()),
    )?;
    out.set_item("leaders", fm.leaders().to_vec())?;
    out.set_item(
        "models",
        sc.models.iter().map(model_spec).collect::<Vec<_>>(),
    )?;
    put_leader_gains_and_initial(py, &out, sc)?;
    let (key, list) = initial_parameters(sc);
    out.set_item(key, list.clone())?;
    Ok(out)
}

/// A model as `(kind, theta)`, how both serialisers give it.
fn model_spec(m: &bearing_core::Model) -> (String, Vec<f64>) {
    (
        m.kind().to_string(),
        bearing_core::ElModel::theta(m).to_vec(),
    )
}

/// The key (`theta_hat` or `theta_tilde`) and the vectors of the initial parameters.
fn initial_parameters(sc: &Scenario) -> (&'static str, &Vec<Vec<f64>>) {
    match &sc.initial.parameters {
        InitialParameters::ThetaHat(v) => ("theta_hat", v),
        InitialParameters::ThetaTilde(v) => ("theta_tilde", v),
    }
}

/// The leader system, the gains and the initial positions, velocities and observer states
/// of `sc` into `out`: what both serialisers give alike (the formation, the models and the
/// parameter estimates each give in their own form).
fn put_leader_gains_and_initial<'py>(
    py: Python<'py>,
    out: &Bound<'py, PyDict>,
    sc: &Scenario,
) -> PyResult<()> {
    let fm = &sc.formation;
    let (d, nf, nl, w) = (fm.dim(), fm.n_followers(), fm.n_leaders(), sc.leader.w());
    out.set_item("S", to_py2(py, sc.leader.s()))?;
    out.set_item("F", to_py2(py, sc.leader.f()))?;
    out.set_item("eta0", sc.leader.eta0().as_slice().to_vec())?;
    out.set_item("observer_gain", sc.controller.observer_gain())?;
    let ks: Vec<Bound<'py, PyAny>> = sc.controller.k_s().iter().map(|m| to_py2(py, m)).collect();
    let kt: Vec<Bound<'py, PyAny>> = sc
        .controller
        .k_theta()
        .iter()
        .map(|m| to_py2(py, m))
        .collect();
    out.set_item("k_s", ks)?;
    out.set_item("k_theta", kt)?;
    let i = &sc.initial;
    out.set_item(
        "leader_positions",
        shaped2(py, i.leader_positions.clone(), nl, d),
    )?;
    out.set_item(
        "follower_positions",
        shaped2(py, i.follower_positions.clone(), nf, d),
    )?;
    match &i.velocity {
        InitialVelocity::Velocities(v) => {
            out.set_item("follower_velocities", shaped2(py, v.clone(), nf, d))?
        }
        InitialVelocity::Sliding(v) => out.set_item("s", shaped2(py, v.clone(), nf, d))?,
    }
    match &i.observer {
        InitialObserver::EtaHat(v) => out.set_item("eta_hat", shaped2(py, v.clone(), nf, w))?,
        InitialObserver::EtaTilde(v) => out.set_item("eta_tilde", shaped2(py, v.clone(), nf, w))?,
    }
    Ok(())
}
