//! Van der Waals attraction between plates of finite thickness (Hamaker; physics.md §5).

/// Attractive pressure between two plates of thicknesses t1, t2 (m) at gap h (m), Pa:
/// p = (A/6π) [1/h³ − 1/(h+t1)³ − 1/(h+t2)³ + 1/(h+t1+t2)³]. Positive = attractive.
pub fn pressure(hamaker: f64, t1: f64, t2: f64, h: f64) -> f64 {
    let c = |x: f64| 1.0 / (x * x * x);
    hamaker / (6.0 * std::f64::consts::PI) * (c(h) - c(h + t1) - c(h + t2) + c(h + t1 + t2))
}

/// Combining rule A12 = sqrt(A11 A22), J.
pub fn combined_hamaker(a11: f64, a22: f64) -> f64 {
    (a11 * a22).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_values() {
        let want = [
            (0.5, "8669"),
            (1.0, "904.0"),
            (2.0, "75.26"),
            (5.0, "1.833"),
            (10.0, "0.083"),
        ];
        for (h, s) in want {
            let got = pressure(2.2e-20, 0.96e-9, 0.96e-9, h * 1e-9) / 1e3;
            let v: f64 = s.parse().unwrap();
            let decimals = s.split('.').nth(1).map_or(0, |d| d.len()) as i32;
            let half_ulp = 0.5 * 10f64.powi(-decimals);
            assert!((got - v).abs() <= half_ulp, "h={h}: {got} kPa vs {s}");
        }
    }

    #[test]
    fn combining_rule() {
        assert!((combined_hamaker(2.2e-20, 2.2e-20) - 2.2e-20).abs() < 1e-35);
        assert!((combined_hamaker(1e-20, 4e-20) - 2e-20).abs() < 1e-35);
    }
}
