//! Policy files: self-describing JSON that says what the numbers are and where they came from.
//!
//! ```json
//! {
//!   "kind": "qtable" | "neural" | "heuristic" (gains only, no provenance)
//!           | "expert" (planner settings and its model, no provenance),
//!   "format_version": 1,
//!   "observation": ["dx_m", ...],      // what the policy reads, in order
//!   "action": [...],                   // what it chooses between / outputs
//!   ... the shape (Q-table: "spec" with bin edges; neural: "topology", "output_activation")
//!   ... the numbers ("q_values" / "parameters")
//!   "provenance": { "algorithm", "seed", "hyperparameters", "git_revision",
//!                   "training_wall_secs", "training_steps", "created_by", "benchmark" }
//! }
//! ```
//!
//! Parsing checks, in order: valid JSON, a known `kind`, the supported `format_version`, the
//! fields of that kind (unknown ones refused), then the shape and finiteness of the numbers.
//! Serialising what was parsed gives the same bytes.

use serde::{Deserialize, Serialize};

use crate::error::PolicyError;
use crate::expert::{Expert, PlannerConfig};
use crate::features::Feature;
use crate::heuristic::{Heuristic, HeuristicGains};
use crate::mlp::{Mlp, MlpPolicy, MlpTopology, OutputActivation};
use crate::neural::{INPUT_NAMES, Network, NeuralPolicy, Topology};
use crate::observation::Policy;
use crate::qtable::{ACTION_NAMES, QTablePolicy, QTableSpec};

/// The one format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// How a policy was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// "q-learning" or "neuroevolution".
    pub algorithm: String,
    /// The training seed; with `hyperparameters` it reproduces the numbers.
    pub seed: u64,
    /// The training configuration, every field as used.
    pub hyperparameters: serde_json::Value,
    /// `git describe` of the tree that trained it, when known.
    pub git_revision: Option<String>,
    /// Wall time of training, s (the only field that differs between two identical runs).
    pub training_wall_secs: f64,
    /// Model steps simulated during training.
    pub training_steps: u64,
    /// Program and version that wrote the file.
    pub created_by: String,
    /// Benchmark of the trained policy on evaluation sets it never saw.
    pub benchmark: Option<BenchmarkSummary>,
}

/// The benchmark of a policy on a few generated evaluation sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchmarkSummary {
    pub duration_secs: f64,
    pub sets: Vec<SetScore>,
}

/// One evaluation set's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetScore {
    /// Seed of the generated set (`trainer targets --seed`).
    pub target_seed: u64,
    pub target_count: usize,
    pub hits: usize,
    pub out_of_bounds_secs: f64,
    pub diverged: bool,
}

/// A Q-table policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QTableFile {
    pub format_version: u32,
    pub observation: Vec<String>,
    pub action: Vec<String>,
    pub spec: QTableSpec,
    /// Row-major, `q_values[state * 9 + action]`; the state index is documented in
    /// `QTableSpec::state_index` (dx slowest, velocity_y fastest).
    pub q_values: Vec<f64>,
    pub provenance: Provenance,
}

/// A neural policy file, in one of two forms told apart by `topology`:
///
/// - the report's (`{"inputs": 8, "hidden": 64, "outputs": 2, "hidden_activation"}`): the
///   observation is exactly [`INPUT_NAMES`], `output_activation` is "sigmoid", and the layout
///   is `Network`'s: w1[input][hidden], b1, w2[output][hidden], b2 (what the trainer writes);
/// - any MLP (`{"layers": [inputs, hidden..., 2], "hidden_activation"}`): the observation is
///   any list of [`Feature`] names, `output_activation` one of [`OutputActivation::NAMES`], and
///   the layout is `Mlp`'s: per layer weight[out][in] (PyTorch's), then bias[out] (what
///   `learning_to_fly.export_mlp` writes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeuralFile {
    pub format_version: u32,
    pub observation: Vec<String>,
    pub action: Vec<String>,
    pub topology: NeuralTopology,
    /// Output activation (the hidden one is in `topology`).
    pub output_activation: String,
    /// Flat parameters, in the layout of the topology's form.
    pub parameters: Vec<f32>,
    pub provenance: Provenance,
}

/// The `topology` of a neural file: the report's one hidden layer, or any MLP.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum NeuralTopology {
    Report(Topology),
    Layers(MlpTopology),
}

impl<'de> Deserialize<'de> for NeuralTopology {
    // By the presence of `layers`, so a mistake is reported against the form meant (serde's
    // untagged enums only say that no form matched).
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = serde_json::Value::deserialize(deserializer)?;
        let named =
            |error: serde_json::Error| D::Error::custom(format!("field `topology`: {error}"));
        if value.get("layers").is_some() {
            serde_json::from_value(value)
                .map(NeuralTopology::Layers)
                .map_err(named)
        } else {
            serde_json::from_value(value)
                .map(NeuralTopology::Report)
                .map_err(named)
        }
    }
}

/// The seed's heuristic as a policy file (so a watched policy file can hold it too).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeuristicFile {
    pub format_version: u32,
    pub gains: HeuristicGains,
}

/// The model-based expert as a policy file: the planner's settings and the model it plans
/// on (defaults: the seed's model and world). Hand-set, like the heuristic: no provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertFile {
    pub format_version: u32,
    /// What it reads: the whole state, the target, and `planner.look_ahead` upcoming targets
    /// ([`ExpertFile::observation_names`]).
    pub observation: Vec<String>,
    pub action: Vec<String>,
    #[serde(default)]
    pub model: vehicle_sim::model::ModelParams,
    #[serde(default)]
    pub world: vehicle_sim::World,
    pub planner: PlannerConfig,
    /// A network it flies with (none: the planner alone, and then not written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guide: Option<ExpertGuide>,
}

impl ExpertFile {
    /// A file for `planner` on the seed's model and world.
    pub fn new(planner: PlannerConfig) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            observation: Self::observation_names(planner.look_ahead),
            action: names(&NEURAL_ACTION),
            model: vehicle_sim::model::ModelParams::default(),
            world: vehicle_sim::World::default(),
            planner,
            guide: None,
        }
    }

    /// The expert the file describes, its guide included.
    pub fn to_expert(&self) -> Result<Expert, PolicyFileError> {
        let expert = Expert::new(self.model, self.world, self.planner)?;
        Ok(match &self.guide {
            Some(guide) => expert.with_guide(guide.to_mlp_policy()?, guide.prefer_margin)?,
            None => expert,
        })
    }

    /// The observation an expert with `look_ahead` reads.
    pub fn observation_names(look_ahead: usize) -> Vec<String> {
        // The state and the target: a decision's first columns.
        let mut list = names(&crate::observation::DECISION_COLUMNS[..8]);
        for i in 1..=look_ahead {
            list.push(format!("upcoming_{i}_x_m"));
            list.push(format!("upcoming_{i}_y_m"));
        }
        list
    }

    fn check(&self) -> Result<(), PolicyFileError> {
        self.planner.validate()?;
        check_names("action", &NEURAL_ACTION, &self.action)?;
        let expected = Self::observation_names(self.planner.look_ahead);
        if self.observation != expected {
            return Err(PolicyFileError::Spec {
                field: "observation",
                expected,
                found: self.observation.clone(),
            });
        }
        let sim = vehicle_sim::SimConfig {
            model: self.model,
            world: self.world,
            disturbances: vehicle_sim::Disturbances::CALM,
        };
        sim.validate()
            .map_err(|error| PolicyFileError::Model(error.to_string()))
    }
}

/// Any kind of policy file.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicyFile {
    QTable(QTableFile),
    Neural(NeuralFile),
    Heuristic(HeuristicFile),
    Expert(ExpertFile),
}

/// Why a policy file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    // The parser's message is part of this one (not a `source`), so a printed chain says it once.
    #[error("not valid JSON: {0}")]
    Json(serde_json::Error),
    #[error(
        "field `kind` is missing or not a string (expected \"qtable\", \"neural\", \"heuristic\" or \"expert\")"
    )]
    MissingKind,
    #[error(
        "field `kind` = {0:?}: unknown policy kind (expected \"qtable\", \"neural\", \"heuristic\" or \"expert\")"
    )]
    UnknownKind(String),
    #[error("fields `model`/`world`: {0}")]
    Model(String),
    #[error("field `format_version` = {found}: this build reads version {FORMAT_VERSION}")]
    Version { found: String },
    #[error("{kind} policy: {error}")]
    Fields {
        kind: &'static str,
        error: serde_json::Error,
    },
    #[error("field `{field}`: expected {expected:?}, found {found:?}")]
    Spec {
        field: &'static str,
        expected: Vec<String>,
        found: Vec<String>,
    },
    #[error("field `observation`: unknown name {0:?} (known: {known})", known = Feature::ALL.map(Feature::name).join(", "))]
    Observation(String),
    #[error(transparent)]
    Shape(#[from] PolicyError),
    #[error("field `guide.network`: {0}")]
    Guide(Box<PolicyFileError>),
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| (*s).to_owned()).collect()
}

fn check_names(
    field: &'static str,
    expected: &[&str],
    found: &[String],
) -> Result<(), PolicyFileError> {
    if found
        .iter()
        .map(String::as_str)
        .eq(expected.iter().copied())
    {
        Ok(())
    } else {
        Err(PolicyFileError::Spec {
            field,
            expected: names(expected),
            found: found.to_vec(),
        })
    }
}

/// The observation a Q-table reads.
pub const QTABLE_OBSERVATION: [&str; 4] = ["dx_m", "dy_m", "velocity_x_mps", "velocity_y_mps"];
/// What the network outputs.
pub const NEURAL_ACTION: [&str; 2] = ["thrust_left", "thrust_right"];

impl QTableFile {
    /// A file for a trained table, with the standard observation and action names.
    pub fn new(spec: QTableSpec, q_values: Vec<f64>, provenance: Provenance) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            observation: names(&spec.observation_names()),
            action: names(&ACTION_NAMES),
            spec,
            q_values,
            provenance,
        }
    }
}

impl NeuralFile {
    /// A file for a trained network, with the standard observation and action names.
    pub fn new(network: &Network, provenance: Provenance) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            observation: names(&INPUT_NAMES),
            action: names(&NEURAL_ACTION),
            topology: NeuralTopology::Report(network.topology()),
            output_activation: "sigmoid".into(),
            parameters: network.parameters().to_vec(),
            provenance,
        }
    }

    /// A file for an MLP reading `features`.
    pub fn from_mlp(mlp: &Mlp, features: &[Feature], provenance: Provenance) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            observation: features.iter().map(|f| f.name().to_owned()).collect(),
            action: names(&NEURAL_ACTION),
            topology: NeuralTopology::Layers(mlp.topology().clone()),
            output_activation: mlp.output_activation().name().into(),
            parameters: mlp.parameters().to_vec(),
            provenance,
        }
    }

    /// Checks the names against the form of the topology.
    fn check_names(&self) -> Result<(), PolicyFileError> {
        check_names("action", &NEURAL_ACTION, &self.action)?;
        match &self.topology {
            NeuralTopology::Report(_) => {
                check_names("observation", &INPUT_NAMES, &self.observation)?;
                check_names(
                    "output_activation",
                    &["sigmoid"],
                    std::slice::from_ref(&self.output_activation),
                )
            }
            NeuralTopology::Layers(_) => {
                Feature::parse_list(&self.observation)
                    .map_err(|error| PolicyFileError::Observation(error.0))?;
                match OutputActivation::parse(&self.output_activation) {
                    Some(_) => Ok(()),
                    None => Err(PolicyFileError::Spec {
                        field: "output_activation",
                        expected: names(&OutputActivation::NAMES),
                        found: vec![self.output_activation.clone()],
                    }),
                }
            }
        }
    }

    /// The policy the file describes (names already checked).
    fn to_policy(&self) -> Result<Box<dyn Policy>, PolicyFileError> {
        Ok(match &self.topology {
            NeuralTopology::Report(topology) => Box::new(NeuralPolicy::new(Network::new(
                *topology,
                self.parameters.clone(),
            )?)),
            NeuralTopology::Layers(topology) => Box::new(self.to_mlp_policy(topology)?),
        })
    }

    fn to_mlp_policy(&self, topology: &MlpTopology) -> Result<MlpPolicy, PolicyFileError> {
        let features = Feature::parse_list(&self.observation)
            .map_err(|error| PolicyFileError::Observation(error.0))?;
        let output = OutputActivation::parse(&self.output_activation).ok_or_else(|| {
            PolicyFileError::Spec {
                field: "output_activation",
                expected: names(&OutputActivation::NAMES),
                found: vec![self.output_activation.clone()],
            }
        })?;
        let mlp = Mlp::new(topology.clone(), output, self.parameters.clone())?;
        Ok(MlpPolicy::new(mlp, features)?)
    }
}

/// The network an expert flies with ([`ExpertFile::guide`]; `policy::expert`'s module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertGuide {
    /// Cost units the guide's flight may exceed the plan's best by and still fly the knot.
    pub prefer_margin: f64,
    /// A neural policy file's fields (no `kind`), an MLP of `layers`, reading at most
    /// `planner.look_ahead` upcoming targets; its provenance says where it came from.
    pub network: NeuralFile,
}

impl ExpertGuide {
    /// The network as the policy that guides an expert (refused, naming `guide.network`, when
    /// it is not an MLP of `layers` or its file is damaged).
    pub fn to_mlp_policy(&self) -> Result<MlpPolicy, PolicyFileError> {
        let guide_error = |error| PolicyFileError::Guide(Box::new(error));
        self.network.check_names().map_err(guide_error)?;
        match &self.network.topology {
            NeuralTopology::Layers(topology) => {
                self.network.to_mlp_policy(topology).map_err(guide_error)
            }
            NeuralTopology::Report(_) => {
                Err(guide_error(PolicyFileError::Shape(PolicyError::Shape {
                    field: "topology",
                    reason: "a guide is an MLP of `layers`, not the report's form".into(),
                })))
            }
        }
    }
}

#[derive(Serialize)]
struct Tagged<'a, T> {
    kind: &'static str,
    #[serde(flatten)]
    file: &'a T,
}

impl PolicyFile {
    pub fn kind(&self) -> &'static str {
        match self {
            PolicyFile::QTable(_) => "qtable",
            PolicyFile::Neural(_) => "neural",
            PolicyFile::Heuristic(_) => "heuristic",
            PolicyFile::Expert(_) => "expert",
        }
    }

    /// How a trained policy was made (`None` for the hand-written heuristic).
    pub fn provenance(&self) -> Option<&Provenance> {
        match self {
            PolicyFile::QTable(f) => Some(&f.provenance),
            PolicyFile::Neural(f) => Some(&f.provenance),
            PolicyFile::Heuristic(_) | PolicyFile::Expert(_) => None,
        }
    }

    pub fn provenance_mut(&mut self) -> Option<&mut Provenance> {
        match self {
            PolicyFile::QTable(f) => Some(&mut f.provenance),
            PolicyFile::Neural(f) => Some(&mut f.provenance),
            PolicyFile::Heuristic(_) | PolicyFile::Expert(_) => None,
        }
    }

    /// Parses and fully checks a policy file (kind, version, fields, names, shape, numbers).
    pub fn from_json_str(text: &str) -> Result<Self, PolicyFileError> {
        let mut value: serde_json::Value =
            serde_json::from_str(text).map_err(PolicyFileError::Json)?;
        let object = value.as_object_mut().ok_or(PolicyFileError::MissingKind)?;
        let kind = match object.remove("kind") {
            Some(serde_json::Value::String(kind)) => kind,
            _ => return Err(PolicyFileError::MissingKind),
        };
        match object.get("format_version") {
            Some(v) if v.as_u64() == Some(u64::from(FORMAT_VERSION)) => {}
            other => {
                return Err(PolicyFileError::Version {
                    found: other.map_or("missing".into(), ToString::to_string),
                });
            }
        }
        let file = match kind.as_str() {
            "qtable" => {
                let file: QTableFile =
                    serde_json::from_value(value).map_err(|error| PolicyFileError::Fields {
                        kind: "qtable",
                        error,
                    })?;
                check_names(
                    "observation",
                    &file.spec.observation_names(),
                    &file.observation,
                )?;
                check_names("action", &ACTION_NAMES, &file.action)?;
                PolicyFile::QTable(file)
            }
            "neural" => {
                let file: NeuralFile =
                    serde_json::from_value(value).map_err(|error| PolicyFileError::Fields {
                        kind: "neural",
                        error,
                    })?;
                file.check_names()?;
                PolicyFile::Neural(file)
            }
            "heuristic" => {
                let file: HeuristicFile =
                    serde_json::from_value(value).map_err(|error| PolicyFileError::Fields {
                        kind: "heuristic",
                        error,
                    })?;
                PolicyFile::Heuristic(file)
            }
            "expert" => {
                let file: ExpertFile =
                    serde_json::from_value(value).map_err(|error| PolicyFileError::Fields {
                        kind: "expert",
                        error,
                    })?;
                file.check()?;
                PolicyFile::Expert(file)
            }
            _ => return Err(PolicyFileError::UnknownKind(kind)),
        };
        // Building the policy checks shapes and finiteness; a file that parses always flies.
        file.to_policy()?;
        Ok(file)
    }

    /// Pretty JSON with a trailing newline; parsing it back gives an equal file.
    pub fn to_json_string(&self) -> String {
        let text = match self {
            PolicyFile::QTable(file) => serde_json::to_string_pretty(&Tagged {
                kind: "qtable",
                file,
            }),
            PolicyFile::Neural(file) => serde_json::to_string_pretty(&Tagged {
                kind: "neural",
                file,
            }),
            PolicyFile::Heuristic(file) => serde_json::to_string_pretty(&Tagged {
                kind: "heuristic",
                file,
            }),
            PolicyFile::Expert(file) => serde_json::to_string_pretty(&Tagged {
                kind: "expert",
                file,
            }),
        };
        // Serialising plain data structures cannot fail (no maps with non-string keys).
        let mut text = text.unwrap_or_default();
        text.push('\n');
        text
    }

    /// The policy the file describes flying `lanes` flights in lockstep: networks through
    /// one batched pass ([`crate::batch`]), the other kinds as a copy per flight.
    pub fn to_batch_policy(
        &self,
        lanes: usize,
    ) -> Result<Box<dyn crate::BatchPolicy>, PolicyFileError> {
        let policy = self.to_policy()?;
        if let Some(batch) = policy.batched(lanes) {
            return Ok(batch);
        }
        Ok(Box::new(crate::EachAlone::new(
            (0..lanes)
                .map(|_| self.to_policy())
                .collect::<Result<Vec<_>, _>>()?,
        )))
    }

    /// The policy the file describes.
    pub fn to_policy(&self) -> Result<Box<dyn Policy>, PolicyFileError> {
        Ok(match self {
            PolicyFile::QTable(f) => {
                Box::new(QTablePolicy::new(f.spec.clone(), f.q_values.clone())?)
            }
            PolicyFile::Neural(f) => f.to_policy()?,
            PolicyFile::Heuristic(f) => Box::new(Heuristic::new(f.gains)?),
            PolicyFile::Expert(f) => Box::new(f.to_expert()?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn provenance() -> Provenance {
        Provenance {
            algorithm: "test".into(),
            seed: 7,
            hyperparameters: serde_json::json!({"alpha": 0.1, "episodes": 3}),
            git_revision: None,
            training_wall_secs: 1.25,
            training_steps: 100,
            created_by: "unit test".into(),
            benchmark: None,
        }
    }

    fn qtable_file() -> PolicyFile {
        let spec = QTableSpec::default();
        let q: Vec<f64> = (0..spec.state_count() * 9)
            .map(|i| (i as f64).sin() * 1e-3)
            .collect();
        PolicyFile::QTable(QTableFile::new(spec, q, provenance()))
    }

    fn neural_file() -> PolicyFile {
        let t = Topology::REPORT;
        let p: Vec<f32> = (0..t.parameter_count())
            .map(|i| (i as f32 * 0.37).cos())
            .collect();
        PolicyFile::Neural(NeuralFile::new(&Network::new(t, p).unwrap(), provenance()))
    }

    fn mlp_file() -> PolicyFile {
        let topology = MlpTopology {
            layers: vec![3, 5, 4, 2],
            hidden_activation: crate::neural::Activation::Relu,
        };
        let p: Vec<f32> = (0..topology.parameter_count())
            .map(|i| (i as f32 * 0.61).sin())
            .collect();
        let mlp = Mlp::new(topology, OutputActivation::Clip, p).unwrap();
        let features = [Feature::DxM, Feature::YM, Feature::LastThrustLeft];
        PolicyFile::Neural(NeuralFile::from_mlp(&mlp, &features, provenance()))
    }

    #[test]
    fn a_qtable_that_sees_the_edge_names_it_and_round_trips() {
        let spec = QTableSpec {
            x_edges_m: vec![-0.6, 0.6],
            y_edges_m: vec![-0.35, 0.35],
            ..QTableSpec::default()
        };
        let q = vec![0.25; spec.state_count() * 9];
        let file = PolicyFile::QTable(QTableFile::new(spec, q, provenance()));
        let text = file.to_json_string();
        assert!(
            text.contains("\"x_m\"") && text.contains("\"y_edges_m\""),
            "{text:.600}"
        );
        assert!(PolicyFile::from_json_str(&text).unwrap() == file);
        // The report's table writes neither field.
        assert!(!qtable_file().to_json_string().contains("\"x_edges_m\""));
        let unnamed = text.replacen("    \"x_m\",\n", "", 1);
        let error = PolicyFile::from_json_str(&unnamed).unwrap_err();
        assert!(error.to_string().contains("observation"), "{error}");
    }

    #[test]
    fn a_fenced_qtable_reads_its_position_round_trips_and_refuses_a_bad_fence() {
        let mut spec = QTableSpec::default();
        spec.actions.fence = Some(crate::qtable::EdgeFence::default());
        let q = vec![0.25; spec.state_count() * 9];
        let file = PolicyFile::QTable(QTableFile::new(spec, q, provenance()));
        let text = file.to_json_string();
        assert!(
            text.contains("\"y_m\"") && text.contains("\"brake_mps2\""),
            "{text:.600}"
        );
        assert!(PolicyFile::from_json_str(&text).unwrap() == file);
        assert!(!qtable_file().to_json_string().contains("\"fence\""));
        let negative = text.replacen("\"brake_mps2\": 0.25", "\"brake_mps2\": -0.25", 1);
        assert_ne!(negative, text);
        let error = PolicyFile::from_json_str(&negative).unwrap_err();
        assert!(
            error.to_string().contains("actions.fence.brake_mps2"),
            "{error}"
        );
        let unnamed = text
            .replacen("    \"y_m\"\n", "", 1)
            .replacen("\"x_m\",", "\"x_m\"", 1);
        let error = PolicyFile::from_json_str(&unnamed).unwrap_err();
        assert!(error.to_string().contains("observation"), "{error}");
    }

    /// Each `(from, to, named)`: `text` with `from` replaced by `to` is refused, the message
    /// naming `named`.
    fn refuses_each_damage_by_name(text: &str, damages: &[(&str, &str, &str)]) {
        for (from, to, named) in damages {
            let damaged = text.replacen(from, to, 1);
            assert_ne!(damaged, text, "{from} not in the file");
            let message = PolicyFile::from_json_str(&damaged).unwrap_err().to_string();
            assert!(message.contains(named), "{from} -> {to}: {message}");
        }
    }

    /// [`expert_file`] flying with the network of `network` (a neural file).
    fn guided_expert_file(network: PolicyFile, prefer_margin: f64) -> PolicyFile {
        let (PolicyFile::Expert(mut file), PolicyFile::Neural(network)) = (expert_file(), network)
        else {
            unreachable!()
        };
        file.guide = Some(ExpertGuide {
            prefer_margin,
            network,
        });
        PolicyFile::Expert(file)
    }

    fn expert_file() -> PolicyFile {
        PolicyFile::Expert(ExpertFile::new(PlannerConfig {
            look_ahead: 2,
            ..PlannerConfig::default()
        }))
    }

    #[test]
    fn expert_files_round_trip_and_refuse_damage_by_name() {
        let text = expert_file().to_json_string();
        assert!(PolicyFile::from_json_str(&text).unwrap() == expert_file());
        assert!(text.contains("\"upcoming_2_y_m\""), "{text}");
        // Replanning at hits is off and not written unless asked for.
        assert!(!text.contains("replan_at_hit_steps"), "{text}");
        let PolicyFile::Expert(mut hurried) = expert_file() else {
            unreachable!()
        };
        hurried.planner.replan_at_hit_steps = 8;
        let hurried = PolicyFile::Expert(hurried);
        let hurried_text = hurried.to_json_string();
        assert!(hurried_text.contains("\"replan_at_hit_steps\": 8"));
        assert!(PolicyFile::from_json_str(&hurried_text).unwrap() == hurried);
        let too_late = hurried_text.replacen(
            "\"replan_at_hit_steps\": 8",
            "\"replan_at_hit_steps\": 21",
            1,
        );
        let message = PolicyFile::from_json_str(&too_late)
            .unwrap_err()
            .to_string();
        assert!(message.contains("planner.replan_at_hit_steps"), "{message}");
        // The cost's optional weights are not written at 0, and round-trip when set.
        for key in ["thrust_change", "near_edge"] {
            assert!(!text.contains(key), "{key} written at 0: {text}");
        }
        let PolicyFile::Expert(mut weighted) = expert_file() else {
            unreachable!()
        };
        weighted.planner.weights.thrust_change = 0.4;
        weighted.planner.weights.near_edge_per_m_s = 1000.0;
        weighted.planner.weights.near_edge_band_m = 0.1;
        let weighted = PolicyFile::Expert(weighted);
        let weighted_text = weighted.to_json_string();
        for key in [
            "\"thrust_change\": 0.4",
            "\"near_edge_per_m_s\": 1000.0",
            "\"near_edge_band_m\": 0.1",
        ] {
            assert!(weighted_text.contains(key), "{key}: {weighted_text}");
        }
        assert!(PolicyFile::from_json_str(&weighted_text).unwrap() == weighted);
        let damages = [
            ("\"look_ahead\": 2", "\"look_ahead\": 3", "observation"),
            (
                "\"look_ahead\": 2",
                "\"look_ahead\": 9",
                "planner.look_ahead",
            ),
            ("\"samples\": 256", "\"samples\": 0", "planner.samples"),
            ("\"mass_kg\": 1.0", "\"mass_kg\": -1.0", "model"),
            ("\"horizon_knots\"", "\"horizon\"", "horizon"),
            ("\"thrust_right\"", "\"thrust_r\"", "action"),
        ];
        refuses_each_damage_by_name(&text, &damages);
    }

    #[test]
    fn guided_expert_files_round_trip_and_refuse_a_damaged_guide_by_name() {
        // No guide: none written.
        assert!(!expert_file().to_json_string().contains("guide"));
        let guided = guided_expert_file(mlp_file(), 8.0);
        let text = guided.to_json_string();
        assert!(PolicyFile::from_json_str(&text).unwrap() == guided);
        assert!(text.contains("\"prefer_margin\": 8.0"), "{text:.400}");
        let damages = [
            (
                "\"y_m\",\n        \"last",
                "\"altitude_m\",\n        \"last",
                "altitude_m",
            ),
            ("\"clip\"", "\"softmax\"", "output_activation"),
            ("          4,\n", "          6,\n", "parameters"),
            (
                "\"y_m\",\n        \"last",
                "\"next3_dx_m\",\n        \"last",
                "look_ahead",
            ),
            (
                "\"prefer_margin\": 8.0",
                "\"prefer_margin\": -8.0",
                "prefer_margin",
            ),
            ("\"prefer_margin\"", "\"margin\"", "margin"),
        ];
        refuses_each_damage_by_name(&text, &damages);
        // The report's 8-64-2 form is no guide.
        let text = guided_expert_file(neural_file(), 0.0).to_json_string();
        let message = PolicyFile::from_json_str(&text).unwrap_err().to_string();
        assert!(
            message.contains("guide.network") && message.contains("layers"),
            "{message}"
        );
    }

    #[test]
    fn mlp_files_round_trip_and_refuse_damage_by_name() {
        let text = mlp_file().to_json_string();
        assert!(text.contains("\"layers\": [\n      3,"), "{text}");
        assert!(PolicyFile::from_json_str(&text).unwrap() == mlp_file());
        let damages = [
            ("\"y_m\"", "\"altitude_m\"", "altitude_m"),
            ("\"clip\"", "\"softmax\"", "output_activation"),
            ("\"relu\"", "\"gelu\"", "gelu"),
            ("      4,\n", "      6,\n", "parameters"),
            ("      2\n    ]", "      3\n    ]", "topology.layers"),
            (
                "\"last_thrust_left\"",
                "\"last_thrust_left\", \"x_m\"",
                "observation",
            ),
            ("\"layers\"", "\"layer\"", "topology"),
        ];
        refuses_each_damage_by_name(&text, &damages);
        // The report's form keeps its strict names: an MLP's observation list is refused there.
        let report = neural_file().to_json_string();
        let err =
            PolicyFile::from_json_str(&report.replacen("\"dx_m\"", "\"x_m\"", 1)).unwrap_err();
        assert!(err.to_string().contains("observation"), "{err}");
    }

    fn heuristic_file() -> PolicyFile {
        PolicyFile::Heuristic(HeuristicFile {
            format_version: FORMAT_VERSION,
            gains: HeuristicGains::default(),
        })
    }

    #[test]
    fn save_load_save_gives_the_same_bytes() {
        for file in [
            qtable_file(),
            neural_file(),
            mlp_file(),
            heuristic_file(),
            expert_file(),
        ] {
            let first = file.to_json_string();
            let loaded = PolicyFile::from_json_str(&first).unwrap();
            assert!(
                loaded == file,
                "{} file changed in the round trip",
                file.kind()
            );
            assert_eq!(loaded.to_json_string(), first);
            assert!(first.starts_with("{\n  \"kind\": "), "kind comes first");
        }
    }

    #[test]
    fn truncated_and_corrupted_files_are_refused() {
        let text = neural_file().to_json_string();
        for cut in [0, 1, text.len() / 3, text.len() - 3] {
            assert!(
                PolicyFile::from_json_str(&text[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        // 1e999 is not a JSON number serde_json reads (a syntax error, not a finiteness one).
        let nan = text.replacen("\"parameters\": [\n", "\"parameters\": [\n    1e999,\n", 1);
        assert!(matches!(
            PolicyFile::from_json_str(&nan),
            Err(PolicyFileError::Json(_))
        ));
    }

    /// The one route to a non-finite number in a valid JSON file: 1e39 is a fine f64 but
    /// overflows the network's f32 parameters to inf. The finiteness check must catch it.
    #[test]
    fn a_parameter_overflowing_f32_is_refused_by_the_finiteness_check() {
        let text = neural_file().to_json_string();
        let first = text.find("\"parameters\": [\n").unwrap();
        let start = text[first..].find('\n').unwrap() + first + 1;
        let end = text[start..].find(',').unwrap() + start;
        let overflow = format!("{}    1e39{}", &text[..start], &text[end..]);
        let error = PolicyFile::from_json_str(&overflow).unwrap_err();
        assert!(
            error.to_string().contains("parameter 0 is not finite"),
            "{error}"
        );
    }

    #[test]
    fn observation_and_action_names_must_be_the_kinds_own() {
        let neural = neural_file().to_json_string();
        let renamed = neural.replacen("\"dx_m\"", "\"x_m\"", 1);
        assert_ne!(renamed, neural);
        let err = PolicyFile::from_json_str(&renamed).unwrap_err();
        assert!(err.to_string().contains("observation"), "{err}");
        let qtable = qtable_file().to_json_string();
        let reordered = qtable.replacen("\"up\"", "\"upp\"", 1);
        assert_ne!(reordered, qtable);
        let err = PolicyFile::from_json_str(&reordered).unwrap_err();
        assert!(err.to_string().contains("action"), "{err}");
    }

    #[test]
    fn provenance_is_there_for_trained_kinds_only() {
        let mut file = neural_file();
        assert_eq!(file.provenance().map(|p| p.seed), Some(7));
        file.provenance_mut().unwrap().seed = 8;
        assert_eq!(file.provenance().map(|p| p.seed), Some(8));
        let mut table = qtable_file();
        assert_eq!(
            table.provenance().map(|p| p.algorithm.as_str()),
            Some("test")
        );
        assert!(table.provenance_mut().is_some());
        let mut heuristic = heuristic_file();
        assert!(heuristic.provenance().is_none() && heuristic.provenance_mut().is_none());
    }

    #[test]
    fn wrong_kind_version_and_shape_are_named() {
        let text = qtable_file().to_json_string();
        let err =
            PolicyFile::from_json_str(&text.replacen("\"qtable\"", "\"lookup\"", 1)).unwrap_err();
        assert!(err.to_string().contains("lookup"), "{err}");
        let err = PolicyFile::from_json_str(&text.replacen(
            "\"format_version\": 1",
            "\"format_version\": 2",
            1,
        ))
        .unwrap_err();
        assert!(err.to_string().contains("format_version"), "{err}");
        let short = text.replacen("\"q_values\": [\n", "\"q_values\": [\n    0.5,\n", 1);
        let err = PolicyFile::from_json_str(&short).unwrap_err();
        assert!(err.to_string().contains("q_values"), "{err}");
        // A neural file's body under the Q-table's kind: the fields say why.
        let neural = neural_file()
            .to_json_string()
            .replacen("\"neural\"", "\"qtable\"", 1);
        let err = PolicyFile::from_json_str(&neural).unwrap_err();
        assert!(err.to_string().contains("qtable policy"), "{err}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// A valid file with one byte changed or cut: refused or still a valid policy, never
        /// a panic.
        #[test]
        fn damaged_files_are_refused_or_valid(at in 0usize..20_000, byte in proptest::num::u8::ANY, cut in proptest::bool::ANY) {
            let text = neural_file().to_json_string();
            let mut bytes = text.into_bytes();
            let at = at % bytes.len();
            if cut { bytes.truncate(at) } else { bytes[at] = byte }
            let text = String::from_utf8_lossy(&bytes);
            if let Ok(file) = PolicyFile::from_json_str(&text) {
                proptest::prop_assert!(file.to_policy().is_ok());
            }
        }
    }

    #[test]
    fn loaded_policies_fly() {
        for file in [
            qtable_file(),
            neural_file(),
            mlp_file(),
            heuristic_file(),
            expert_file(),
        ] {
            let mut policy = file.to_policy().unwrap();
            assert_eq!(policy.name(), file.kind());
            let t = policy.act(&crate::Observation {
                state: vehicle_sim::State::START,
                target: vehicle_sim::Target::new(0.3, 0.1),
                upcoming: crate::observation::Upcoming::NONE,
                wind_mps: [0.0; 2],
                position_sigma_m: 0.0,
            });
            assert!((0.0..=1.0).contains(&t.left) && (0.0..=1.0).contains(&t.right));
        }
    }
}
