//! Small numerical kernels: Carlson's R_F, adaptive Gauss–Kronrod quadrature, Brent's root finder,
//! monotone cubic Hermite interpolation.

/// Carlson's symmetric elliptic integral R_F(x, y, z) = ½ ∫₀^∞ dt / sqrt((t+x)(t+y)(t+z)),
/// by the duplication theorem (Carlson 1995). At most one argument may be zero.
pub fn carlson_rf(mut x: f64, mut y: f64, mut z: f64) -> f64 {
    const TOL: f64 = 1.0e-4; // gives ~1e-16 relative with the 5th-order series below
    loop {
        let a = (x + y + z) / 3.0;
        let dx = 1.0 - x / a;
        let dy = 1.0 - y / a;
        let dz = 1.0 - z / a;
        if dx.abs().max(dy.abs()).max(dz.abs()) < TOL {
            let e2 = dx * dy - dz * dz;
            let e3 = dx * dy * dz;
            return (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0)
                / a.sqrt();
        }
        let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
        let lambda = sx * (sy + sz) + sy * sz;
        x = 0.25 * (x + lambda);
        y = 0.25 * (y + lambda);
        z = 0.25 * (z + lambda);
    }
}

const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_728_8,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

fn gk15(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut k = fc * WGK[7];
    let mut g = fc * WG[3];
    for j in 0..7 {
        let dx = h * XGK[j];
        let s = f(c - dx) + f(c + dx);
        k += WGK[j] * s;
        if j % 2 == 1 {
            g += WG[j / 2] * s;
        }
    }
    (k * h, ((k - g) * h).abs())
}

/// Adaptive Gauss–Kronrod (7/15) quadrature of f over [a, b] to relative tolerance `rtol`.
pub fn integrate(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, rtol: f64) -> f64 {
    let mut stack = vec![(a, b, 0usize)];
    let (total0, _) = gk15(&mut f, a, b);
    let scale = total0.abs().max(f64::MIN_POSITIVE);
    let mut total = 0.0;
    let mut intervals = 0usize;
    while let Some((lo, hi, depth)) = stack.pop() {
        let (v, err) = gk15(&mut f, lo, hi);
        intervals += 1;
        // Stop refining at the rounding floor, a depth limit or a global budget.
        let floor = 64.0 * f64::EPSILON * v.abs();
        let local = rtol * scale * (hi - lo) / (b - a);
        if err <= local.max(floor) || depth > 30 || intervals > 20_000 {
            total += v;
        } else {
            let mid = 0.5 * (lo + hi);
            stack.push((lo, mid, depth + 1));
            stack.push((mid, hi, depth + 1));
        }
    }
    total
}

/// Brent's method for a root of f in [a, b] where f(a) and f(b) differ in sign.
pub fn brent(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, xtol: f64) -> f64 {
    let mut fa = f(a);
    let mut fb = f(b);
    if fa == 0.0 {
        return a;
    }
    if fb == 0.0 {
        return b;
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * xtol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return b;
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * m * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b);
    }
    b
}

/// dy/dx at `x[at]` of the polynomial through the points (x, y): the derivative of the
/// Lagrange interpolant, exact for polynomials of degree below the number of points, on any
/// spacing.
pub fn lagrange_slope(x: &[f64], y: &[f64], at: usize) -> f64 {
    let xa = x[at];
    let mut total = 0.0;
    for k in 0..x.len() {
        let w = if k == at {
            (0..x.len())
                .filter(|&m| m != at)
                .map(|m| 1.0 / (xa - x[m]))
                .sum::<f64>()
        } else {
            let num: f64 = (0..x.len())
                .filter(|&m| m != k && m != at)
                .map(|m| xa - x[m])
                .product();
            let den: f64 = (0..x.len())
                .filter(|&m| m != k)
                .map(|m| x[k] - x[m])
                .product();
            num / den
        };
        total += w * y[k];
    }
    total
}

/// Limit Hermite slopes (Fritsch–Carlson) so the interpolant is monotone wherever the data are.
/// `x` are the nodes (increasing, any spacing); `y` the values; `m` the slopes dy/dx, modified
/// in place.
///
/// A node where the secants on either side change sign is a local extremum of the data; its
/// slope is left as given, so a smooth maximum (the constant-potential switch gap of
/// physics.md §4.3) is not flattened to first-order accuracy. The intervals beside it are the
/// only ones that may hold an extremum of the interpolant.
pub fn limit_monotone(x: &[f64], y: &[f64], m: &mut [f64]) {
    let n = y.len();
    let delta = |i: usize| (y[i + 1] - y[i]) / (x[i + 1] - x[i]);
    let extremum = |j: usize| j > 0 && j + 1 < n && delta(j - 1) * delta(j) < 0.0;
    for i in 0..n.saturating_sub(1) {
        let d = delta(i);
        if d == 0.0 {
            m[i] = 0.0;
            m[i + 1] = 0.0;
            continue;
        }
        if extremum(i) || extremum(i + 1) {
            continue;
        }
        for j in [i, i + 1] {
            if m[j] != 0.0 && (m[j] > 0.0) != (d > 0.0) {
                m[j] = 0.0;
            }
        }
        let a = m[i] / d;
        let b = m[i + 1] / d;
        let s = a * a + b * b;
        if s > 9.0 {
            let tau = 3.0 / s.sqrt();
            m[i] = tau * a * d;
            m[i + 1] = tau * b * d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lagrange_slope_is_exact_for_quartics_on_uneven_nodes() {
        let x = [1.0, 1.3, 1.45, 2.1, 2.2];
        let f = |t: f64| 3.0 - t + 0.5 * t * t - 2.0 * t.powi(3) + 0.25 * t.powi(4);
        let df = |t: f64| -1.0 + t - 6.0 * t * t + t.powi(3);
        let y: Vec<f64> = x.iter().map(|&t| f(t)).collect();
        for at in 0..5 {
            let got = lagrange_slope(&x, &y, at);
            assert!(
                (got - df(x[at])).abs() < 1e-10,
                "{at}: {got} vs {}",
                df(x[at])
            );
        }
        // Three points: exact for a parabola at an end.
        let y3: Vec<f64> = x[..3].iter().map(|&t| t * t).collect();
        assert!((lagrange_slope(&x[..3], &y3, 0) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn rf_known_values() {
        // Carlson (1995) test values.
        assert!((carlson_rf(1.0, 2.0, 0.0) - 1.311_028_777_146_059_9).abs() < 1e-14);
        assert!((carlson_rf(2.0, 3.0, 4.0) - 0.584_082_841_677_151_6).abs() < 1e-14);
    }

    #[test]
    fn quadrature_and_brent() {
        let v = integrate(|x| x.sin(), 0.0, std::f64::consts::PI, 1e-12);
        assert!((v - 2.0).abs() < 1e-12);
        let r = brent(|x| x * x - 2.0, 0.0, 2.0, 1e-14);
        assert!((r - 2f64.sqrt()).abs() < 1e-13);
    }
}
