//! Where every random number of the trainer comes from: ChaCha8 generators fixed by a seed and
//! a stream number, laid out here so no two purposes share a stream.
//!
//! - stream 0: `vehicle_sim::targets::generate`, the evaluation and validation sets.
//! - [`TRAINING`] (1): Q-learning's targets and exploration; neuroevolution's targets, flight
//!   delays and selection sets.
//! - distillation: [`DISTILL_FIT`] (2) its weights and shuffles, [`DISTILL_SELECTION`] (3)
//!   its selection sets, then one stream per training flight ([`distill_flight`]).
//! - neuroevolution from [`TRAINING`] + 1 on: per restart, its initial weights
//!   ([`neuro_init`]), then per generation a block of candidates + 1 streams
//!   ([`neuro_generation`]), one per candidate (random search) or per pair (ES).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Separates training from `targets::generate` (stream 0), so that a training seed can never
/// replay an evaluation set made with the same number.
pub const TRAINING: u64 = 1;

/// Distillation (its own runs, so its streams may reuse neuroevolution's numbers): the
/// initial weights and minibatch shuffles.
pub const DISTILL_FIT: u64 = TRAINING + 1;
/// Distillation's selection sets (120 s flights that pick the round kept).
pub const DISTILL_SELECTION: u64 = TRAINING + 2;

/// The stream of distillation round `round`'s flight `flight`: who flies each knot.
pub fn distill_flight(round: usize, flight: usize, flights_per_round: usize) -> u64 {
    DISTILL_SELECTION + 1 + (round * flights_per_round + flight) as u64
}

/// The generator of `stream` under `seed`.
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Streams one neuroevolution restart uses: 1 for its start + 1 per generation, each a block
/// of `candidates + 1`.
fn neuro_restart_base(restart: u64, generations_per_restart: u64, candidates: usize) -> u64 {
    TRAINING + 1 + restart * (generations_per_restart + 1) * (candidates as u64 + 1)
}

/// The stream of a restart's initial weights.
pub fn neuro_init(restart: u64, generations_per_restart: u64, candidates: usize) -> u64 {
    neuro_restart_base(restart, generations_per_restart, candidates)
}

/// The first stream of a generation's block; candidate (or pair) `i` uses this + `i`
/// (random search: i in 1..=candidates; ES: pair p uses this + 1 + p).
pub fn neuro_generation(
    restart: u64,
    generation: u64,
    generations_per_restart: u64,
    candidates: usize,
) -> u64 {
    neuro_restart_base(restart, generations_per_restart, candidates)
        + (generation + 1) * (candidates as u64 + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neuro_blocks_do_not_overlap() {
        let (per_restart, candidates) = (5, 4);
        let mut used = std::collections::BTreeSet::new();
        for restart in 0..3 {
            assert!(used.insert(neuro_init(restart, per_restart, candidates)));
            for generation in 0..per_restart {
                let first = neuro_generation(restart, generation, per_restart, candidates);
                for i in 1..=candidates as u64 {
                    assert!(used.insert(first + i), "stream {} twice", first + i);
                }
            }
        }
        assert!(!used.contains(&TRAINING) && !used.contains(&0));
    }
}
