//! Physical constants (CODATA 2018, SI; the first four are exact by definition of the SI).

/// Elementary charge, C.
pub const ELEMENTARY_CHARGE: f64 = 1.602_176_634e-19;
/// Boltzmann constant, J/K.
pub const BOLTZMANN: f64 = 1.380_649e-23;
/// Avogadro constant, 1/mol.
pub const AVOGADRO: f64 = 6.022_140_76e23;
/// Faraday constant, C/mol (e·N_A).
pub const FARADAY: f64 = ELEMENTARY_CHARGE * AVOGADRO;
/// Vacuum permittivity, F/m.
pub const VACUUM_PERMITTIVITY: f64 = 8.854_187_812_8e-12;
/// Density of water, kg/m³ (for the Eq. 5 thickness and 3-D void ratios).
pub const WATER_DENSITY: f64 = 1000.0;
