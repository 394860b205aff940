//! `learning_to_fly.train`: the trainer's learners with a config from Python (what the Ray Tune
//! sweep calls per trial), scored on the validation sets so a sweep never chooses on the
//! evaluation sets.

use policy::policy_file::Provenance;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use trainer::benchmark::{VALIDATION_SEEDS, evaluate_on};
use trainer::progress::Silent;
use trainer::{neuro, qlearn};

use crate::trainer_config;

/// Trains `algorithm` ("qlearn" or "neuro") with the trainer config `trainer_toml` on
/// `threads` threads (rayon); returns JSON: `policy_file` (the file's text), `validation`
/// (hits per validation set), `mean_validation_hits`, `wall_secs`, `steps`.
#[pyfunction]
#[pyo3(signature = (algorithm, trainer_toml=None, seed=None, threads=1))]
pub fn train(
    py: Python<'_>,
    algorithm: &str,
    trainer_toml: Option<&str>,
    seed: Option<u64>,
    threads: usize,
) -> PyResult<String> {
    let config = trainer_config(trainer_toml)?;
    if !matches!(algorithm, "qlearn" | "neuro") {
        return Err(PyValueError::new_err(format!(
            "algorithm {algorithm:?}: expected \"qlearn\" or \"neuro\""
        )));
    }
    if threads == 0 {
        return Err(PyValueError::new_err("threads must be >= 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?;
    let sim = config.sim();
    let created_by = format!("learning_to_fly {}", env!("CARGO_PKG_VERSION"));
    let result = py.detach(|| {
        pool.install(|| {
            let started = std::time::Instant::now();
            let provenance = |algorithm: &str, seed, hyperparameters, steps| Provenance {
                algorithm: algorithm.into(),
                seed,
                hyperparameters,
                git_revision: None,
                training_wall_secs: started.elapsed().as_secs_f64(),
                training_steps: steps,
                created_by: created_by.clone(),
                benchmark: None,
            };
            let (file, steps) = if algorithm == "qlearn" {
                let mut q = config.qlearn.clone();
                q.seed = seed.unwrap_or(q.seed);
                let outcome = qlearn::train(&q, &sim, config.targets, &Silent);
                let hyper = serde_json::to_value(&q).unwrap_or_default();
                let p = provenance("q-learning", q.seed, hyper, outcome.steps);
                (qlearn::policy_file(&q, &outcome, p), outcome.steps)
            } else {
                let mut n = config.neuro.clone();
                n.seed = seed.unwrap_or(n.seed);
                let outcome = neuro::train(&n, &sim, config.targets, &Silent);
                let hyper = serde_json::to_value(&n).unwrap_or_default();
                let p = provenance("neuroevolution", n.seed, hyper, outcome.steps);
                (neuro::policy_file(&outcome, p), outcome.steps)
            };
            let wall_secs = started.elapsed().as_secs_f64();
            let validation = file.to_policy().map(|mut policy| {
                evaluate_on(
                    &VALIDATION_SEEDS,
                    policy.as_mut(),
                    &sim,
                    config.targets,
                    &config.eval,
                )
            });
            (file, steps, wall_secs, validation)
        })
    });
    let (file, steps, wall_secs, validation) = result;
    let validation =
        validation.map_err(|e| PyRuntimeError::new_err(format!("trained policy: {e}")))?;
    let mean =
        validation.sets.iter().map(|s| s.hits as f64).sum::<f64>() / validation.sets.len() as f64;
    Ok(serde_json::json!({
        "algorithm": algorithm,
        "policy_file": file.to_json_string(),
        "validation": validation,
        "mean_validation_hits": mean,
        "wall_secs": wall_secs,
        "steps": steps,
    })
    .to_string())
}
