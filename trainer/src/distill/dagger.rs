//! The DAgger rounds: each round's training flights labelled by the teacher (flown by the
//! teacher, then more and more by the student), added to all labels so far, and the network
//! fitted to them.

use policy::{Expert, Feature, MlpPolicy};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use vehicle_sim::SimConfig;
use vehicle_sim::targets::{TargetArea, generate_with};

use super::DistillConfig;
use super::label::{Labelled, Pilots, label_flight};
use super::regress::{Normalizer, Regressor};
use crate::flight::FlightWorld;
use crate::streams;

/// What a round gave: the fit's last error and the share of knots the teacher flew.
pub(super) struct Round {
    pub error: f64,
    pub teacher_share: f64,
}

/// The labels so far and the network fitted to them.
pub(super) struct Dagger<'a> {
    config: &'a DistillConfig,
    sim: &'a SimConfig,
    area: TargetArea,
    features: &'a [Feature],
    teacher: &'a Expert,
    /// The teacher of the flights in the configured world when it knows their motors.
    motors_teacher: Option<&'a Expert>,
    flight_steps: u64,
    inputs: Vec<f32>,
    labels: Vec<f32>,
    regressor: Option<Regressor>,
    /// Model steps of the training flights (the teacher's rollouts apart).
    pub steps: u64,
    /// Model steps of the teacher's rollouts.
    pub teacher_steps: u64,
}

impl<'a> Dagger<'a> {
    pub fn new(
        config: &'a DistillConfig,
        sim: &'a SimConfig,
        area: TargetArea,
        features: &'a [Feature],
        teacher: &'a Expert,
        motors_teacher: Option<&'a Expert>,
    ) -> Self {
        Self {
            config,
            sim,
            area,
            features,
            teacher,
            motors_teacher,
            flight_steps: crate::eval::step_count(config.flight_secs, sim.model.dt_secs),
            inputs: Vec::new(),
            labels: Vec::new(),
            regressor: None,
            steps: 0,
            teacher_steps: 0,
        }
    }

    /// Round `round`: its flights' targets from `targets_rng`, the teacher flying a share
    /// `teacher_share^round` of the knots, the labels added, then the network fitted to all of
    /// them (its first fit also standardises the inputs, from `fit_rng` as the epochs).
    pub fn round(
        &mut self,
        round: usize,
        targets_rng: &mut ChaCha8Rng,
        fit_rng: &mut ChaCha8Rng,
    ) -> Round {
        let config = self.config;
        let teacher_share = config.teacher_share.powi(round as i32);
        let flights: Vec<_> = (0..config.flights_per_round)
            .map(|i| {
                let mut targets = generate_with(targets_rng, config.targets_per_flight, self.area);
                if let Some(edge) = &config.edge_targets {
                    edge.apply(targets_rng, &mut targets, self.area);
                }
                let stream = streams::distill_flight(round, i, config.flights_per_round);
                let mut mix = streams::rng(config.seed, stream);
                let world = FlightWorld::draw(&self.sim.disturbances, config.calm_share, &mut mix);
                (targets, mix, world)
            })
            .collect();
        let learner = self.regressor.as_ref().and_then(Regressor::to_mlp);
        let data: Vec<Labelled> = flights
            .into_par_iter()
            .map(|(targets, mix, world)| {
                let student = learner
                    .clone()
                    .and_then(|mlp| MlpPolicy::new(mlp, self.features.to_vec()).ok());
                let flight_teacher = match world {
                    FlightWorld::StillAir => None,
                    _ => self.motors_teacher.cloned(),
                };
                let pilots = Pilots {
                    teacher: self.teacher.clone(),
                    flight_teacher,
                    student,
                    teacher_share,
                    mix,
                };
                label_flight(
                    config,
                    self.sim,
                    &targets,
                    pilots,
                    self.features,
                    self.flight_steps,
                    world,
                )
            })
            .collect();
        for flight in data {
            self.inputs.extend(flight.inputs);
            self.labels.extend(flight.labels);
            self.steps += flight.steps;
            self.teacher_steps += flight.teacher_steps;
        }
        let error = self.fit(fit_rng);
        Round {
            error,
            teacher_share,
        }
    }

    /// `epochs` passes over all labels, the step falling geometrically; the last one's error.
    fn fit(&mut self, fit_rng: &mut ChaCha8Rng) -> f64 {
        let config = self.config;
        let (inputs, labels) = (&self.inputs, &self.labels);
        let width = self.features.len();
        let net = self.regressor.get_or_insert_with(|| {
            Regressor::new(
                config.layers(),
                config.hidden_activation,
                Normalizer::fit(inputs, width),
                fit_rng,
            )
        });
        let mut error = 0.0;
        for epoch in 0..config.epochs {
            let rate = super::geometric_rate(
                (config.learning_rate, config.learning_rate_end),
                epoch as u64,
                config.epochs as u64,
            );
            error = net.epoch(inputs, labels, config.batch, rate as f32, fit_rng);
        }
        error
    }

    /// The network fitted last (none before the first round).
    pub fn network(&self) -> Option<&Regressor> {
        self.regressor.as_ref()
    }

    /// Labelled states so far.
    pub fn label_count(&self) -> usize {
        self.labels.len() / 2
    }
}
