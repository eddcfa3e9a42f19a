//! Property tests of the double-layer solver and its tables over the whole admissible range.

use claydem::dem::ddl::DdlPair;
use claydem::dem::fluid::Fluid;
use claydem::dem::mineral::surface_potential;
use claydem::dem::spec::BoundaryCondition;
use claydem::dem::table::{PairLaw, PressureTable};
use proptest::prelude::*;

fn fluid() -> impl Strategy<Value = Fluid> {
    (-7.0f64..0.0, 1u32..=3, 10.0f64..100.0, 273.0f64..373.0)
        .prop_map(|(lc, v, e, t)| Fluid::new(10f64.powf(lc), v as f64, t, e))
}

fn sigma() -> impl Strategy<Value = f64> {
    (-3.0f64..(0.5f64).log10()).prop_map(|x| 10f64.powf(x))
}

fn bc() -> impl Strategy<Value = BoundaryCondition> {
    prop_oneof![
        Just(BoundaryCondition::ConstantPotential),
        Just(BoundaryCondition::ConstantCharge)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn pressures_and_potentials_are_finite(f in fluid(), s1 in sigma(), s2 in sigma(), b in bc(), lh in -9.4f64..-6.0) {
        let z = surface_potential(s1, &f);
        prop_assert!(z.is_finite() && z > 0.0);
        let pair = DdlPair::new(&f, s1, s2, b);
        let p = pair.pressure(10f64.powf(lh));
        prop_assert!(p.is_finite(), "P = {p}");
    }

    #[test]
    fn identical_constant_charge_pressure_decreases(f in fluid(), s in sigma()) {
        let pair = DdlPair::new(&f, s, s, BoundaryCondition::ConstantCharge);
        let mut last = f64::INFINITY;
        for k in 0..30 {
            let h = 0.4e-9 * 1.25f64.powi(k);
            let p = pair.pressure(h);
            prop_assert!(p <= last, "P({h}) = {p} > {last}");
            last = p;
        }
    }

    #[test]
    fn table_interpolation_matches_direct_solution(f in fluid(), s1 in sigma(), s2 in sigma(), b in bc(), u in 0.0f64..1.0) {
        let law = PairLaw { ddl: DdlPair::new(&f, s1, s2, b), vdw: None };
        let tol = 1.0;
        let t = PressureTable::build(&law, 0.4e-9, 1e-6, tol);
        let h = 0.4e-9 * (t.h_cut / 0.4e-9).powf(u);
        prop_assume!(h < t.h_cut);
        let direct = law.net(h);
        let got = t.pressure(h);
        prop_assert!((got - direct).abs() <= 1e-4 * direct.abs().max(tol), "h={h}: {got} vs {direct}");
    }
}
