//! Packet loss models (UDP only): independent (Bernoulli) and bursty (Gilbert–Elliott).
//!
//! Gilbert–Elliott: a two-state Markov chain, Good and Bad, stepped once per packet. For each
//! packet the chain first moves (Good→Bad with `p_good_to_bad`, Bad→Good with
//! `p_bad_to_good`), then the packet is lost with the loss probability of the state it is in
//! (`loss_good`, default 0; `loss_bad`, default 1). With the defaults a loss burst is one stay
//! in Bad, whose length is geometric with mean `1 / p_bad_to_good` packets, and the long-run
//! loss rate is `p_good_to_bad / (p_good_to_bad + p_bad_to_good)`.

use rand::Rng;

/// Parameters of the Gilbert–Elliott channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GilbertElliott {
    /// Probability of moving Good → Bad at a packet.
    pub p_good_to_bad: f64,
    /// Probability of moving Bad → Good at a packet.
    pub p_bad_to_good: f64,
    /// Loss probability while Good.
    pub loss_good: f64,
    /// Loss probability while Bad.
    pub loss_bad: f64,
}

/// A loss model with its state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum LossModel {
    /// Each packet lost independently with probability `p`.
    Bernoulli {
        /// Loss probability.
        p: f64,
    },
    /// The two-state bursty channel.
    GilbertElliott {
        /// Its parameters.
        params: GilbertElliott,
        /// Whether the chain is in the Bad state now.
        bad: bool,
    },
}

impl LossModel {
    /// No loss.
    pub const NONE: Self = Self::Bernoulli { p: 0.0 };

    /// A Gilbert–Elliott model starting in Good.
    pub fn gilbert_elliott(params: GilbertElliott) -> Self {
        Self::GilbertElliott { params, bad: false }
    }

    /// Whether this model can lose a packet at all (TCP refuses models that can).
    pub fn is_lossless(&self) -> bool {
        match self {
            Self::Bernoulli { p } => *p == 0.0,
            Self::GilbertElliott { params, .. } => {
                params.loss_good == 0.0 && (params.loss_bad == 0.0 || params.p_good_to_bad == 0.0)
            }
        }
    }

    /// Steps the model for one packet; `true` means drop it.
    pub fn lose<R: Rng>(&mut self, rng: &mut R) -> bool {
        match self {
            Self::Bernoulli { p } => *p > 0.0 && rng.gen::<f64>() < *p,
            Self::GilbertElliott { params, bad } => {
                let flip = if *bad {
                    params.p_bad_to_good
                } else {
                    params.p_good_to_bad
                };
                if rng.gen::<f64>() < flip {
                    *bad = !*bad;
                }
                let p = if *bad {
                    params.loss_bad
                } else {
                    params.loss_good
                };
                p > 0.0 && rng.gen::<f64>() < p
            }
        }
    }
}
