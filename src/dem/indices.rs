//! Compression and swelling indices by least squares on e against log10 σ' (physics.md §8).

use super::result::IndexFit;

/// Least-squares fit of e = a − C log10 σ over `points` (σ in kPa, e); needs two or more points.
pub fn fit(points: &[(f64, f64)]) -> Option<IndexFit> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let xs: Vec<f64> = points.iter().map(|p| p.0.log10()).collect();
    let mx = xs.iter().sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (x, p) in xs.iter().zip(points) {
        sxx += (x - mx) * (x - mx);
        sxy += (x - mx) * (p.1 - my);
        syy += (p.1 - my) * (p.1 - my);
    }
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        (sxy * sxy / (sxx * syy)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let lo = points.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    Some(IndexFit {
        value: -slope,
        from_kpa: lo,
        to_kpa: hi,
        r2,
        points: points.len(),
        unconverged_points: 0,
    })
}

/// R² above which the tail of the loading branch counts as straight (the virgin line).
pub const STRAIGHT_R2: f64 = 0.99;

/// The fit of the first window, longest first, whose R² reaches [`STRAIGHT_R2`], else of
/// `fallback`; of all of `points` when there are fewer than three.
fn straight_run<'a>(
    points: &'a [(f64, f64)],
    windows: impl Iterator<Item = &'a [(f64, f64)]>,
    fallback: &'a [(f64, f64)],
) -> Option<IndexFit> {
    if points.len() < 3 {
        return fit(points);
    }
    windows
        .filter_map(fit)
        .find(|f| f.r2 >= STRAIGHT_R2)
        .or_else(|| fit(fallback))
}

/// Cc over the virgin loading points: the longest tail of the loading branch (at least three
/// points) whose fit has R² ≥ [`STRAIGHT_R2`]; the last three points when none is that straight;
/// all of them when there are only two.
pub fn compression_index(loading: &[(f64, f64)]) -> Option<IndexFit> {
    let n = loading.len();
    let tails = (0..=n.saturating_sub(3)).map(|k| &loading[k..]);
    straight_run(loading, tails, &loading[n.saturating_sub(3)..])
}

/// Cs by the same rule on the unloading branch, which starts at the last loading point (the
/// largest stress): the longest run of it from that peak (at least three points) whose fit has
/// R² ≥ [`STRAIGHT_R2`]; the first three points when none is that straight; all of them when
/// there are only two. So Cs is the rebound slope next to the peak, at the same end of the curve
/// where Cc is taken, not an average over a branch that steepens as the stress falls and the
/// double layer swells.
pub fn swelling_index(peak: Option<(f64, f64)>, unloading: &[(f64, f64)]) -> Option<IndexFit> {
    let mut pts: Vec<(f64, f64)> = peak.into_iter().collect();
    pts.extend_from_slice(unloading);
    let n = pts.len();
    let heads = (3..=n).rev().map(|k| &pts[..k]);
    straight_run(&pts, heads, &pts[..n.min(3)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_line_gives_half() {
        let pts: Vec<(f64, f64)> = [10.0, 20.0, 50.0, 100.0, 200.0, 400.0]
            .iter()
            .map(|&s| (s, 3.0 - 0.5 * (s / 10.0f64).log10()))
            .collect();
        let cc = compression_index(&pts).unwrap();
        assert!((cc.value - 0.5).abs() < 1e-12);
        assert!((cc.r2 - 1.0).abs() < 1e-12);
        assert_eq!(cc.points, 6);
        assert_eq!((cc.from_kpa, cc.to_kpa), (10.0, 400.0));
    }

    #[test]
    fn virgin_line_skips_the_curved_start() {
        // Flat (over-consolidated) start, then a straight virgin line of slope 0.4 from 100 kPa.
        let pts: Vec<(f64, f64)> = [10.0, 20.0, 50.0, 100.0, 200.0, 400.0, 800.0]
            .iter()
            .map(|&s: &f64| {
                let x = (s / 100.0).log10();
                (
                    s,
                    if x < 0.0 {
                        2.0 - 0.02 * x
                    } else {
                        2.0 - 0.4 * x
                    },
                )
            })
            .collect();
        let cc = compression_index(&pts).unwrap();
        assert!((cc.value - 0.4).abs() < 1e-12, "{cc:?}");
        assert_eq!(cc.from_kpa, 100.0);
    }

    #[test]
    fn swelling_includes_the_peak() {
        let peak = (1600.0, 1.0);
        let un: Vec<(f64, f64)> = [800.0, 400.0, 200.0]
            .iter()
            .map(|&s: &f64| (s, 1.0 + 0.1 * (1600.0 / s).log10()))
            .collect();
        let cs = swelling_index(Some(peak), &un).unwrap();
        assert!((cs.value - 0.1).abs() < 1e-12);
        assert_eq!(cs.points, 4);
    }

    #[test]
    fn swelling_stops_where_the_rebound_steepens() {
        // A straight rebound of slope 0.1 from the peak down to 200 kPa, then swelling at 1.0
        // per decade below it: Cs is the straight part next to the peak.
        let e = |s: f64| {
            let x = (1600.0 / s).log10();
            let knee = (1600.0f64 / 200.0).log10();
            1.0 + 0.1 * x.min(knee) + 1.0 * (x - knee).max(0.0)
        };
        let un: Vec<(f64, f64)> = [800.0, 400.0, 200.0, 100.0, 50.0]
            .iter()
            .map(|&s| (s, e(s)))
            .collect();
        let cs = swelling_index(Some((1600.0, 1.0)), &un).unwrap();
        assert!((cs.value - 0.1).abs() < 1e-12, "{cs:?}");
        assert_eq!((cs.from_kpa, cs.to_kpa, cs.points), (200.0, 1600.0, 4));
        // Curved from the start: the first three points.
        let curved: Vec<(f64, f64)> = [800.0, 400.0, 200.0]
            .iter()
            .map(|&s: &f64| (s, 1.0 + (1600.0 / s).log10().powi(2)))
            .collect();
        let cs = swelling_index(Some((1600.0, 1.0)), &curved).unwrap();
        assert_eq!((cs.from_kpa, cs.points), (400.0, 3));
    }
}
