//! The H∞ controller as it runs: a discrete state-space system stepped in place.

use crate::error::Result;
use crate::types::{DiscreteState, StateSpace};
use crate::DSs;

use super::Controller;

/// A discrete state-space controller `x⁺ = A x + B y`, `u = C x + D y`.
#[derive(Clone, Debug)]
pub struct StateSpaceController {
    name: String,
    sys: DSs,
    state: DiscreteState,
}

impl StateSpaceController {
    /// Wrap a discrete system as a controller.
    pub fn new(name: impl Into<String>, sys: StateSpace<crate::Discrete>) -> Self {
        let state = DiscreteState::new(&sys);
        Self {
            name: name.into(),
            sys,
            state,
        }
    }

    /// The system being stepped.
    pub fn system(&self) -> &DSs {
        &self.sys
    }
}

impl Controller for StateSpaceController {
    fn name(&self) -> &str {
        &self.name
    }
    fn ninputs(&self) -> usize {
        self.sys.ninputs()
    }
    fn noutputs(&self) -> usize {
        self.sys.noutputs()
    }
    fn step(&mut self, y: &[f64], u: &mut [f64]) -> Result<()> {
        Ok(self.state.step(&self.sys, y, u)?)
    }
    fn reset(&mut self) {
        self.state.reset();
    }
}
