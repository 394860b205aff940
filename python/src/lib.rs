//! `learning_to_fly._core`: the Rust half of the Python package. Thin wrappers over the pure
//! crates: every step is `vehicle_sim::step` through `trainer::env`, every benchmark is
//! `trainer::eval`, every policy file goes through `policy::PolicyFile`. No physics here.
//!
//! Errors become Python exceptions naming what was wrong (`ValueError` for bad input,
//! `OSError` for files); nothing here panics on input.

mod evaluate;
mod export;
mod render;
mod train;

use numpy::{
    IntoPyArray, PyArray1, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
    PyReadwriteArray2, ndarray::Array3,
};
use pyo3::exceptions::{PyIOError, PyValueError};
use pyo3::prelude::*;
use trainer::TrainerConfig;
use trainer::env::{Autoreset, EnvConfig, VecBuffers, VecEnv as CoreVecEnv, WaypointEnv};
use vehicle_sim::{Disturbances, SimConfig, State, Thrusts};

/// A `ValueError` with the whole error chain.
pub(crate) fn value_error(context: &str, error: &dyn std::error::Error) -> PyErr {
    let mut message = format!("{context}: {error}");
    let mut source = error.source();
    while let Some(cause) = source {
        message.push_str(&format!(": {cause}"));
        source = cause.source();
    }
    PyValueError::new_err(message)
}

/// The trainer configuration from TOML text (`None`: the defaults, the seed's model and world).
pub(crate) fn trainer_config(toml: Option<&str>) -> PyResult<TrainerConfig> {
    match toml {
        None => Ok(TrainerConfig::default()),
        Some(text) => {
            TrainerConfig::from_toml_str(text).map_err(|e| value_error("trainer config", &e))
        }
    }
}

fn env_config(json: &str) -> PyResult<EnvConfig> {
    serde_json::from_str(json).map_err(|e| value_error("environment config", &e))
}

fn sim_for(trainer_toml: Option<&str>) -> PyResult<SimConfig> {
    Ok(trainer_config(trainer_toml)?.sim())
}

/// [`sim_for`] with `disturbances` (a preset name or the `[disturbances]` table's fields as
/// TOML) replacing the config's.
fn disturbed_sim(trainer_toml: Option<&str>, disturbances: Option<&str>) -> PyResult<SimConfig> {
    let mut sim = sim_for(trainer_toml)?;
    if let Some(text) = disturbances {
        sim.disturbances = match Disturbances::preset(text) {
            Some(preset) => preset,
            None => Disturbances::from_toml_str(text).map_err(|e| {
                value_error(
                    &format!(
                        "disturbances (not a preset: {})",
                        vehicle_sim::disturbance::PRESETS.join(", ")
                    ),
                    &e,
                )
            })?,
        };
    }
    Ok(sim)
}

/// This episode's disturbance draws: (seed, (mass_kg, linear_drag_per_s, turning_constant_m),
/// motor gains, wind m/s now, true state now); `None` when calm.
type DisturbanceInfo = (u64, [f64; 3], [f64; 2], [f64; 2], [f64; 6]);

fn disturbance_info(env: &WaypointEnv) -> Option<DisturbanceInfo> {
    let d = env.disturbance()?;
    let model = d.model();
    Some((
        d.settings().seed,
        [
            model.mass_kg,
            model.linear_drag_per_s,
            model.turning_constant_m,
        ],
        d.gains(),
        d.wind_mps(),
        env.state().to_array(),
    ))
}

fn slice_mut<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    array: &'a mut numpy::PyReadwriteArray<'_, T, D>,
    name: &str,
) -> PyResult<&'a mut [T]> {
    array
        .as_slice_mut()
        .map_err(|_| PyValueError::new_err(format!("{name}: the array must be C-contiguous")))
}

fn check_len(name: &str, found: usize, expected: usize) -> PyResult<()> {
    if found == expected {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name}: {found} values, expected {expected}"
        )))
    }
}

/// One environment (`learning_to_fly.WaypointEnv` wraps it).
#[pyclass(module = "learning_to_fly._core")]
#[derive(Debug)]
struct Env {
    inner: WaypointEnv,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (config_json, trainer_toml=None, disturbances=None))]
    fn new(
        config_json: &str,
        trainer_toml: Option<&str>,
        disturbances: Option<&str>,
    ) -> PyResult<Self> {
        let sim = disturbed_sim(trainer_toml, disturbances)?;
        let inner = WaypointEnv::new(env_config(config_json)?, sim)
            .map_err(|e| value_error("environment config", &e))?;
        Ok(Self { inner })
    }

    #[getter]
    fn observation_names(&self) -> Vec<&'static str> {
        self.inner.features().iter().map(|f| f.name()).collect()
    }

    #[pyo3(signature = (observation, seed=None))]
    fn reset(
        &mut self,
        mut observation: PyReadwriteArray1<'_, f32>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        let out = slice_mut(&mut observation, "observation")?;
        check_len("observation", out.len(), self.inner.observation_len())?;
        self.inner.reset(seed, out);
        Ok(())
    }

    /// Steps with `action` (two float32 thrusts); returns (reward, terminated, truncated, hit).
    fn step(
        &mut self,
        action: PyReadonlyArray1<'_, f32>,
        mut observation: PyReadwriteArray1<'_, f32>,
    ) -> PyResult<(f64, bool, bool, bool)> {
        let action = action
            .as_slice()
            .map_err(|_| PyValueError::new_err("action: must be contiguous"))?;
        check_len("action", action.len(), 2)?;
        let out = slice_mut(&mut observation, "observation")?;
        check_len("observation", out.len(), self.inner.observation_len())?;
        let outcome = self
            .inner
            .step([action[0], action[1]], out)
            .map_err(|e| value_error("action", &e))?;
        Ok((
            outcome.reward,
            outcome.terminated,
            outcome.truncated,
            outcome.hit,
        ))
    }

    /// The model state: x_m, y_m, velocity_x_mps, velocity_y_mps, pitch_rad, pitch_velocity_radps.
    #[getter]
    fn state(&self) -> [f64; 6] {
        self.inner.state().to_array()
    }

    /// This episode's disturbance draws ([`DisturbanceInfo`]), `None` when calm.
    #[getter]
    fn disturbance(&self) -> Option<DisturbanceInfo> {
        disturbance_info(&self.inner)
    }

    #[getter]
    fn target(&self) -> (f64, f64) {
        let t = self.inner.target();
        (t.x_m, t.y_m)
    }

    #[getter]
    fn hits(&self) -> usize {
        self.inner.hits()
    }

    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps()
    }

    #[getter]
    fn dt_secs(&self) -> f64 {
        self.inner.sim().model.dt_secs
    }

    /// The world drawn as an RGB image (height, width, 3), uint8.
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
            return Err(PyValueError::new_err(format!(
                "render size {width}x{height}: each side must be in 16..=4096"
            )));
        }
        let pixels = render::draw(&self.inner, width, height);
        let image = Array3::from_shape_vec((height, width, 3), pixels)
            .map_err(|e| value_error("render", &e))?;
        Ok(image.into_pyarray(py))
    }
}

/// `n` environments stepped in Rust per call, the GIL released (`WaypointVectorEnv` wraps it).
#[pyclass(module = "learning_to_fly._core")]
#[derive(Debug)]
struct VecEnv {
    inner: CoreVecEnv,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, config_json, same_step=false, trainer_toml=None, disturbances=None))]
    fn new(
        num_envs: usize,
        config_json: &str,
        same_step: bool,
        trainer_toml: Option<&str>,
        disturbances: Option<&str>,
    ) -> PyResult<Self> {
        let autoreset = if same_step {
            Autoreset::SameStep
        } else {
            Autoreset::NextStep
        };
        let inner = CoreVecEnv::new(
            num_envs,
            env_config(config_json)?,
            disturbed_sim(trainer_toml, disturbances)?,
            autoreset,
        )
        .map_err(|e| value_error("environment config", &e))?;
        Ok(Self { inner })
    }

    #[getter]
    fn observation_names(&self) -> Vec<&'static str> {
        self.inner.envs()[0]
            .features()
            .iter()
            .map(|f| f.name())
            .collect()
    }

    #[pyo3(signature = (observations, seed=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        mut observations: PyReadwriteArray2<'_, f32>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        let out = slice_mut(&mut observations, "observations")?;
        check_len(
            "observations",
            out.len(),
            self.inner.len() * self.inner.observation_len(),
        )?;
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seed, out));
        Ok(())
    }

    /// One step of every environment, written into the caller's arrays (no copies).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut observations: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut final_observations: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<()> {
        let n = self.inner.len();
        let len = self.inner.observation_len();
        let actions = actions
            .as_slice()
            .map_err(|_| PyValueError::new_err("actions: must be C-contiguous"))?;
        check_len("actions", actions.len(), n * 2)?;
        let buffers = VecBuffers {
            observations: slice_mut(&mut observations, "observations")?,
            rewards: slice_mut(&mut rewards, "rewards")?,
            terminated: slice_mut(&mut terminated, "terminated")?,
            truncated: slice_mut(&mut truncated, "truncated")?,
            final_observations: slice_mut(&mut final_observations, "final_observations")?,
        };
        check_len("observations", buffers.observations.len(), n * len)?;
        check_len(
            "final_observations",
            buffers.final_observations.len(),
            n * len,
        )?;
        check_len("rewards", buffers.rewards.len(), n)?;
        check_len("terminated", buffers.terminated.len(), n)?;
        check_len("truncated", buffers.truncated.len(), n)?;
        let inner = &mut self.inner;
        py.detach(|| inner.step(actions, buffers))
            .map_err(|e| value_error("actions", &e))
    }

    /// Model states, one row of six per environment.
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let flat: Vec<f64> = self
            .inner
            .envs()
            .iter()
            .flat_map(|e| e.state().to_array())
            .collect();
        flat.into_pyarray(py)
    }

    /// Targets hit in each environment's current episode.
    fn hits(&self) -> Vec<usize> {
        self.inner.envs().iter().map(WaypointEnv::hits).collect()
    }

    /// Each environment's episode disturbance seed; `None` when calm.
    fn disturbance_seeds(&self) -> Option<Vec<u64>> {
        self.inner
            .envs()
            .iter()
            .map(|e| e.disturbance().map(|d| d.settings().seed))
            .collect()
    }
}

/// `vehicle_sim::step` itself: the state after one step from `state` with `thrusts`.
#[pyfunction]
#[pyo3(signature = (state, thrusts, trainer_toml=None))]
fn model_step(
    state: [f64; 6],
    thrusts: (f64, f64),
    trainer_toml: Option<&str>,
) -> PyResult<[f64; 6]> {
    let sim = sim_for(trainer_toml)?;
    let [x, y, vx, vy, pitch, pitch_rate] = state;
    let state = State::from_array([x, y, vx, vy, pitch, pitch_rate]);
    Ok(vehicle_sim::step(&sim.model, &state, Thrusts::new(thrusts.0, thrusts.1)).to_array())
}

/// A generated target set (`trainer targets --seed`), as (x, y) pairs.
#[pyfunction]
#[pyo3(signature = (seed, count=200, trainer_toml=None))]
fn targets(seed: u64, count: usize, trainer_toml: Option<&str>) -> PyResult<Vec<(f64, f64)>> {
    let config = trainer_config(trainer_toml)?;
    Ok(vehicle_sim::targets::generate(seed, count, config.targets)
        .into_iter()
        .map(|t| (t.x_m, t.y_m))
        .collect())
}

/// A target set as (x, y) pairs: an `x,y` CSV, or a mission file (`.plan`, `.waypoints`,
/// `lat,lon,alt` CSV) placed as `trainer eval --targets` places it (the default home, the
/// config's world).
#[pyfunction]
#[pyo3(signature = (path, trainer_toml=None))]
fn read_targets(path: &str, trainer_toml: Option<&str>) -> PyResult<Vec<(f64, f64)>> {
    let config = trainer_config(trainer_toml)?;
    let text = std::fs::read_to_string(path)
        .map_err(|e| PyIOError::new_err(format!("reading target set {path}: {e}")))?;
    let set = trainer::target_file::parse(
        std::path::Path::new(path),
        &text,
        &config.world,
        &sitl_link::frames::Home::default(),
    )
    .map_err(|e| value_error(&format!("target set {path}"), &e))?;
    Ok(set.into_iter().map(|t| (t.x_m, t.y_m)).collect())
}

/// The report network's eight inputs: the environments' default observation.
#[pyfunction]
fn default_observation() -> Vec<&'static str> {
    policy::neural::INPUT_NAMES.to_vec()
}

/// Every observation name a policy file or an environment may use.
#[pyfunction]
fn observation_names() -> Vec<&'static str> {
    policy::Feature::ALL.iter().map(|f| f.name()).collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_function(wrap_pyfunction!(model_step, m)?)?;
    m.add_function(wrap_pyfunction!(targets, m)?)?;
    m.add_function(wrap_pyfunction!(read_targets, m)?)?;
    m.add_function(wrap_pyfunction!(observation_names, m)?)?;
    m.add_function(wrap_pyfunction!(default_observation, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate_file, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate_callable, m)?)?;
    m.add_function(wrap_pyfunction!(export::write_mlp, m)?)?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
