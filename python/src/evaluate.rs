//! `learning_to_fly.evaluate`: the benchmark of `trainer eval`, on a policy file or on a Python
//! callable, giving the JSON `trainer eval --json` prints.

use numpy::PyArray1;
use policy::{Feature, Observation, Policy, PolicySource};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use trainer::eval::{EvalSettings, FlightReport, fly};
use vehicle_sim::{Target, Thrusts};

use crate::{trainer_config, value_error};

fn settings(
    config: &trainer::TrainerConfig,
    duration_secs: Option<f64>,
    look_ahead: Option<usize>,
) -> PyResult<EvalSettings> {
    let mut settings = config.eval;
    if let Some(n) = look_ahead {
        if n > policy::MAX_LOOK_AHEAD {
            return Err(PyValueError::new_err(format!(
                "look_ahead = {n}: at most {}",
                policy::MAX_LOOK_AHEAD
            )));
        }
        settings.look_ahead = n;
    }
    if let Some(secs) = duration_secs {
        if !(secs.is_finite() && secs > 0.0) {
            return Err(PyValueError::new_err(format!(
                "duration_secs = {secs}: must be > 0"
            )));
        }
        settings.duration_secs = secs;
    }
    Ok(settings)
}

/// What every benchmark flight from Python starts from: the trainer config, the settings, the
/// checked target set.
fn prepare(
    trainer_toml: Option<&str>,
    duration_secs: Option<f64>,
    look_ahead: Option<usize>,
    targets: Vec<(f64, f64)>,
) -> PyResult<(trainer::TrainerConfig, EvalSettings, Vec<Target>)> {
    let config = trainer_config(trainer_toml)?;
    let settings = settings(&config, duration_secs, look_ahead)?;
    Ok((config, settings, target_set(targets)?))
}

fn target_set(targets: Vec<(f64, f64)>) -> PyResult<Vec<Target>> {
    if let Some(index) = targets
        .iter()
        .position(|(x, y)| !(x.is_finite() && y.is_finite()))
    {
        return Err(PyValueError::new_err(format!(
            "targets[{index}] is not finite"
        )));
    }
    if targets.is_empty() {
        return Err(PyValueError::new_err("targets: the set is empty"));
    }
    Ok(targets
        .into_iter()
        .map(|(x, y)| Target::new(x, y))
        .collect())
}

/// Flies the policy file (or `heuristic`) `policy` through `targets`; `trainer eval --json`'s
/// object as text.
#[pyfunction]
#[pyo3(signature = (policy, targets, targets_label, duration_secs=None, trainer_toml=None, look_ahead=None))]
pub fn evaluate_file(
    py: Python<'_>,
    policy: &str,
    targets: Vec<(f64, f64)>,
    targets_label: &str,
    duration_secs: Option<f64>,
    trainer_toml: Option<&str>,
    look_ahead: Option<usize>,
) -> PyResult<String> {
    let (config, settings, set) = prepare(trainer_toml, duration_secs, look_ahead, targets)?;
    let mut flier = policy::load(&PolicySource::parse(policy), config.heuristic)
        .map_err(|e| value_error("policy", &e))?;
    let sim = config.sim();
    let report = py.detach(|| fly(flier.as_mut(), &sim, &set, &settings));
    Ok(report
        .to_json(policy, flier.name(), targets_label, set.len())
        .to_string())
}

/// A Python callable as a [`Policy`]: called with the observation (float32 array of the
/// named features), returns two thrusts in [0, 1]. The first exception stops the flight's use
/// of it (hover from then on) and is raised when the flight ends.
struct CallablePolicy {
    callable: Py<PyAny>,
    features: Vec<Feature>,
    last_thrusts: [f32; 2],
    inputs: Vec<f32>,
    error: Option<PyErr>,
}

impl CallablePolicy {
    fn call(&mut self, py: Python<'_>) -> PyResult<[f32; 2]> {
        let observation = PyArray1::from_slice(py, &self.inputs);
        let returned = self.callable.call1(py, (observation,))?;
        let thrusts: Vec<f64> = returned.extract(py).map_err(|_| {
            PyValueError::new_err("the policy must return two thrusts (a sequence of 2 numbers)")
        })?;
        match thrusts[..] {
            [left, right] if (0.0..=1.0).contains(&left) && (0.0..=1.0).contains(&right) => {
                Ok([left as f32, right as f32])
            }
            _ => Err(PyValueError::new_err(format!(
                "the policy returned {thrusts:?}: expected two thrusts in [0, 1]"
            ))),
        }
    }
}

impl Policy for CallablePolicy {
    fn name(&self) -> &str {
        "python"
    }

    fn reset(&mut self) {
        self.last_thrusts = policy::MlpPolicy::INITIAL_OUTPUTS;
    }

    fn act(&mut self, observation: &Observation) -> Thrusts {
        if self.error.is_none() {
            Feature::fill(
                &self.features,
                observation,
                self.last_thrusts,
                &mut self.inputs,
            );
            match Python::attach(|py| self.call(py)) {
                Ok(thrusts) => self.last_thrusts = thrusts,
                Err(error) => self.error = Some(error),
            }
        }
        Thrusts::new(
            f64::from(self.last_thrusts[0]),
            f64::from(self.last_thrusts[1]),
        )
    }
}

/// Flies a Python callable through `targets`, fed the features `observation` names (as the
/// environments feed an agent: `last_thrust_*` are its own last thrusts).
#[pyfunction]
#[pyo3(signature = (callable, observation, targets, targets_label, duration_secs=None, trainer_toml=None, look_ahead=None))]
pub fn evaluate_callable(
    callable: Py<PyAny>,
    observation: Vec<String>,
    targets: Vec<(f64, f64)>,
    targets_label: &str,
    duration_secs: Option<f64>,
    trainer_toml: Option<&str>,
    look_ahead: Option<usize>,
) -> PyResult<String> {
    let (config, settings, set) = prepare(trainer_toml, duration_secs, look_ahead, targets)?;
    let features = Feature::parse_list(&observation).map_err(|e| value_error("observation", &e))?;
    let mut policy = CallablePolicy {
        callable,
        inputs: vec![0.0; features.len()],
        features,
        last_thrusts: policy::MlpPolicy::INITIAL_OUTPUTS,
        error: None,
    };
    let report: FlightReport = fly(&mut policy, &config.sim(), &set, &settings);
    if let Some(error) = policy.error {
        return Err(error);
    }
    Ok(report
        .to_json("<callable>", "python", targets_label, set.len())
        .to_string())
}
