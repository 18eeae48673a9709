//! The paper's objective `r_acc + r_spa` (section 3.2.3) summed over an image's touched cells,
//! vectorised: one `exp` and one division per cell is most of a bilinear evaluation's cost,
//! and the C library's scalar `exp` is a call per cell.
//!
//! [`exp`] is a polynomial, not the C library's: within a few units in the last place of it
//! (`tests`), and the same bits with and without AVX2 (no fused multiply-add: `eventpro_events::with_avx2`). Brent's
//! iterates follow the objective's last bits, so estimates move against the libm version,
//! within Brent's tolerance (up to 0.1 RPM on the `just realtime` scenes). Only this sum
//! leaves libm: the nearest-voting table, the blur path and the other objectives call it.

use eventpro_events::with_avx2;

/// `1.5 * 2^52`: added to a float below `2^51` in magnitude, it rounds it to an integer that
/// sits in the sum's low mantissa bits.
const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;

/// `ln 2` in two parts (fdlibm's): `k * LN2_HI` is exact for the exponents used.
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;

/// `1 / n!` for n = 0..=13: the Taylor series of `e^r` to `r^13`, whose truncation error on
/// `|r| <= ln 2 / 2` is below 6e-18 relative.
const INV_FACTORIALS: [f64; 14] = {
    let mut c = [1.0f64; 14];
    let mut n = 1;
    while n < 14 {
        c[n] = c[n - 1] / n as f64;
        n += 1;
    }
    c
};

/// `e^x` for `x` in `[-708, 709]` (clamped there: below, the result is `e^-708`, not a
/// subnormal; above, `e^709`, not infinity), to within a few ulp; NaN for NaN.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    let x = x.clamp(-708.0, 709.0);
    // x = k ln 2 + r with k the nearest integer to x / ln 2, so |r| <= ln 2 / 2.
    let shifted = x * std::f64::consts::LOG2_E + ROUNDING_SHIFT;
    let k = shifted - ROUNDING_SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = INV_FACTORIALS[13];
    for &c in INV_FACTORIALS[..13].iter().rev() {
        p = p * r + c;
    }
    // 2^k from its exponent bits: k is in [-1021, 1023] for the clamped x, a normal exponent.
    let k_int = (shifted.to_bits() as i64).wrapping_sub(ROUNDING_SHIFT.to_bits() as i64);
    p * f64::from_bits(((k_int + 1023) as u64) << 52)
}

/// `r_acc + r_spa` of a cell from `e = exp(h)`: one exponential for both terms (`exp(h) - 1`
/// loses only absolute precision ~1e-16, far below what separates candidate speeds).
#[inline(always)]
pub(crate) fn acc_spa_of_exp(e: f64, epsilon: f64) -> f64 {
    e + 1.0 / (e - 1.0 + epsilon)
}

/// One touched cell's `r_acc + r_spa` for its votes `h * scale`.
#[inline(always)]
fn acc_spa(value: f32, scale: f64, epsilon: f64) -> f64 {
    acc_spa_of_exp(exp(value as f64 / scale), epsilon)
}

with_avx2! {
    /// `Σ exp(h) + 1 / (exp(h) - 1 + epsilon)` over the cells `touched` of `cells`, with
    /// `h = cells[i] / scale`: the objective's sum over touched cells, four lanes at a time
    /// (AVX2 where the CPU has it: the same operations, so the same value).
    pub(crate) fn acc_spa_sum(cells: &[f32], touched: &[u32], scale: f64, epsilon: f64) -> f64 = acc_spa_sum_portable;
}

#[inline(always)]
fn acc_spa_sum_portable(cells: &[f32], touched: &[u32], scale: f64, epsilon: f64) -> f64 {
    let mut lanes = [0.0f64; 4];
    let quads = touched.chunks_exact(4);
    let rest = quads.remainder();
    for quad in quads {
        // Gathered first, then scored in a straight line the compiler vectorises.
        let h = [cells[quad[0] as usize], cells[quad[1] as usize], cells[quad[2] as usize], cells[quad[3] as usize]];
        for (lane, h) in lanes.iter_mut().zip(h) {
            *lane += acc_spa(h, scale, epsilon);
        }
    }
    let tail: f64 = rest.iter().map(|&i| acc_spa(cells[i as usize], scale, epsilon)).sum();
    ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between two positive finite floats.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn exp_is_within_a_few_ulp_of_libm_over_its_range() {
        let mut worst = 0;
        let mut x = -708.0;
        while x <= 709.0 {
            worst = worst.max(ulps(exp(x), x.exp()));
            x += 0.01337;
        }
        // The counts the objective meets: whole votes and bilinear fractions below 40.
        for k in 0..40_000 {
            let x = k as f64 * 1e-3;
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 4, "exp is {worst} ulp off libm");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn exp_clamps_outside_its_range() {
        assert_eq!(exp(1e6), exp(709.0));
        assert!(exp(709.0).is_finite());
        assert_eq!(exp(-1e6), exp(-708.0));
        assert!(exp(-708.0) > 0.0);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn acc_spa_sum_is_the_cellwise_sum() {
        let cells: Vec<f32> = (0..103).map(|i| (i as f32 * 0.37) % 9.0).collect();
        let touched: Vec<u32> = (0..103).rev().step_by(2).map(|i| i as u32).collect();
        let (scale, epsilon) = (1.7, 0.5);
        let expected: f64 = touched
            .iter()
            .map(|&i| {
                let e = (cells[i as usize] as f64 / scale).exp();
                e + 1.0 / (e - 1.0 + epsilon)
            })
            .sum();
        let got = acc_spa_sum(&cells, &touched, scale, epsilon);
        assert!((got - expected).abs() <= 1e-13 * expected, "{got} vs {expected}");
        assert_eq!(got, acc_spa_sum_portable(&cells, &touched, scale, epsilon), "AVX2 and portable differ");
        assert_eq!(acc_spa_sum(&cells, &[], scale, epsilon), 0.0);
    }
}
