//! Statistics of repeated runs shared by sweeps and predictions: mean ± standard deviation per
//! montmorillonite fraction, the sweep table and its CSV, and monotone PCHIP interpolation
//! between fractions.

use serde::{Deserialize, Serialize};

use crate::dem::result::IndexFit;

/// One run's fitted index (Cc or Cs): its value, and whether it is an estimate, that is, whether
/// its fit spans stages that did not converge (`IndexFit::unconverged_points` > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Index {
    pub value: f64,
    pub estimate: bool,
}

impl Index {
    /// The index of a result's fit.
    pub fn of(fit: &IndexFit) -> Index {
        Index {
            value: fit.value,
            estimate: fit.unconverged_points > 0,
        }
    }
}

/// Mean and sample standard deviation of the values present.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    pub mean: f64,
    /// Sample standard deviation (0 for a single value).
    pub std: f64,
    /// Values averaged.
    pub n: usize,
    /// How many of the `n` values are estimates (fits over stages that did not converge).
    pub estimates: usize,
}

impl MeanStd {
    /// `None` when no value is present (or a value is not finite).
    pub fn of(values: impl IntoIterator<Item = Option<Index>>) -> Option<MeanStd> {
        let v: Vec<Index> = values
            .into_iter()
            .flatten()
            .filter(|x| x.value.is_finite())
            .collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().map(|x| x.value).sum::<f64>() / n as f64;
        let std = if n > 1 {
            (v.iter().map(|x| (x.value - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let estimates = v.iter().filter(|x| x.estimate).count();
        Some(MeanStd {
            mean,
            std,
            n,
            estimates,
        })
    }
}

/// The outcome of one run: its fraction and indices (absent when not fitted or not finished).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    pub fraction: f64,
    pub cc: Option<Index>,
    pub cs: Option<Index>,
}

/// Cc and Cs of the theory model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TheoryIndices {
    pub cc: Option<f64>,
    pub cs: Option<f64>,
}

/// One row of a sweep table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub montmorillonite_fraction: f64,
    /// Finished runs at this fraction.
    pub runs: usize,
    pub cc: Option<MeanStd>,
    pub cs: Option<MeanStd>,
    pub theory: TheoryIndices,
}

/// Two fractions closer than this are the same fraction.
pub const SAME_FRACTION: f64 = 1e-9;

/// Group finished runs by fraction, in the order of `fractions`.
pub fn table(fractions: &[f64], runs: &[Run], theory: &[TheoryIndices]) -> Vec<Row> {
    fractions
        .iter()
        .enumerate()
        .map(|(i, &f)| {
            let here: Vec<&Run> = runs
                .iter()
                .filter(|r| (r.fraction - f).abs() < SAME_FRACTION)
                .collect();
            Row {
                montmorillonite_fraction: f,
                runs: here.len(),
                cc: MeanStd::of(here.iter().map(|r| r.cc)),
                cs: MeanStd::of(here.iter().map(|r| r.cs)),
                theory: theory
                    .get(i)
                    .copied()
                    .unwrap_or(TheoryIndices { cc: None, cs: None }),
            }
        })
        .collect()
}

fn cell<T: ToString>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// The table as CSV (empty cells where a value is absent).
pub fn table_csv(rows: &[Row]) -> String {
    let mut out = String::from(
        "montmorillonite_fraction,runs,cc_mean,cc_std,cc_estimates,cs_mean,cs_std,cs_estimates,\
         theory_cc,theory_cs\n",
    );
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.montmorillonite_fraction,
            r.runs,
            cell(r.cc.map(|m| m.mean)),
            cell(r.cc.map(|m| m.std)),
            cell(r.cc.map(|m| m.estimates)),
            cell(r.cs.map(|m| m.mean)),
            cell(r.cs.map(|m| m.std)),
            cell(r.cs.map(|m| m.estimates)),
            cell(r.theory.cc),
            cell(r.theory.cs),
        ));
    }
    out
}

/// Monotone piecewise-cubic Hermite interpolation (Fritsch–Carlson, as in SciPy's
/// `PchipInterpolator`) of points with strictly increasing `x`, evaluated at `at`; `None`
/// outside `[x_0, x_n]` (no extrapolation). Between two nodes the value stays between theirs.
pub fn pchip(x: &[f64], y: &[f64], at: f64) -> Option<f64> {
    let n = x.len();
    if n == 0 || n != y.len() || !at.is_finite() || at < x[0] || at > x[n - 1] {
        return None;
    }
    if n == 1 {
        return Some(y[0]);
    }
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
    let mut d = vec![0.0; n];
    if n == 2 {
        d[0] = delta[0];
        d[1] = delta[0];
    } else {
        for k in 1..n - 1 {
            if delta[k - 1] * delta[k] > 0.0 {
                let w1 = 2.0 * h[k] + h[k - 1];
                let w2 = h[k] + 2.0 * h[k - 1];
                d[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
            }
        }
        let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
            let mut e = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if e * d0 <= 0.0 {
                e = 0.0;
            } else if d0 * d1 <= 0.0 && e.abs() > 3.0 * d0.abs() {
                e = 3.0 * d0;
            }
            e
        };
        d[0] = end(h[0], h[1], delta[0], delta[1]);
        d[n - 1] = end(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    }
    let k = (0..n - 1)
        .find(|&k| at <= x[k + 1])
        .expect("at is within the nodes");
    let t = (at - x[k]) / h[k];
    let (h00, h10, h01, h11) = (
        (1.0 + 2.0 * t) * (1.0 - t).powi(2),
        t * (1.0 - t).powi(2),
        t * t * (3.0 - 2.0 * t),
        t * t * (t - 1.0),
    );
    Some(h00 * y[k] + h10 * h[k] * d[k] + h01 * y[k + 1] + h11 * h[k] * d[k + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A converged index.
    fn ix(value: f64) -> Index {
        Index {
            value,
            estimate: false,
        }
    }

    /// An estimate.
    fn est(value: f64) -> Index {
        Index {
            value,
            estimate: true,
        }
    }

    #[test]
    fn mean_and_sample_std() {
        let m = MeanStd::of([Some(ix(1.0)), Some(est(3.0)), None]).unwrap();
        assert_eq!((m.mean, m.n, m.estimates), (2.0, 2, 1));
        assert!((m.std - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(MeanStd::of([None]), None);
        assert_eq!(MeanStd::of([Some(ix(5.0))]).unwrap().std, 0.0);
        let m = MeanStd::of([Some(est(f64::NAN)), Some(ix(4.0))]).unwrap();
        assert_eq!(
            (m.n, m.estimates),
            (1, 0),
            "a value left out is not counted"
        );
    }

    #[test]
    fn pchip_interpolates_monotonically_and_never_extrapolates() {
        let x = [0.0, 0.25, 0.5, 1.0];
        let y = [0.1, 0.5, 0.6, 2.0];
        for (xi, yi) in x.iter().zip(&y) {
            assert!((pchip(&x, &y, *xi).unwrap() - yi).abs() < 1e-12);
        }
        let mut prev = f64::NEG_INFINITY;
        for i in 0..=100 {
            let v = pchip(&x, &y, i as f64 / 100.0).unwrap();
            assert!(v >= prev - 1e-12, "monotone data stays monotone");
            prev = v;
        }
        let v = pchip(&x, &y, 0.4).unwrap();
        assert!((0.5..=0.6).contains(&v), "between the neighbours: {v}");
        assert_eq!(pchip(&x, &y, 1.01), None);
        assert_eq!(pchip(&x, &y, -0.01), None);
        assert_eq!(pchip(&[0.0, 1.0], &[1.0, 3.0], 0.5), Some(2.0));
    }

    #[test]
    fn pchip_flat_at_a_local_extremum() {
        // A peak at the middle node: the curve does not overshoot it.
        let x = [0.0, 0.5, 1.0];
        let y = [0.0, 1.0, 0.0];
        for i in 0..=100 {
            let v = pchip(&x, &y, i as f64 / 100.0).unwrap();
            assert!((0.0..=1.0 + 1e-12).contains(&v), "{v}");
        }
    }

    #[test]
    fn table_groups_runs_by_fraction() {
        let runs = [
            Run {
                fraction: 0.5,
                cc: Some(ix(1.0)),
                cs: Some(est(0.1)),
            },
            Run {
                fraction: 0.5,
                cc: Some(est(2.0)),
                cs: None,
            },
        ];
        let th = [TheoryIndices {
            cc: Some(1.5),
            cs: None,
        }];
        let rows = table(&[0.5, 1.0], &runs, &th);
        assert_eq!(rows[0].runs, 2);
        assert_eq!(rows[0].cc.unwrap().mean, 1.5);
        assert_eq!(rows[0].cc.unwrap().estimates, 1);
        assert_eq!(rows[0].cs.unwrap().n, 1);
        assert_eq!(rows[0].cs.unwrap().estimates, 1);
        assert_eq!(rows[1].runs, 0);
        assert!(rows[1].cc.is_none());
        let csv = table_csv(&rows);
        assert_eq!(csv.lines().count(), 3);
        assert_eq!(
            csv.lines().nth(1).unwrap(),
            "0.5,2,1.5,0.7071067811865476,1,0.1,0,1,1.5,"
        );
        assert!(csv.lines().nth(2).unwrap().starts_with("1,0,,"));
    }
}
