//! Elementary functions on `f64` with `core` only (no `std`, no libm).
//!
//! The algorithms and the polynomial coefficients are those of fdlibm (Sun
//! Microsystems, 1993) as kept in musl: argument reduction of Cody and Waite
//! for moderate arguments and of Payne and Hanek for huge ones, the kernels
//! `__kernel_sin`, `__kernel_cos`, `__kernel_tan`, and `e_exp.c`. Results are
//! within 1 ulp of the correctly rounded value; `sqrt` and `powi` give the same
//! bits as `std`. The coefficients are written as their shortest round-trip
//! decimals; the comments give fdlibm's bit patterns.

/// 2/pi, 0x3FE45F306DC9C883.
const INVPIO2: f64 = core::f64::consts::FRAC_2_PI;
/// First 33 bits of pi/2, 0x3FF921FB54400000.
const PIO2_1: f64 = 1.5707963267341256;
/// pi/2 - PIO2_1, 0x3DD0B4611A626331.
const PIO2_1T: f64 = 6.077100506506192e-11;
/// Second 33 bits of pi/2, 0x3DD0B4611A600000.
const PIO2_2: f64 = 6.077100506303966e-11;
/// pi/2 - (PIO2_1 + PIO2_2), 0x3BA3198A2E037073.
const PIO2_2T: f64 = 2.0222662487959506e-21;
/// Third 33 bits of pi/2, 0x3BA3198A2E000000.
const PIO2_3: f64 = 2.0222662487111665e-21;
/// pi/2 - (PIO2_1 + PIO2_2 + PIO2_3), 0x397B839A252049C1.
const PIO2_3T: f64 = 8.4784276603689e-32;

/// Bits of 2/pi: word `i` holds the bits `64 i + 1 ..= 64 i + 64` after the
/// binary point.
const TWO_OVER_PI: [u64; 21] = [
    0xa2f9_836e_4e44_1529,
    0xfc27_57d1_f534_ddc0,
    0xdb62_9599_3c43_9041,
    0xfe51_63ab_debb_c561,
    0xb724_6e3a_424d_d2e0,
    0x0649_2eea_09d1_921c,
    0xfe1d_eb1c_b129_a73e,
    0xe882_35f5_2ebb_4484,
    0xe99c_7026_b45f_7e41,
    0x3991_d639_8353_39f4,
    0x9c84_5f8b_bdf9_283b,
    0x1ff8_97ff_de05_980f,
    0xef2f_118b_5a0a_6d1f,
    0x6d36_7ecf_27cb_09b7,
    0x4f46_3f66_9e5f_ea2d,
    0x7527_bac7_ebe5_f17b,
    0x3d07_39f7_8a52_92ea,
    0x6bfb_5fb1_1f8d_5d08,
    0x5603_3046_fc7b_6bab,
    0xf0cf_bc20_9af4_361d,
    0xa9e3_9161_5ee6_1b08,
];

/// floor(pi/2 * 2^126).
const PIO2_FIXED: u128 = 0x6487_ed51_10b4_611a_6263_3145_c06e_0e68;

/// `sqrt(x)` for finite `x >= 1`, within a few ulp: on x86_64 the
/// processor's correctly rounded `sqrtsd` (SSE2, in its baseline; a shorter
/// dependency chain than four Newton steps), elsewhere `x * rsqrt_fast(x)`.
#[inline]
pub fn sqrt_fast(x: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_pd};
        // SAFETY: SSE2 is part of every x86_64 target's baseline features.
        unsafe { _mm_cvtsd_f64(_mm_sqrt_pd(_mm_set_sd(x))) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x * rsqrt_fast(x)
    }
}

/// `1 / sqrt(x)` for finite `x >= 1`, within a few ulp (not correctly
/// rounded): for rotations and scalings where `sqrt`'s exact rounding buys
/// nothing. An initial guess from the exponent bits (`0x5FE6EB50C7B537A9`,
/// relative error below 3.5 %), then four Newton steps
/// `y <- y (3/2 - x/2 y^2)`, each squaring the relative error
/// (3.5e-2, 1.8e-3, 5e-6, 4e-11, below 1 ulp), no division.
#[inline]
pub fn rsqrt_fast(x: f64) -> f64 {
    let mut y = f64::from_bits(0x5fe6_eb50_c7b5_37a9 - (x.to_bits() >> 1));
    let h = 0.5 * x;
    for _ in 0..4 {
        y *= 1.5 - h * y * y;
    }
    y
}

/// The square root of `x`, correctly rounded (the same bits as IEEE 754
/// `sqrt`): NaN for NaN and negative `x`, `-0.0` for `-0.0`, `inf` for `inf`.
///
/// Method: write `x = m 2^e` with an even `e` and a 106-bit integer `m`, guess
/// `floor(sqrt(m))` by Newton's iteration in floating point, make it exact with
/// integer arithmetic, and round with the exact remainder (no ties occur).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 || x == f64::INFINITY {
        return x;
    }
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i32;
    let mut m = bits & ((1u64 << 52) - 1);
    if e == 0 {
        // Subnormal: normalise the significand.
        let shift = m.leading_zeros() - 11;
        m <<= shift;
        e = 1 - shift as i32;
    } else {
        m |= 1u64 << 52;
    }
    // x = m 2^ex with m in [2^52, 2^53).
    let mut ex = e - 1075;
    if ex & 1 != 0 {
        m <<= 1;
        ex -= 1;
    }
    // x = big 2^(ex - 52), big in [2^104, 2^106), so sqrt(big) in [2^52, 2^53].
    let big = (m as u128) << 52;
    let mf = m as f64;
    let mut y = f64::from_bits((mf.to_bits() >> 1) + 0x1ff8_0000_0000_0000);
    for _ in 0..5 {
        y = 0.5 * (y + mf / y);
    }
    let mut s = (y * 67_108_864.0) as u128;
    while s * s > big {
        s -= 1;
    }
    while (s + 1) * (s + 1) <= big {
        s += 1;
    }
    // Round to nearest: sqrt(big) > s + 1/2 exactly when big - s^2 > s.
    if big - s * s > s {
        s += 1;
    }
    let k = (ex - 52) / 2;
    (s as u64 as f64) * f64::from_bits(((k + 1023) as u64) << 52)
}

/// `x^n` by binary powering, for `n < 0` the reciprocal of `x^-n`.
///
/// The same sequence of multiplications as LLVM's `__powidf2`, so the result
/// has the bits of `f64::powi`.
#[inline]
pub fn powi(x: f64, n: i32) -> f64 {
    let recip = n < 0;
    let mut a = x;
    let mut b = n;
    let mut r = 1.0;
    loop {
        if b & 1 != 0 {
            r *= a;
        }
        b /= 2;
        if b == 0 {
            break;
        }
        a *= a;
    }
    if recip {
        1.0 / r
    } else {
        r
    }
}

/// 64 bits of 2/pi: the bits `p + 1 ..= p + 64` after the binary point
/// (bits before the point, `p < 0`, are zero).
#[inline]
fn two_over_pi_bits(p: i32) -> u64 {
    if p <= -64 {
        return 0;
    }
    if p < 0 {
        return TWO_OVER_PI[0] >> (-p);
    }
    let i = (p / 64) as usize;
    let s = p % 64;
    if s == 0 {
        TWO_OVER_PI[i]
    } else {
        (TWO_OVER_PI[i] << s) | (TWO_OVER_PI[i + 1] >> (64 - s))
    }
}

/// The high 128 bits of the 256-bit product `a c`.
#[inline]
fn mul_hi_u128(a: u128, c: u128) -> u128 {
    let mask = u128::from(u64::MAX);
    let (a1, a0) = (a >> 64, a & mask);
    let (c1, c0) = (c >> 64, c & mask);
    let low = a0 * c0;
    let mid1 = a1 * c0;
    let mid2 = a0 * c1;
    let carry = ((low >> 64) + (mid1 & mask) + (mid2 & mask)) >> 64;
    a1 * c1 + (mid1 >> 64) + (mid2 >> 64) + carry
}

/// Payne–Hanek reduction for huge `|x|` (at least 2^20 pi/2): `n` and
/// `y0 + y1 = x - n pi/2` with `|y0 + y1| <= pi/4`.
///
/// Method: `x = m 2^e` with an integer `m < 2^53`; the bits of 2/pi that give
/// multiples of 4 in `x 2/pi` are skipped, the next 192 bits multiplied by `m`
/// exactly; the integer part modulo 4 is `n`, the fraction (128 bits, signed)
/// is multiplied by pi/2 in fixed point and split into two doubles.
#[inline]
fn rem_pio2_large(x: f64) -> (i32, f64, f64) {
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i32 - 1075;
    let m = u128::from((bits & ((1u64 << 52) - 1)) | (1u64 << 52));
    let p0 = e - 2;
    let v0 = u128::from(two_over_pi_bits(p0));
    let v1 = u128::from(two_over_pi_bits(p0 + 64));
    let v2 = u128::from(two_over_pi_bits(p0 + 128));
    // P = m (v0 v1 v2) = t0 2^128 + mid 2^64 + low; x 2/pi = P 2^-190 mod 4.
    let mask = u128::from(u64::MAX);
    let t2 = m * v2;
    let t1 = m * v1 + (t2 >> 64);
    let t0 = m * v0 + (t1 >> 64);
    let (mid, low) = (t1 & mask, t2 & mask);
    let mut n = ((t0 >> 62) & 3) as i32;
    // The 128 fraction bits after the point, rounded to [-1/2, 1/2).
    let frac = (t0 << 66) | (mid << 2) | (low >> 62);
    n += (frac >> 127) as i32;
    let signed = frac as i128;
    // |r| 2^126 with r = fraction * pi/2.
    let u = mul_hi_u128(signed.unsigned_abs(), PIO2_FIXED);
    let hi = u as f64;
    let lo = (u as i128 - hi as i128) as f64;
    let scale = f64::from_bits((1023 - 126) << 52);
    let s = hi + lo;
    let mut y0 = s * scale;
    let mut y1 = (lo - (s - hi)) * scale;
    if signed < 0 {
        y0 = -y0;
        y1 = -y1;
    }
    if x < 0.0 {
        (-n, -y0, -y1)
    } else {
        (n, y0, y1)
    }
}

/// Reduction of a finite `x` modulo pi/2: `n` and `y0 + y1 = x - n pi/2` with
/// `|y0 + y1| <= pi/4` (fdlibm's `__rem_pio2`; only `n mod 4` matters).
///
/// Method: for `|x| < 2^20 pi/2`, Cody–Waite with pi/2 in three 33-bit parts,
/// taking the second and third part only when cancellation requires it
/// (fdlibm's medium case, exact to 151 bits); beyond, Payne–Hanek.
#[inline]
fn rem_pio2(x: f64) -> (i32, f64, f64) {
    let bits = x.to_bits();
    let ix = ((bits >> 32) as u32) & 0x7fff_ffff;
    if ix >= 0x4139_21fb {
        return rem_pio2_large(x);
    }
    let toint = 1.5 / f64::EPSILON;
    let fnum = x * INVPIO2 + toint - toint;
    let n = fnum as i32;
    let mut r = x - fnum * PIO2_1;
    let mut w = fnum * PIO2_1T;
    let mut y0 = r - w;
    let ex = (ix >> 20) as i32;
    let ey = ((y0.to_bits() >> 52) & 0x7ff) as i32;
    if ex - ey > 16 {
        let t = r;
        w = fnum * PIO2_2;
        r = t - w;
        w = fnum * PIO2_2T - ((t - r) - w);
        y0 = r - w;
        let ey = ((y0.to_bits() >> 52) & 0x7ff) as i32;
        if ex - ey > 49 {
            let t = r;
            w = fnum * PIO2_3;
            r = t - w;
            w = fnum * PIO2_3T - ((t - r) - w);
            y0 = r - w;
        }
    }
    let y1 = (r - y0) - w;
    (n, y0, y1)
}

/// sin(x + y) for `|x + y| <= pi/4`, `y` a tail of `x` (fdlibm
/// `__kernel_sin`): an odd polynomial of degree 13, error below 2^-58.
#[inline]
fn k_sin(x: f64, y: f64, has_tail: bool) -> f64 {
    const S1: f64 = -0.16666666666666632; // 0xBFC5555555555549
    const S2: f64 = 0.00833333333332249; // 0x3F8111111110F8A6
    const S3: f64 = -0.0001984126982985795; // 0xBF2A01A019C161D5
    const S4: f64 = 2.7557313707070068e-06; // 0x3EC71DE357B1FE7D
    const S5: f64 = -2.5050760253406863e-08; // 0xBE5AE5E68A2B9CEB
    const S6: f64 = 1.58969099521155e-10; // 0x3DE5D93A5ACFD57C
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    if has_tail {
        x - ((z * (0.5 * y - v * r) - y) - v * S1)
    } else {
        x + v * (S1 + z * r)
    }
}

/// cos(x + y) for `|x + y| <= pi/4`, `y` a tail of `x` (fdlibm
/// `__kernel_cos`): an even polynomial of degree 14, `1 - z/2` summed
/// carefully, error below 2^-58.
#[inline]
fn k_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 0.0416666666666666; // 0x3FA555555555554C
    const C2: f64 = -0.001388888888887411; // 0xBF56C16C16C15177
    const C3: f64 = 2.480158728947673e-05; // 0x3EFA01A019CB1590
    const C4: f64 = -2.7557314351390663e-07; // 0xBE927E4F809C52AD
    const C5: f64 = 2.087572321298175e-09; // 0x3E21EE9EBDB4B1C4
    const C6: f64 = -1.1359647557788195e-11; // 0xBDA8FAE9BE8838D4
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// tan(x + y) for `|x + y| <= pi/4` if `odd` is false, `-1/tan(x + y)` if it
/// is true (fdlibm `__kernel_tan`): an odd polynomial of degree 27 on
/// `|x| < 0.67`, above it tan(pi/4 - x) transformed back; the reciprocal is
/// computed with a split divisor so it stays within 1 ulp.
#[inline]
fn k_tan(x: f64, y: f64, odd: bool) -> f64 {
    const T: [f64; 13] = [
        0.3333333333333341,      // 0x3FD5555555555563
        0.13333333333320124,     // 0x3FC111111110FE7A
        0.05396825397622605,     // 0x3FABA1BA1BB341FE
        0.021869488294859542,    // 0x3F9664F48406D637
        0.0088632398235993,      // 0x3F8226E3E96E8493
        0.0035920791075913124,   // 0x3F6D6D22C9560328
        0.0014562094543252903,   // 0x3F57DBC8FEE08315
        0.0005880412408202641,   // 0x3F4344D8F2F26501
        0.0002464631348184699,   // 0x3F3026F71A8D1068
        7.817944429395571e-05,   // 0x3F147E88A03792A6
        7.140724913826082e-05,   // 0x3F12B80F32F0A7E9
        -1.8558637485527546e-05, // 0xBEF375CBDB605373
        2.590730518636337e-05,   // 0x3EFB2A7074BF7AD4
    ];
    const PIO4: f64 = core::f64::consts::FRAC_PI_4; // 0x3FE921FB54442D18
    const PIO4LO: f64 = 3.061616997868383e-17; // 0x3C81A62633145C07
    let hx = (x.to_bits() >> 32) as u32;
    let big = (hx & 0x7fff_ffff) >= 0x3fe5_9428;
    let negative = hx >> 31 != 0;
    let (mut x, mut y) = (x, y);
    if big {
        if negative {
            x = -x;
            y = -y;
        }
        x = (PIO4 - x) + (PIO4LO - y);
        y = 0.0;
    }
    let z = x * x;
    let w = z * z;
    let r = T[1] + w * (T[3] + w * (T[5] + w * (T[7] + w * (T[9] + w * T[11]))));
    let v = z * (T[2] + w * (T[4] + w * (T[6] + w * (T[8] + w * (T[10] + w * T[12])))));
    let s = z * x;
    let r = y + z * (s * (r + v) + y) + s * T[0];
    let w = x + r;
    if big {
        let s = if odd { -1.0 } else { 1.0 };
        let v = s - 2.0 * (x + (r - w * w / (w + s)));
        return if negative { -v } else { v };
    }
    if !odd {
        return w;
    }
    let w0 = f64::from_bits(w.to_bits() & 0xffff_ffff_0000_0000);
    let v = r - (w0 - x);
    let a = -1.0 / w;
    let a0 = f64::from_bits(a.to_bits() & 0xffff_ffff_0000_0000);
    a0 + a * (1.0 + a0 * w0 + a0 * v)
}

/// The sine of `x` (radians): NaN for NaN and infinite `x`, `x` itself for
/// `|x| < 2^-26` (so `sin(-0.0) = -0.0`).
///
/// Method: reduce `x` modulo pi/2 (`rem_pio2`), then the sine or cosine kernel
/// by quadrant.
#[inline]
pub fn sin(x: f64) -> f64 {
    let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        if ix < 0x3e50_0000 {
            return x;
        }
        return k_sin(x, 0.0, false);
    }
    if ix >= 0x7ff0_0000 {
        return f64::NAN;
    }
    let (n, y0, y1) = rem_pio2(x);
    match n & 3 {
        0 => k_sin(y0, y1, true),
        1 => k_cos(y0, y1),
        2 => -k_sin(y0, y1, true),
        _ => -k_cos(y0, y1),
    }
}

/// The cosine of `x` (radians): NaN for NaN and infinite `x`.
///
/// Method: reduce `x` modulo pi/2 (`rem_pio2`), then the cosine or sine kernel
/// by quadrant.
#[inline]
pub fn cos(x: f64) -> f64 {
    let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        if ix < 0x3e46_a09e {
            return 1.0;
        }
        return k_cos(x, 0.0);
    }
    if ix >= 0x7ff0_0000 {
        return f64::NAN;
    }
    let (n, y0, y1) = rem_pio2(x);
    match n & 3 {
        0 => k_cos(y0, y1),
        1 => -k_sin(y0, y1, true),
        2 => -k_cos(y0, y1),
        _ => k_sin(y0, y1, true),
    }
}

/// `(sin(x), cos(x))` with one argument reduction; the same bits as
/// [`sin`] and [`cos`].
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        if ix < 0x3e46_a09e {
            let s = if ix < 0x3e50_0000 {
                x
            } else {
                k_sin(x, 0.0, false)
            };
            return (s, 1.0);
        }
        return (k_sin(x, 0.0, false), k_cos(x, 0.0));
    }
    if ix >= 0x7ff0_0000 {
        return (f64::NAN, f64::NAN);
    }
    let (n, y0, y1) = rem_pio2(x);
    let s = k_sin(y0, y1, true);
    let c = k_cos(y0, y1);
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// The tangent of `x` (radians): NaN for NaN and infinite `x`, `x` itself for
/// `|x| < 2^-27`.
///
/// Method: reduce `x` modulo pi/2 (`rem_pio2`), then the tangent kernel, which
/// returns `-1/tan` in odd quadrants.
#[inline]
pub fn tan(x: f64) -> f64 {
    let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        if ix < 0x3e40_0000 {
            return x;
        }
        return k_tan(x, 0.0, false);
    }
    if ix >= 0x7ff0_0000 {
        return f64::NAN;
    }
    let (n, y0, y1) = rem_pio2(x);
    k_tan(y0, y1, n & 1 != 0)
}

/// `x 2^n` for `|n|` up to about 2200, rounding once (musl `scalbn`).
#[inline]
fn scalbn(x: f64, n: i32) -> f64 {
    let p1023 = f64::from_bits(0x7fe0_0000_0000_0000);
    // 2^-1022 2^53 = 2^-969.
    let pm969 = f64::from_bits(0x0360_0000_0000_0000);
    let mut y = x;
    let mut n = n;
    if n > 1023 {
        y *= p1023;
        n -= 1023;
        if n > 1023 {
            y *= p1023;
            n -= 1023;
            if n > 1023 {
                n = 1023;
            }
        }
    } else if n < -1022 {
        y *= pm969;
        n += 1022 - 53;
        if n < -1022 {
            y *= pm969;
            n += 1022 - 53;
            if n < -1022 {
                n = -1022;
            }
        }
    }
    y * f64::from_bits(((0x3ff + n) as u64) << 52)
}

/// The exponential `e^x`: NaN for NaN, `inf` above 709.78 (and for `inf`), 0
/// below -745.13 (and for `-inf`), subnormal results in between.
///
/// Method (fdlibm `e_exp.c`): `x = k ln2 + r` with `|r| <= ln2/2` and ln2 in
/// two parts (the first with trailing zeros, so `k ln2hi` is exact); `e^r` by a
/// degree-5 rational approximation (Remez) of `r (e^r + 1)/(e^r - 1)`; the
/// result scaled by `2^k`.
#[inline]
pub fn exp(x: f64) -> f64 {
    const LN2HI: f64 = 0.6931471803691238; // 0x3FE62E42FEE00000
    const LN2LO: f64 = 1.9082149292705877e-10; // 0x3DEA39EF35793C76
    const INVLN2: f64 = core::f64::consts::LOG2_E; // 0x3FF71547652B82FE
    const P1: f64 = 0.16666666666666602; // 0x3FC555555555553E
    const P2: f64 = -0.0027777777777015593; // 0xBF66C16C16BEBD93
    const P3: f64 = 6.613756321437934e-05; // 0x3F11566AAF25DE2C
    const P4: f64 = -1.6533902205465252e-06; // 0xBEBBBD41C5D26BF1
    const P5: f64 = 4.1381367970572385e-08; // 0x3E66376972BEA4D0
    const O_THRESHOLD: f64 = 709.782712893384; // 0x40862E42FEFA39EF
    const U_THRESHOLD: f64 = -745.1332191019411; // 0xC0874910D52D3051
    let hx_signed = (x.to_bits() >> 32) as u32;
    let negative = hx_signed >> 31 != 0;
    let hx = hx_signed & 0x7fff_ffff;
    if hx >= 0x4086_232b {
        if x.is_nan() {
            return x;
        }
        if x > O_THRESHOLD {
            return f64::INFINITY;
        }
        if x < U_THRESHOLD {
            return 0.0;
        }
    }
    let k: i32;
    let hi: f64;
    let lo: f64;
    let r: f64;
    if hx > 0x3fd6_2e42 {
        // |x| > ln2/2
        k = if hx >= 0x3ff0_a2b2 {
            // |x| >= 1.5 ln2
            (INVLN2 * x + if negative { -0.5 } else { 0.5 }) as i32
        } else if negative {
            -1
        } else {
            1
        };
        hi = x - f64::from(k) * LN2HI;
        lo = f64::from(k) * LN2LO;
        r = hi - lo;
    } else if hx > 0x3e30_0000 {
        // |x| > 2^-28
        k = 0;
        hi = x;
        lo = 0.0;
        r = x;
    } else {
        return 1.0 + x;
    }
    let rr = r * r;
    let c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
    let y = 1.0 + (r * c / (2.0 - c) - lo + hi);
    if k == 0 {
        y
    } else {
        scalbn(y, k)
    }
}
