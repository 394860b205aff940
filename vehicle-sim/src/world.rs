//! The world a flight happens in: the seed's screen as bounds, the hit test, and the queue of
//! targets consumed in order.

use serde::{Deserialize, Serialize};

use crate::model::State;
use crate::targets::Target;

/// Bounds and hit radius. Defaults are the seed's screen and target size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct World {
    /// Left edge of the screen, m. Seed: -0.75.
    pub x_min_m: f64,
    /// Right edge of the screen, m. Seed: 0.75.
    pub x_max_m: f64,
    /// Bottom edge of the screen, m. Seed: -0.5.
    pub y_min_m: f64,
    /// Top edge of the screen, m. Seed: 0.5.
    pub y_max_m: f64,
    /// A target is hit when the distance after a step is strictly below this, m. Seed: 0.1.
    pub hit_radius_m: f64,
}

impl Default for World {
    fn default() -> Self {
        Self {
            x_min_m: -0.75,
            x_max_m: 0.75,
            y_min_m: -0.5,
            y_max_m: 0.5,
            hit_radius_m: 0.1,
        }
    }
}

impl World {
    /// True while the drone is on the screen (edges included).
    // `#[inline]` on these small tests: the planners call them after every model step of
    // every rollout, from another crate.
    #[inline]
    pub fn in_bounds(&self, state: &State) -> bool {
        self.contains(state.x_m, state.y_m)
    }

    /// True when the point lies on the screen (edges included).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        (self.x_min_m..=self.x_max_m).contains(&x_m) && (self.y_min_m..=self.y_max_m).contains(&y_m)
    }

    /// How far outside the screen `state` is, m: the larger of its distances past an x edge
    /// and past a y edge, 0 on the screen, infinite for a state that is not finite.
    pub fn outside_by_m(&self, state: &State) -> f64 {
        if !state.is_finite() {
            return f64::INFINITY;
        }
        let dx = (self.x_min_m - state.x_m).max(state.x_m - self.x_max_m);
        let dy = (self.y_min_m - state.y_m).max(state.y_m - self.y_max_m);
        dx.max(dy).max(0.0)
    }

    /// The screen shrunk by `band_m` on every side, its edges computed once: its
    /// [`Band::depth_m`] is what a planner may charge for flying close to an edge.
    #[inline]
    pub fn band(&self, band_m: f64) -> Band {
        Band {
            x_min_m: self.x_min_m + band_m,
            x_max_m: self.x_max_m - band_m,
            y_min_m: self.y_min_m + band_m,
            y_max_m: self.y_max_m - band_m,
        }
    }

    /// The seed's hit test: Euclidean distance strictly below `radius_m`.
    #[inline]
    pub fn is_within(state: &State, target: Target, radius_m: f64) -> bool {
        Self::distance_m(state, target) < radius_m
    }

    /// The distance the hit test measures, m: the one definition, so a planner's cost that
    /// also needs it computes it once.
    #[inline]
    pub fn distance_m(state: &State, target: Target) -> f64 {
        // sqrt(dx²+dy²) rather than hypot: the same rounding as the seed at the boundary.
        Self::squared_distance_m2(state, target).sqrt()
    }

    /// The square under [`World::distance_m`]'s root, m².
    #[inline]
    pub fn squared_distance_m2(state: &State, target: Target) -> f64 {
        let dx = state.x_m - target.x_m;
        let dy = state.y_m - target.y_m;
        dx * dx + dy * dy
    }

    /// The seed's hit test with this world's radius.
    #[inline]
    pub fn is_hit(&self, state: &State, target: Target) -> bool {
        Self::is_within(state, target, self.hit_radius_m)
    }
}

/// [`World::is_within`] for one radius without its square root: the squared distance is
/// compared with the least square whose root reaches the radius. The root is correctly
/// rounded and so never decreases as the square grows: below that square every root is
/// below the radius, and from it on none is, so the answer is the seed's for every state
/// (NaN included). Every offline flight tests a hit every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HitTest {
    radius_m: f64,
    below_m2: f64,
}

impl HitTest {
    pub fn new(radius_m: f64) -> Self {
        let below_m2 = if radius_m > 0.0 {
            // r² is within an ulp or two of the least square whose root reaches r.
            let mut s = radius_m * radius_m;
            while s > 0.0 && s.next_down().sqrt() >= radius_m {
                s = s.next_down();
            }
            while s.sqrt() < radius_m {
                s = s.next_up();
            }
            s
        } else {
            // No root is below a radius of 0 or less, nor below NaN; no square below 0
            // (or NaN) either.
            radius_m.max(0.0)
        };
        Self { radius_m, below_m2 }
    }

    /// `World::is_within(state, target, radius_m)`, bit for bit.
    #[inline]
    pub fn is_within(&self, state: &State, target: Target) -> bool {
        World::squared_distance_m2(state, target) < self.below_m2
    }

    /// The square a hit's squared distance ([`World::squared_distance_m2`]) is below: for
    /// tests of many states side by side.
    #[inline]
    pub fn below_m2(&self) -> f64 {
        self.below_m2
    }
}

/// The screen shrunk by a band along its edges ([`World::band`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    x_min_m: f64,
    x_max_m: f64,
    y_min_m: f64,
    y_max_m: f64,
}

impl Band {
    /// Whether the point is inside the shrunk screen (its edges included): depth 0.
    #[inline(always)]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        // `&`, not `&&`: no branches, so lanes of points compare side by side.
        (self.x_min_m <= x_m)
            & (x_m <= self.x_max_m)
            & (self.y_min_m <= y_m)
            & (y_m <= self.y_max_m)
    }

    /// How far the point lies outside the shrunk screen, m: 0 inside it, growing through the
    /// band along the screen's edges and on beyond them.
    #[inline]
    pub fn depth_m(&self, x_m: f64, y_m: f64) -> f64 {
        // Inside, where a planner's rollouts mostly are, four comparisons say 0.
        if self.contains(x_m, y_m) {
            return 0.0;
        }
        let outside = |v: f64, min: f64, max: f64| (min - v).max(v - max).max(0.0);
        let dx = outside(x_m, self.x_min_m, self.x_max_m);
        let dy = outside(y_m, self.y_min_m, self.y_max_m);
        // Along one edge the depth is that offset (the square root of its square is exact, so
        // the same bits): a planner asks after every model step, and rarely at a corner.
        if dy == 0.0 {
            dx
        } else if dx == 0.0 {
            dy
        } else {
            (dx * dx + dy * dy).sqrt()
        }
    }
}

/// Targets consumed in order, as the seed's `target_coordinates` list.
#[derive(Debug, Clone)]
pub struct TargetQueue<'a> {
    targets: &'a [Target],
    next: usize,
    end: Target,
    /// The hit test of the last world updated with, made again if its radius changes.
    hit: HitTest,
}

impl<'a> TargetQueue<'a> {
    pub fn new(targets: &'a [Target]) -> Self {
        Self {
            targets,
            next: 0,
            end: Target::ORIGIN,
            hit: HitTest::new(World::default().hit_radius_m),
        }
    }

    /// The same queue aiming at `end` once every target is hit (the seed: the origin; an
    /// autopilot's mission: its last waypoint, where it holds).
    pub fn ending_at(mut self, end: Target) -> Self {
        self.end = end;
        self
    }

    /// What is aimed at once every target is hit.
    pub fn end(&self) -> Target {
        self.end
    }

    /// The whole list, hit or not.
    pub fn targets(&self) -> &'a [Target] {
        self.targets
    }

    /// The target being chased, or `None` once every target was hit.
    pub fn current(&self) -> Option<Target> {
        self.targets.get(self.next).copied()
    }

    /// What the seed aims at: the current target, or the origin (the end) once the list is
    /// used up.
    pub fn aim(&self) -> Target {
        self.current().unwrap_or(self.end)
    }

    /// Targets hit so far.
    pub fn hits(&self) -> usize {
        self.next
    }

    /// True once every target was hit.
    pub fn is_exhausted(&self) -> bool {
        self.next >= self.targets.len()
    }

    /// A new radius's hit test, out of the line every step runs.
    #[cold]
    #[inline(never)]
    fn retest(&mut self, radius_m: f64) {
        self.hit = HitTest::new(radius_m);
    }

    /// Applies the seed's post-step rule: if the state is within the hit radius of the
    /// current target, that target is consumed. Returns whether it was.
    #[inline]
    pub fn update(&mut self, world: &World, state: &State) -> bool {
        if self.hit.radius_m.to_bits() != world.hit_radius_m.to_bits() {
            self.retest(world.hit_radius_m);
        }
        match self.current() {
            Some(target) if self.hit.is_within(state, target) => {
                self.next += 1;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_by_measures_from_the_nearest_edge() {
        let world = World::default();
        let at = |x_m, y_m| State {
            x_m,
            y_m,
            ..State::START
        };
        assert_eq!(world.outside_by_m(&at(0.0, 0.0)), 0.0);
        assert!((world.outside_by_m(&at(0.95, 0.0)) - 0.2).abs() < 1e-12);
        assert!((world.outside_by_m(&at(0.0, -0.8)) - 0.3).abs() < 1e-12);
        // Beyond the other two edges.
        assert!((world.outside_by_m(&at(-0.95, 0.0)) - 0.2).abs() < 1e-12);
        assert!((world.outside_by_m(&at(0.0, 0.8)) - 0.3).abs() < 1e-12);
        assert_eq!(world.outside_by_m(&at(f64::NAN, 0.0)), f64::INFINITY);
    }

    #[test]
    fn hit_is_strictly_inside_the_radius() {
        let world = World::default();
        let at = |x_m| State {
            x_m,
            ..State::START
        };
        let target = Target::new(0.0, 0.0);
        assert!(world.is_hit(&at(0.099), target));
        assert!(!world.is_hit(&at(0.1), target));
        // Both axes count, squared: (0.08, 0.08) is 0.113 m away, (0, 0.09) 0.09 m.
        let off = |x_m, y_m| State {
            x_m,
            y_m,
            ..State::START
        };
        assert!(!world.is_hit(&off(0.08, 0.08), target));
        assert!(world.is_hit(&off(0.0, 0.09), target));
        assert!(world.is_hit(&off(-0.06, -0.07), target));
        assert!(
            !World::is_within(&off(0.3, 0.4), Target::ORIGIN, 0.5),
            "0.5 m exactly"
        );
        assert!(World::is_within(&off(0.3, 0.4), Target::ORIGIN, 0.5001));
    }

    /// The test without the root answers as the seed's, at and around the boundary square
    /// of every radius and for any offset.
    #[test]
    fn a_hit_test_without_the_root_is_the_seeds() {
        let at = |x_m, y_m| State {
            x_m,
            y_m,
            ..State::START
        };
        let radii = [0.1, 0.05, 0.3, 1e-3, 1.0, 7.0, 1e-160, 1e160, f64::MAX];
        let odd = [0.0, -0.0, -0.1, f64::NAN, f64::INFINITY, f64::MIN_POSITIVE];
        for radius_m in radii.into_iter().chain(odd) {
            let hit = HitTest::new(radius_m);
            let mut square = hit.below_m2;
            for _ in 0..3 {
                square = square.next_down();
            }
            // Squares around the threshold, as offsets along x from the origin.
            for _ in 0..7 {
                let state = at(square.sqrt(), 0.0);
                assert_eq!(
                    hit.is_within(&state, Target::ORIGIN),
                    World::is_within(&state, Target::ORIGIN, radius_m),
                    "radius {radius_m}, square {square:e}"
                );
                square = square.next_up();
            }
            for state in [at(f64::NAN, 0.0), at(f64::INFINITY, 0.0), at(0.0, 0.0)] {
                assert_eq!(
                    hit.is_within(&state, Target::ORIGIN),
                    World::is_within(&state, Target::ORIGIN, radius_m),
                    "radius {radius_m}, {state:?}"
                );
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn any_offset_hits_as_the_seeds_test(
            x_m in -1.0f64..1.0,
            y_m in -1.0f64..1.0,
            target_x_m in -1.0f64..1.0,
            radius_m in 0.0f64..2.0,
        ) {
            let state = State { x_m, y_m, ..State::START };
            let target = Target::new(target_x_m, 0.25);
            proptest::prop_assert_eq!(
                HitTest::new(radius_m).is_within(&state, target),
                World::is_within(&state, target, radius_m)
            );
        }
    }

    #[test]
    fn queue_consumes_in_order_and_then_aims_at_the_origin() {
        let world = World::default();
        let targets = [Target::new(0.05, 0.0), Target::new(0.5, 0.3)];
        let mut queue = TargetQueue::new(&targets);
        assert!(!queue.is_exhausted());
        assert!(queue.update(&world, &State::START));
        assert!(!queue.is_exhausted(), "one left");
        assert_eq!(queue.current(), Some(targets[1]));
        assert!(
            !queue.update(&world, &State::START),
            "second target is far away"
        );
        let there = State {
            x_m: 0.5,
            y_m: 0.3,
            ..State::START
        };
        assert!(queue.update(&world, &there));
        assert!(queue.is_exhausted());
        assert_eq!(queue.aim(), Target::ORIGIN);
        assert!(
            !queue.update(&world, &State::START),
            "no hits after the last target"
        );
        assert_eq!(queue.hits(), 2);
    }

    #[test]
    fn the_depth_into_a_band_is_the_distance_outside_the_shrunk_screen() {
        let world = World::default();
        let band = world.band(0.1);
        let depth = |x, y| band.depth_m(x, y);
        assert_eq!(depth(0.0, 0.0), 0.0);
        assert_eq!(depth(0.65, 0.4), 0.0, "the band's inner corner");
        assert_eq!(
            depth(world.x_max_m - 0.1, 0.0),
            0.0,
            "on the band's inner edge"
        );
        assert_eq!(
            depth(f64::NAN, 0.0),
            0.0,
            "not a point, no charge (as before the Band)"
        );
        assert!((depth(0.70, 0.0) - 0.05).abs() < 1e-12);
        assert!((depth(0.0, -0.48) - 0.08).abs() < 1e-12);
        assert!(
            (depth(-0.80, 0.0) - 0.15).abs() < 1e-12,
            "beyond the edge it keeps growing"
        );
        assert!(
            (depth(0.68, 0.44) - 0.05).abs() < 1e-12,
            "a corner: 0.03 and 0.04 apart"
        );
    }

    #[test]
    fn bounds_are_the_seed_screen() {
        let world = World::default();
        assert!(world.contains(0.75, -0.5));
        assert!(!world.contains(0.7501, 0.0));
        assert!(!world.contains(0.0, 0.5001));
        assert!(!world.contains(f64::NAN, 0.0));
        let at = |x_m, y_m| State {
            x_m,
            y_m,
            ..State::START
        };
        assert!(world.in_bounds(&at(-0.75, 0.5)));
        assert!(!world.in_bounds(&at(0.2, -0.6)));
    }
}
