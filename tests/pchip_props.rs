//! Property test of the PCHIP interpolator behind `/api/predict`: it never leaves the interval of
//! its two neighbours, never extrapolates, and passes through the data.

use claydem::service::stats::pchip;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn interpolation_stays_within_its_neighbours(
        steps in prop::collection::vec(0.01f64..0.5, 2..8),
        ys in prop::collection::vec(-5.0f64..5.0, 8),
        u in 0.0f64..1.0,
    ) {
        let mut x = vec![0.0];
        for s in &steps {
            x.push(x.last().unwrap() + s);
        }
        let y: Vec<f64> = ys[..x.len()].to_vec();
        let at = x[0] + u * (x[x.len() - 1] - x[0]);
        let v = pchip(&x, &y, at).expect("inside the data range");
        let k = x.windows(2).position(|w| at >= w[0] && at <= w[1]).unwrap();
        let (lo, hi) = (y[k].min(y[k + 1]), y[k].max(y[k + 1]));
        prop_assert!(v >= lo - 1e-12 && v <= hi + 1e-12, "{v} outside [{lo}, {hi}]");
        for (xi, yi) in x.iter().zip(&y) {
            prop_assert!((pchip(&x, &y, *xi).unwrap() - yi).abs() < 1e-12);
        }
        prop_assert!(pchip(&x, &y, x[x.len() - 1] + 0.01).is_none());
        prop_assert!(pchip(&x, &y, x[0] - 0.01).is_none());
    }
}
