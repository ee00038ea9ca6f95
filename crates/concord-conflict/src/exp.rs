//! `exp(x)` for `x <= 0`, written so that a loop over it vectorises.
//!
//! `f64::exp` calls the C library, one value at a time; the weight
//! `exp(-delta^2 / (2 sigma^2))` is evaluated once per pair, so it would dominate the tile
//! kernel. This version is straight-line IEEE arithmetic (no calls, no branches, no
//! tables), which the compiler turns into SIMD code at any vector width, and whose result
//! does not depend on that width.
//!
//! Method: `x = n ln2 + r` with `n = round(x / ln2)` and `|r| <= ln2 / 2`, `ln2` split in two
//! parts (Cody-Waite) so that `n ln2` is exact; `exp(r)` by its Taylor series to degree 12
//! (truncation error `< 2e-16` relative on that interval); `2^n` built from exponent bits
//! in two factors so that results in the subnormal range come out right. The result is
//! within a few ulp of the correctly rounded value.

/// `ln 2` rounded to 21 significant bits: `n * LN2_HI` is exact for `|n| < 2^32`.
const LN2_HI: f64 = 0.693_146_705_627_441_4;
/// `ln 2 - LN2_HI`, rounded to `f64`.
const LN2_LO: f64 = 4.749_325_039_031_672_6e-7;
/// Adding and subtracting `1.5 * 2^52` rounds a value of magnitude `< 2^51` to the nearest
/// integer, and leaves that integer in the low mantissa bits of the sum.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
/// Below this, `exp` is less than half the smallest subnormal and rounds to zero; clamping
/// here keeps `n` in the range the two-factor scaling handles.
const CLAMP: f64 = -746.0;

/// `1 / k!` for `k = 0..=12`.
const INV_FACTORIAL: [f64; 13] = inverse_factorials();

const fn inverse_factorials() -> [f64; 13] {
    let mut c = [1.0; 13];
    let mut k = 1;
    while k < 13 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
}

/// `exp(x)` for `x <= 0` (positive `x` is outside the contract and gives garbage, never
/// undefined behaviour).
#[inline(always)]
pub(crate) fn exp_nonpos(x: f64) -> f64 {
    let x = if x < CLAMP { CLAMP } else { x };
    let shifted = x * std::f64::consts::LOG2_E + SHIFTER;
    let n_float = shifted - SHIFTER;
    let r = (x - n_float * LN2_HI) - n_float * LN2_LO;
    let mut p = INV_FACTORIAL[12];
    for k in (0..12).rev() {
        p = p * r + INV_FACTORIAL[k];
    }
    // `n` sits in the low bits of `shifted`; `n + 2048 >= 0`, so a logical shift halves it
    // rounding down, and both halves are at least -539: each factor is a normal number.
    let n = shifted.to_bits().wrapping_sub(SHIFTER.to_bits()) as i64;
    let half = ((n + 2048) as u64 >> 1) as i64 - 1024;
    p * power_of_two(half) * power_of_two(n - half)
}

/// `2^e` for `-1022 <= e <= 1023`.
#[inline(always)]
fn power_of_two(e: i64) -> f64 {
    f64::from_bits(((e + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps_apart(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn matches_the_c_library_within_a_few_ulp() {
        let mut worst = 0;
        for k in 0..=2_000_000u32 {
            let x = -708.0 * f64::from(k) / 2_000_000.0;
            worst = worst.max(ulps_apart(exp_nonpos(x), x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulp");
    }

    #[test]
    fn subnormal_results_and_underflow() {
        for k in 0..=10_000u32 {
            let x = -708.0 - 40.0 * f64::from(k) / 10_000.0;
            let (ours, libm) = (exp_nonpos(x), x.exp());
            assert!(ulps_apart(ours, libm) <= 2, "x = {x}: {ours:e} vs {libm:e}");
        }
        assert_eq!(exp_nonpos(-746.0), 0.0);
        assert_eq!(exp_nonpos(-1.0e300), 0.0);
        assert_eq!(exp_nonpos(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn exact_at_zero_and_at_multiples_of_ln2() {
        assert_eq!(exp_nonpos(0.0), 1.0);
        assert_eq!(exp_nonpos(-0.0), 1.0);
        assert!(ulps_apart(exp_nonpos(-std::f64::consts::LN_2), 0.5) <= 1);
    }
}
