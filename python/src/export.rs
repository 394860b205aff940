//! `learning_to_fly.export_mlp`: a neural policy file from layer weights, checked by the same
//! parser the autopilot and `trainer eval` load it with, written atomically (a watching
//! autopilot never sees half a file).

use std::path::Path;

use policy::policy_file::{NeuralFile, PolicyFile, Provenance};
use policy::{Feature, Mlp, MlpTopology, OutputActivation};
use pyo3::exceptions::{PyIOError, PyValueError};
use pyo3::prelude::*;

use crate::value_error;

fn activation(name: &str) -> PyResult<policy::neural::Activation> {
    serde_json::from_value(serde_json::Value::String(name.into())).map_err(|_| {
        PyValueError::new_err(format!(
            "hidden_activation {name:?}: expected one of sigmoid, tanh, relu, leaky_relu, elu, silu, identity"
        ))
    })
}

/// Writes the MLP `layers` (widths), `parameters` (per layer weight[out][in] then bias[out])
/// as a neural policy file at `path`; returns the file's text.
#[pyfunction]
#[pyo3(signature = (path, layers, parameters, observation, hidden_activation, output_activation, provenance_json))]
pub fn write_mlp(
    path: &str,
    layers: Vec<usize>,
    parameters: Vec<f32>,
    observation: Vec<String>,
    hidden_activation: &str,
    output_activation: &str,
    provenance_json: &str,
) -> PyResult<String> {
    let features = Feature::parse_list(&observation).map_err(|e| value_error("observation", &e))?;
    let output = OutputActivation::parse(output_activation).ok_or_else(|| {
        PyValueError::new_err(format!(
            "output_activation {output_activation:?}: expected one of {:?}",
            OutputActivation::NAMES
        ))
    })?;
    let topology = MlpTopology {
        layers,
        hidden_activation: activation(hidden_activation)?,
    };
    let mlp = Mlp::new(topology, output, parameters).map_err(|e| value_error("network", &e))?;
    policy::MlpPolicy::new(mlp.clone(), features.clone())
        .map_err(|e| value_error("network", &e))?;
    let provenance: Provenance =
        serde_json::from_str(provenance_json).map_err(|e| value_error("provenance", &e))?;
    let file = PolicyFile::Neural(NeuralFile::from_mlp(&mlp, &features, provenance));
    let text = file.to_json_string();
    // What the autopilot will do with it: parse and build the policy.
    PolicyFile::from_json_str(&text).map_err(|e| value_error("exported file", &e))?;
    let path = Path::new(path);
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, &text)
        .and_then(|()| std::fs::rename(&partial, path))
        .map_err(|e| PyIOError::new_err(format!("writing policy file {}: {e}", path.display())))?;
    Ok(text)
}
