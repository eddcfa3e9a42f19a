//! claydem: DEM simulation of the oedometer test of montmorillonite/kaolinite clays.

pub mod bench;
pub mod dem;
pub mod service;
