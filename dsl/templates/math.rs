// Elementary functions on `f64` with `core` only (no `std`, no libm).
// Placeholder: only `sqrt` for now; sin, cos, tan, exp follow.

/// Square root by Newton's iteration from an exponent-halving first guess.
#[inline]
pub fn sqrt(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 || x == f64::INFINITY {
        return x;
    }
    let mut y = f64::from_bits((x.to_bits() >> 1) + 0x1ff8_0000_0000_0000);
    for _ in 0..6 {
        y = 0.5 * (y + x / y);
    }
    y
}
