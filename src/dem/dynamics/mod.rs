//! Bodies, the interaction loop and the quasi-static integrator.

pub mod bodies;
pub mod chain;
pub mod contact;
pub mod energy;
pub mod forces;
pub mod integrate;

pub use bodies::{Bodies, Bond, Cell};
pub use forces::{ForceField, Forces, Interactions};
pub use integrate::Integrator;
