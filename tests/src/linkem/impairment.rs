//! One direction's impairment pipeline: for each arriving packet (or TCP chunk), decide
//! whether it is lost, when it is released, and whether a duplicate follows.
//!
//! Release instant of a packet arriving at `t`: `r = t + delay + jitter` (clipped at `t`, see
//! [`super::jitter`]). With order preserved (`reorder = false`; always on TCP) it is raised to
//! the previous release, `r = max(r, r_prev)`, so no packet leaves before its predecessor; the
//! queue breaks ties by arrival order. With `reorder = true` each packet keeps its own `r` and
//! the deadline-ordered queue lets a packet with a smaller draw overtake.
//!
//! A duplicate is a second copy scheduled like a new packet arriving at the same instant (its
//! own jitter draw), as netem does.

use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::config::DirectionConfig;
use super::jitter::sample_delay;
use super::loss::LossModel;

/// What happens to one arriving packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Lost.
    Lost,
    /// Released at `at`, and a duplicate at `duplicate` if one is made.
    Release {
        /// Release instant of the packet.
        at: Instant,
        /// Release instant of its duplicate.
        duplicate: Option<Instant>,
    },
}

/// A direction's parameters with the random state that draws from them.
#[derive(Debug)]
pub struct Impairment {
    config: DirectionConfig,
    rng: StdRng,
}

impl Impairment {
    /// A pipeline with `config`, its random draws seeded by `seed`.
    pub fn new(config: DirectionConfig, seed: u64) -> Self {
        Self {
            config,
            rng: StdRng::seed_from_u64(seed),
        }
    }

    /// The parameters in force.
    pub fn config(&self) -> &DirectionConfig {
        &self.config
    }

    /// Replaces the parameters (the control port; values already validated). The loss
    /// model's state restarts if the model changes.
    pub fn set_config(&mut self, config: DirectionConfig) {
        self.config = config;
    }

    /// Judges a datagram arriving at `arrival`: loss, then release instants. `floor` is the
    /// previous release instant of this stream, updated when order is preserved.
    pub fn judge(&mut self, arrival: Instant, floor: &mut Option<Instant>) -> Verdict {
        if self.lose() {
            return Verdict::Lost;
        }
        let at = self.release_at(arrival, floor);
        let duplicate = (self.config.duplicate > 0.0
            && self.rng.gen::<f64>() < self.config.duplicate)
            .then(|| self.release_at(arrival, floor));
        Verdict::Release { at, duplicate }
    }

    /// The release instant of data arriving at `arrival` (no loss: TCP).
    pub fn release_at(&mut self, arrival: Instant, floor: &mut Option<Instant>) -> Instant {
        let delay = self.draw_delay();
        let mut at = arrival + delay;
        if !self.config.reorder {
            if let Some(prev) = *floor {
                at = at.max(prev);
            }
            *floor = Some(at);
        }
        at
    }

    fn draw_delay(&mut self) -> Duration {
        let c = &self.config;
        sample_delay(c.delay_ms, c.jitter_ms, c.jitter, &mut self.rng)
    }

    fn lose(&mut self) -> bool {
        let Self { config, rng } = self;
        match &mut config.loss {
            LossModel::Bernoulli { p } if *p == 0.0 => false,
            model => model.lose(rng),
        }
    }
}
