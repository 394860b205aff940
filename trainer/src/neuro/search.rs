//! How a generation moves the parameters: the report's keep-the-best random search, or an
//! antithetic evolution strategy with centred ranks and Adam.

use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use super::config::NeuroConfig;
use super::fitness::Fitness;
use crate::streams;

/// Scores a generation's candidates (parameter vectors), one fitness each, in order.
pub type Score<'a> = dyn Fn(&[Vec<f32>]) -> Vec<Fitness> + Sync + 'a;

/// What one generation did.
#[derive(Debug)]
pub struct GenerationStep {
    /// Model steps flown.
    pub steps: u64,
    /// What the curve shows: the kept network's fitness (random search), or the average of
    /// the candidates' (ES: the mean itself is not flown).
    pub reported: Reported,
    /// Random search: a candidate replaced the incumbent (ES: always false, the mean moves
    /// every generation).
    pub improved: bool,
}

/// A generation's fitness as its curve point shows it: hits and reward summed over its
/// flights, of one network or averaged over the candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reported {
    pub hits: f64,
    pub reward: f64,
}

impl Reported {
    fn of(fitness: Fitness) -> Self {
        Self {
            hits: fitness.hits as f64,
            reward: fitness.reward,
        }
    }

    /// The candidates' average (0 for none). A diverged candidate's -inf reward makes the
    /// average -inf, as it made the generation's.
    fn average(flown: &[Fitness]) -> Self {
        let count = flown.len().max(1) as f64;
        Self {
            hits: flown.iter().map(|f| f.hits as f64).sum::<f64>() / count,
            reward: flown.iter().map(|f| f.reward).sum::<f64>() / count,
        }
    }
}

/// The report's generation: n uniform mutants of `best`; the best of them replaces it if it
/// beats `best` on the same flights.
pub(super) fn random_search_step(
    config: &NeuroConfig,
    best: &mut Vec<f32>,
    mutation: f64,
    stream0: u64,
    score: &Score<'_>,
) -> GenerationStep {
    // The incumbent first, then the mutants.
    let candidates: Vec<Vec<f32>> = (0..=config.candidates)
        .into_par_iter()
        .map(|index| {
            if index == 0 {
                return best.clone();
            }
            let mut rng = streams::rng(config.seed, stream0 + index as u64);
            let half_width = mutation as f32;
            best.iter()
                .map(|p| p + rng.random_range(-half_width..=half_width))
                .collect()
        })
        .collect();
    let results: Vec<(Fitness, Option<Vec<f32>>)> = score(&candidates)
        .into_iter()
        .zip(candidates)
        .enumerate()
        .map(|(index, (fitness, params))| (fitness, (index > 0).then_some(params)))
        .collect();
    let steps = results.iter().map(|(f, _)| f.steps).sum::<u64>();
    let incumbent_fitness = results[0].0;
    // The first of the best candidates (lowest index) wins ties: deterministic.
    let mut winner: Option<usize> = None;
    for (index, (f, _)) in results.iter().enumerate().skip(1) {
        let to_beat = winner.map_or(incumbent_fitness.reward, |w| results[w].0.reward);
        if f.reward > to_beat {
            winner = Some(index);
        }
    }
    let reported = Reported::of(winner.map_or(incumbent_fitness, |w| results[w].0));
    if let Some(params) = winner.and_then(|w| results[w].1.as_ref()) {
        best.clone_from(params);
    }
    GenerationStep {
        steps,
        reported,
        improved: winner.is_some(),
    }
}

/// Adam's running moments (Kingma & Ba 2015), one per parameter.
#[derive(Debug, Clone)]
pub struct Adam {
    first: Vec<f64>,
    second: Vec<f64>,
    steps: i32,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPSILON: f64 = 1e-8;

    pub fn new(count: usize) -> Self {
        Self {
            first: vec![0.0; count],
            second: vec![0.0; count],
            steps: 0,
        }
    }

    /// Moves `params` up `gradient` by about `learning_rate` per parameter.
    fn ascend(&mut self, params: &mut [f32], gradient: &[f64], learning_rate: f64) {
        self.steps += 1;
        let correction1 = 1.0 - Self::BETA1.powi(self.steps);
        let correction2 = 1.0 - Self::BETA2.powi(self.steps);
        for (i, (p, g)) in params.iter_mut().zip(gradient).enumerate() {
            self.first[i] = Self::BETA1 * self.first[i] + (1.0 - Self::BETA1) * g;
            self.second[i] = Self::BETA2 * self.second[i] + (1.0 - Self::BETA2) * g * g;
            let first = self.first[i] / correction1;
            let second = self.second[i] / correction2;
            *p += (learning_rate * first / (second.sqrt() + Self::EPSILON)) as f32;
        }
    }
}

/// Centred ranks in [-0.5, 0.5] (ties broken by index): the ES weights, immune to the scale
/// and outliers of the raw rewards.
fn centred_ranks(rewards: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..rewards.len()).collect();
    order.sort_by(|&a, &b| rewards[a].total_cmp(&rewards[b]).then(a.cmp(&b)));
    let mut ranks = vec![0.0; rewards.len()];
    let top = (rewards.len().max(2) - 1) as f64;
    for (rank, index) in order.into_iter().enumerate() {
        ranks[index] = rank as f64 / top - 0.5;
    }
    ranks
}

/// One ES generation: n/2 antithetic pairs around `mean`, then an Adam step along the
/// rank-weighted perturbations. Perturbation `pair` draws from stream `stream0 + 1 + pair` of
/// `seed`. The mean itself is not flown: its fitness moves nothing, and flying it took a
/// pass of eight lanes for one flight (a seventh of `neural.toml`'s generation).
/// `score` gets the candidates in pair order, each pair's + then - perturbation.
pub fn es_step(
    pairs: usize,
    seed: u64,
    mean: &mut [f32],
    adam: &mut Adam,
    (sigma, learning_rate): (f64, f64),
    stream0: u64,
    score: &Score<'_>,
) -> GenerationStep {
    let count = mean.len();
    // One perturbation per pair, drawn once (each is used by both signs and the gradient).
    let noises: Vec<Vec<f64>> = (0..pairs)
        .map(|pair| {
            let mut rng = streams::rng(seed, stream0 + 1 + pair as u64);
            (0..count).map(|_| rng.sample(StandardNormal)).collect()
        })
        .collect();
    let candidates: Vec<Vec<f32>> = (0..2 * pairs)
        .map(|index| {
            let sign = if index % 2 == 0 { 1.0 } else { -1.0 };
            let epsilon = &noises[index / 2];
            mean.iter()
                .zip(epsilon)
                .map(|(&p, &e)| (f64::from(p) + sign * sigma * e) as f32)
                .collect()
        })
        .collect();
    let flown = score(&candidates);
    let steps = flown.iter().map(|f| f.steps).sum::<u64>();
    // A diverged flight scores -inf; ranks order it last without poisoning the arithmetic.
    let ranks = centred_ranks(&flown.iter().map(|f| f.reward).collect::<Vec<_>>());
    let mut gradient = vec![0.0f64; count];
    for (pair, epsilon) in noises.iter().enumerate() {
        let weight = ranks[2 * pair] - ranks[2 * pair + 1];
        if weight == 0.0 {
            continue;
        }
        for (g, e) in gradient.iter_mut().zip(epsilon) {
            *g += weight * e;
        }
    }
    let scale = 1.0 / (2.0 * pairs as f64 * sigma);
    gradient.iter_mut().for_each(|g| *g *= scale);
    adam.ascend(mean, &gradient, learning_rate);
    GenerationStep {
        steps,
        reported: Reported::average(&flown),
        improved: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_ranks_span_minus_half_to_half_whatever_the_scale() {
        let ranks = centred_ranks(&[3.0, f64::NEG_INFINITY, 1e9, 3.0]);
        let expected = [-1.0 / 6.0, -0.5, 0.5, 1.0 / 6.0];
        for (rank, want) in ranks.iter().zip(expected) {
            assert!((rank - want).abs() < 1e-12, "{ranks:?}");
        }
    }

    #[test]
    fn es_climbs_a_known_gradient() {
        // Fitness = -(distance of the parameters from 0.3): ES should move every one towards it.
        let count = 24;
        let mut mean = vec![0.0f32; count];
        let mut adam = Adam::new(count);
        let score = |candidates: &[Vec<f32>]| {
            candidates
                .iter()
                .map(|params| Fitness {
                    reward: -params
                        .iter()
                        .map(|&p| (f64::from(p) - 0.3).powi(2))
                        .sum::<f64>(),
                    hits: 0,
                    steps: 1,
                })
                .collect()
        };
        for generation in 0..300 {
            es_step(
                20,
                7,
                &mut mean,
                &mut adam,
                (0.05, 0.01),
                generation * 100,
                &score,
            );
        }
        assert!(mean.iter().all(|&p| (p - 0.3).abs() < 0.05), "{mean:?}");
    }
}
