//! Brent's method for a one-dimensional maximum on a bracket (Press et al., Numerical
//! Recipes, section 10.3): golden-section steps, accelerated by parabolic interpolation.

const GOLDEN: f64 = 0.381_966_011_250_105_1;

/// Maximises `f` on `[a, b]` to absolute tolerance `tol`; returns `(x, f(x), evaluations)`.
/// `start` must lie in `[a, b]` (the best point of a coarse scan).
pub fn maximise(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, start: f64, tol: f64, max_iter: u32) -> (f64, f64, u32) {
    let (mut a, mut b) = if a < b { (a, b) } else { (b, a) };
    let mut x = start.clamp(a, b);
    let mut fx = -f(x);
    let mut evals = 1;
    let (mut w, mut v) = (x, x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e): (f64, f64) = (0.0, 0.0);
    for _ in 0..max_iter {
        let m = 0.5 * (a + b);
        let tol1 = tol + 1e-12 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // Parabola through x, w, v.
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let e_prev = e;
            if p.abs() < (0.5 * q * e_prev).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if m >= x { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= m { a - x } else { b - x };
            d = GOLDEN * e;
        }
        let u = if d.abs() >= tol1 { x + d } else { x + tol1.copysign(d) };
        let fu = -f(u);
        evals += 1;
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, -fx, evals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_peak_of_a_parabola_and_a_skewed_function() {
        let (x, fx, n) = maximise(|x| -(x - 1.234).powi(2) + 5.0, 0.0, 3.0, 1.5, 1e-6, 100);
        assert!((x - 1.234).abs() < 1e-5, "{x}");
        assert!((fx - 5.0).abs() < 1e-10);
        assert!(n < 15, "{n} evaluations");
        let (x, _, _) = maximise(|x: f64| -(x - 0.3).abs().sqrt() - 0.1 * x, 0.0, 1.0, 0.5, 1e-8, 200);
        assert!((x - 0.3).abs() < 1e-6, "{x}");
    }
}
