//! Bodies, the interaction loop and the quasi-static integrator.

pub mod bodies;
pub mod chain;
pub mod contact;
pub mod damping;
pub mod energy;
pub mod forces;
mod fringe;
pub mod integrate;
mod layout;
pub mod neighbours;
pub mod stiffness;
mod strip;

pub use bodies::{Bodies, Bond, Cell};
pub use forces::{ForceField, Forces};
pub use integrate::Integrator;
pub use neighbours::Interactions;
