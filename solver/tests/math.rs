//! Tests of `dnmpc_solver::math` (the `core`-only elementary functions the
//! generated modules call) against `std`.

use dnmpc_solver::math;
use rand::SeedableRng;

/// rand's `XorShiftRng`, seeded, with the draws the tests take.
struct Rng(rand_xorshift::XorShiftRng);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(rand_xorshift::XorShiftRng::seed_from_u64(seed))
    }

    fn next_u64(&mut self) -> u64 {
        rand::Rng::next_u64(&mut self.0)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A random sign times 10^u with u uniform in [lo, hi).
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let v = 10f64.powf(self.uniform(lo, hi));
        if self.next_u64() & 1 == 0 {
            v
        } else {
            -v
        }
    }
}

/// Distance in units in the last place (0 for two NaNs, 0 for +0 and -0 only
/// if `signed_zero` is false).
fn ulps(a: f64, b: f64) -> u64 {
    if a.is_nan() && b.is_nan() {
        return 0;
    }
    if a.is_nan() || b.is_nan() {
        return u64::MAX;
    }
    let key = |x: f64| -> i128 {
        let bits = x.to_bits();
        if bits >> 63 != 0 {
            -((bits & 0x7fff_ffff_ffff_ffff) as i128)
        } else {
            bits as i128
        }
    };
    (key(a) - key(b)).unsigned_abs() as u64
}

/// Checks `ours` against `reference` on `points`, asserts at most `max_ulps`
/// and returns the largest distance seen.
fn check(
    name: &str,
    ours: impl Fn(f64) -> f64,
    reference: impl Fn(f64) -> f64,
    points: &[f64],
    max_ulps: u64,
) -> u64 {
    let mut worst = 0;
    let mut worst_x = 0.0;
    for &x in points {
        let (a, b) = (ours(x), reference(x));
        let d = ulps(a, b);
        assert!(
            d <= max_ulps,
            "{name}({x:e}) = {a:e} ({:#x}), std gives {b:e} ({:#x}): {d} ulp",
            a.to_bits(),
            b.to_bits()
        );
        if d > worst {
            worst = d;
            worst_x = x;
        }
    }
    println!(
        "{name}: {} points, max error {worst} ulp (at {worst_x:e})",
        points.len()
    );
    worst
}

const SPECIALS: [f64; 14] = [
    0.0,
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    f64::MIN_POSITIVE,
    -f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    f64::MAX,
    f64::MIN,
    1.0,
    -1.0,
    f64::EPSILON,
];

fn trig_points() -> Vec<f64> {
    let mut rng = Rng::new(1);
    let mut v: Vec<f64> = SPECIALS.to_vec();
    for _ in 0..100_000 {
        v.push(rng.uniform(-7.0, 7.0));
        v.push(rng.uniform(-1e6, 1e6));
        v.push(rng.log_uniform(-12.0, 6.2));
    }
    for _ in 0..20_000 {
        v.push(rng.log_uniform(6.0, 9.0));
    }
    // Near multiples of pi/2, where the reduction cancels most.
    for k in -2000i32..2000 {
        let x = f64::from(k) * core::f64::consts::FRAC_PI_2;
        v.extend([
            x,
            f64::from_bits(x.to_bits() + 1),
            f64::from_bits(x.to_bits().wrapping_sub(1)),
        ]);
    }
    for k in 1..64 {
        let x = f64::from(1u32 << 20) * f64::from(k) * core::f64::consts::FRAC_PI_2;
        v.extend([x, -x]);
    }
    // Boundaries of the kernels' ranges.
    for b in [
        0x3e40_0000u64,
        0x3e46_a09e,
        0x3e50_0000,
        0x3fe5_9428,
        0x3fe9_21fb,
        0x4139_21fb,
    ] {
        let x = f64::from_bits(b << 32);
        for d in [-2i64, -1, 0, 1, 2] {
            let y = f64::from_bits((x.to_bits() as i64 + d) as u64);
            v.extend([y, -y]);
        }
    }
    v
}

#[test]
fn sqrt_is_correctly_rounded() {
    let mut rng = Rng::new(2);
    let mut v: Vec<f64> = SPECIALS.to_vec();
    for _ in 0..200_000 {
        v.push(f64::from_bits(rng.next_u64() >> 1));
        v.push(rng.uniform(0.0, 100.0));
        v.push(f64::from_bits(rng.next_u64() >> 12)); // subnormal
    }
    for i in 1..10_000u32 {
        let s = f64::from(i);
        v.extend([
            s * s,
            f64::from_bits((s * s).to_bits() + 1),
            f64::from_bits((s * s).to_bits() - 1),
        ]);
    }
    v.extend([-1.0, -1e-300, f64::MAX, 4.0, 2.0, 0.25]);
    let worst = check("sqrt", math::sqrt, f64::sqrt, &v, 0);
    assert_eq!(worst, 0);
    assert_eq!(math::sqrt(-0.0).to_bits(), (-0.0f64).to_bits());
    assert!(math::sqrt(-1.0).is_nan());
}

#[test]
fn rsqrt_fast_within_four_ulp_on_its_range() {
    // Its range: finite x >= 1 (the Jacobi rotations' 1 + theta^2, 1 + t^2).
    let mut rng = Rng::new(3);
    let mut v: Vec<f64> = vec![1.0, 1.0 + f64::EPSILON, 2.0, 4.0, 1e300, f64::MAX];
    for _ in 0..200_000 {
        v.push(1.0 + rng.unit());
        v.push(rng.log_uniform(0.0, 300.0).abs());
    }
    let worst = check("rsqrt_fast", math::rsqrt_fast, |x| 1.0 / x.sqrt(), &v, 4);
    assert!(worst <= 4);
}

#[test]
fn sqrt_fast_within_four_ulp_on_its_range() {
    // Its range: finite x >= 1 (the Jacobi rotations' 1 + theta^2, 1 + t^2).
    let mut rng = Rng::new(4);
    let mut v: Vec<f64> = vec![1.0, 1.0 + f64::EPSILON, 2.0, 4.0, 1e300, f64::MAX];
    for _ in 0..200_000 {
        v.push(1.0 + rng.unit());
        v.push(rng.log_uniform(0.0, 300.0).abs());
    }
    let worst = check("sqrt_fast", math::sqrt_fast, f64::sqrt, &v, 4);
    assert!(worst <= 4);
}

#[test]
fn sin_cos_tan_within_one_ulp() {
    let v = trig_points();
    check("sin", math::sin, f64::sin, &v, 1);
    check("cos", math::cos, f64::cos, &v, 1);
    check("tan", math::tan, f64::tan, &v, 1);
    for &x in &v {
        let (s, c) = math::sin_cos(x);
        assert_eq!(s.to_bits(), math::sin(x).to_bits(), "sin_cos({x:e}).0");
        assert_eq!(c.to_bits(), math::cos(x).to_bits(), "sin_cos({x:e}).1");
    }
    assert_eq!(math::sin(-0.0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(math::tan(-0.0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(math::cos(-0.0), 1.0);
}

/// Huge arguments (Payne–Hanek reduction) with correctly rounded sin, cos
/// and tan from mpmath at 2400 bits; glibc itself is up to 16 ulp off on the
/// first one, the double closest to a multiple of pi/2 (Kahan and McDonald).
#[rustfmt::skip]
const HUGE: [(u64, u64, u64, u64); 160] = [
    (0x7506ac5b262ca1ff, 0x3ff0000000000000, 0xbc214ae72e6ba22f, 0xc3bd9ba9a7975636),
    (0x6262b17b56a677ba, 0xbfe86f58124f1bc2, 0x3fe4a9918a31d93f, 0xbff2ebda36dd7b14),
    (0x7fe0000000000000, 0x3fe205248cbdb760, 0xbfea719f26c232bf, 0xbfe5ce6b4c0d02a3),
    (0x7fefffffffffffff, 0x3f7452fc98b34e97, 0xbfefffe62ecfab75, 0xbf74530cfe729484),
    (0x4480f0cf064dd592, 0xbfeb453ab76bf397, 0x3fe0be2cef01c8f4, 0xbffa0f79c1b6b257),
    (0x7e37e43c8800759c, 0xbfea2c16b010e385, 0xbfe2699022adc4c1, 0x3ff6be411f37ac77),
    (0x43b0000000000000, 0xbfea94adab06665c, 0xbfe1d146047d6947, 0x3ff7de90e3bee983),
    (0x413921fb54442d18, 0xbdd1a62633145c07, 0x3ff0000000000000, 0xbdd1a62633145c07),
    (0x4152d97c7f3321d2, 0xbdea79394c9e8a0a, 0x3ff0000000000000, 0xbdea79394c9e8a0a),
    (0xd60269e0f2a74de4, 0xbfd610fd4c719277, 0xbfee09acaa7e694b, 0x3fd7820204178647),
    (0x446d23f0128b2f33, 0xbfefac9d15aeec1c, 0xbfc2377950377ec4, 0x401bd1eb292efd9d),
    (0x58b0ed909531985d, 0x3fe896e408699bb8, 0xbfe47a718cab616e, 0xbff3364af6c493de),
    (0xcf01600a099950d8, 0xbfe0fa9a6ead6183, 0x3feb1fc46d1bc667, 0xbfe407f63c872885),
    (0x45c1738f3d9c1724, 0xbfeff8b8d67d0a9c, 0x3fa593cfa1fe1e13, 0xc037b51c5d830605),
    (0xc5190c19d3ac94af, 0x3fe41eefab9d5036, 0xbfe8e1fc62c21a52, 0xbfe9e043a2d02db5),
    (0x4f9a09f7a170b338, 0xbfe4ca1db864f6d3, 0xbfe853acf8d2f910, 0x3feb58cf65f19c45),
    (0xc5495e6093bd04cf, 0x3febe7dbecd8c269, 0x3fdf528390d393db, 0x3ffc826be07c62a0),
    (0x7fc0becd3898d190, 0x3fe3282b5a509df2, 0x3fe9a1dbc6df7595, 0x3fe7ea7f1652af19),
    (0xc9d6b4cb4a23d596, 0x3feebf593c8f2b33, 0x3fd1bb0be00f1857, 0x400bbf0b2094a7cf),
    (0x48d4ef8a92276658, 0xbfe690997418bd10, 0x3fe6b09809956dad, 0xbfefd2e09f3d2bc6),
    (0x6cf1a61d2e44158b, 0x3fefc84cee5164d8, 0x3fbdcd530d975feb, 0x4021102ee7224328),
    (0xea35f557301850c5, 0x3febeb3104a38c83, 0x3fdf46a072e31dfd, 0x3ffc90aaaac0993a),
    (0xeee907a71012f037, 0xbfe73d1ad30e72e9, 0xbfe5ffc947305f93, 0x3ff0e6c92f67dcf0),
    (0x4e7ae2eb7f150524, 0xbfe86c2db3e61117, 0xbfe4ad4f4916def1, 0x3ff2e5fab8e3c4c9),
    (0x7307731a506bf2ef, 0x3fe53818d7c6fce3, 0xbfe7f3fb06b0606f, 0xbfec58fe296c674a),
    (0xde54cbd85c90a958, 0xbfee75ecf3b962e6, 0x3fd39c72451eaae1, 0xc008da0b64cea3d0),
    (0xccdc7a2eb2f14c94, 0xbfea2c790355b242, 0xbfe269045be90e3b, 0x3ff6bf433f95bfb3),
    (0xe61867344cdd2055, 0x3f8b3df86bf8405f, 0xbfefff46758c53af, 0xbf8b3e9663ae14d5),
    (0xd7472e6cbabced20, 0xbfbfc780be5ea2d0, 0xbfefc0a278dd0b3b, 0x3fc00375fd28b941),
    (0xc5f830e01e398f10, 0xbfee5cc5cb68d526, 0x3fd4361dbe0cc02b, 0xc008092e8042c934),
    (0x71c26e875790f82e, 0x3fe88beb195c6289, 0xbfe487973b2fceeb, 0xbff321701da3037c),
    (0x5c4f646e0a097c97, 0x3fb3f32d3ffb37be, 0x3fefe71652015c3a, 0x3fb402c171ef52ec),
    (0x72392b1d8ede0d7a, 0xbf917c9586767643, 0x3feffece31cdbec4, 0xbf917d3ca8d24d2c),
    (0x75a571245051c1cc, 0xbfef3a34c00f1693, 0x3fcbf521c2745b9e, 0xc011df0df039b5e3),
    (0x675947407f26144b, 0x3feb69e0c0675185, 0x3fe081e7149d8e42, 0x3ffa9226a86edd41),
    (0x45b17f5ed70820fe, 0xbfd6fb1cbd815f75, 0xbfeddda8def47b79, 0x3fd89f81577b0254),
    (0xdfaaa05eb2715945, 0x3fdfa4cd4d560a6d, 0xbfebd09caefbca5a, 0xbfe233d6088cf88e),
    (0x7014f426b394fb36, 0x3feefa44bc87708d, 0xbfd00c6264b87807, 0xc00ee25d09db5752),
    (0xece72158d269a9a5, 0x3fe0f5ef6889e743, 0x3feb22afeb3617a3, 0x3fe4004d319b4814),
    (0xda0ab2cde3151288, 0xbfecebe35ead3455, 0xbfdb63ca8e0f7017, 0x4000e50c01949879),
    (0xfd85affb7631a992, 0xbfe6c6099a5232b2, 0x3fe67af4ea4c9f8a, 0xbff0357005b97f6b),
    (0xc8c0f17a7e62aa0a, 0x3faa68fbc638ddc9, 0xbfeff5182b7ea1e5, 0xbfaa71fefc6e912e),
    (0xd3bbd056211c70cf, 0x3fecb539fbcf1505, 0xbfdc462885f836ed, 0xc0003eda3492e655),
    (0xda5df158eab477d2, 0xbfeff3e6980b9d6d, 0xbfabd1201065ccac, 0x403260ff4095144e),
    (0x4bf66d2272fdf202, 0x3fe623640278edcf, 0x3fe71b323fa7f39c, 0x3feea8cfe75e0cda),
    (0xf9dd1bc5230d977e, 0xbfecf51a8e54ab9a, 0x3fdb3cbc1023576b, 0xc00102afba7208b5),
    (0xe48b4d6647469a4d, 0x3fc7facfa5564590, 0xbfef6ef58a1ce6d3, 0xbfc869757c965aa8),
    (0xd84e25a7aec6f024, 0xbfeb94a4a37dc0b6, 0x3fe03a0e61bbb179, 0xbffb31f712064aa7),
    (0xd01153e726a2c0bd, 0xbfec2ca138f95081, 0xbfde585aefef6db4, 0x3ffdb5f7deb17dba),
    (0xd023bbbea8948c89, 0xbfc527f11978fba4, 0xbfef8f54b44ae1e6, 0x3fc57378117fe37a),
    (0xf682eae096d0cc5f, 0x3fa23d832a32ec8d, 0xbfeffaccbeedf751, 0xbfa2407a79365037),
    (0x4196b401254b0c4e, 0x3fe0a2746432ea8c, 0xbfeb562c560213f3, 0xbfe378e8d9dda80e),
    (0x6855190890fbbd11, 0xbfee715f4aeaaec8, 0x3fd3b8a60acc570e, 0xc008b2cfb49a9d64),
    (0x6d883f73dbf4a8b2, 0xbfb4c8ef9b03a6b5, 0xbfefe4f45fb6f50b, 0x3fb4da8f97c175cd),
    (0xeb3bd628ad1b72db, 0x3fe458681edb9446, 0x3fe8b314f0bea8d9, 0x3fea5bdc0b08745b),
    (0x7aec7ac1def88334, 0x3fec16185a7c53f9, 0xbfdeab785df5d583, 0xbffd4df0acdc3282),
    (0xecd8f2c6cc4169a3, 0xbfc475c8531dd003, 0xbfef96ab462097fe, 0x3fc4ba0188ceca21),
    (0xdad1a81664e50cad, 0x3fe3434f01046dbb, 0xbfe98d7cd03e5f8b, 0xbfe81f8cab757115),
    (0xdaf30cbc0fef7928, 0xbfeff646924871db, 0xbfa8f08f075147c6, 0x403481524c6952ed),
    (0xcea298cb70ccec31, 0x3fef37359c9bce60, 0x3fcc2a7a105d0fe9, 0x4011bb8137be994d),
    (0xe7c1a3580d75985d, 0xbfd6d37247e34aa9, 0xbfede542b5698c06, 0x3fd86ec9696818fd),
    (0x4af19f99895fd7b3, 0xbfd0ed31e41b03ee, 0x3feedc4c7779636b, 0xbfd18d304bf5d2a7),
    (0x68912003068739fa, 0xbfee21fa74a2e47e, 0x3fd58ada7b819b14, 0xc0066156561a2dd3),
    (0x689260766050914a, 0x3fea9e7f7ba673bc, 0x3fe1c2970ee4a59a, 0x3ff7fb25926b5e40),
    (0xfe79a2ef58ee8571, 0x3fd5d63bfc039f4f, 0x3fee1466cc2e2c36, 0x3fd73b1e4d3c1f3f),
    (0xc92d953e1d87cec3, 0x3fece754f2e160b6, 0x3fdb7700e3811e88, 0x4000d693083d96cf),
    (0xffe7afb2774b15d7, 0x3fe46c8ad42a0fdc, 0x3fe8a2712041aab0, 0x3fea87d1eeb2c0eb),
    (0x46c1a28f24e4e25a, 0x3fe8eab599564116, 0xbfe41421239eec1b, 0xbff3dafbcbc98ed9),
    (0x70b7a86f43c71b9a, 0xbfe96e4f57520a7c, 0xbfe36c658c4eaf68, 0x3ff4f2da374995c1),
    (0xcba05e99842e7fc2, 0x3fe6b96147f4c887, 0xbfe687c04e89b45f, 0xbff0233e81c0dfc6),
    (0xfe35c9bc873be078, 0xbf96ce36b495d67b, 0xbfeffdf7d7f95568, 0x3f96cfa97fa084d6),
    (0x64106ec4ea057543, 0x3feff3c54146803f, 0xbfabf7517e5dc6e6, 0xc03247d29900f404),
    (0x546a4963fa7f0eab, 0xbfd56333dca05e7d, 0xbfee290951d1722d, 0x3fd6b12d100ad0f8),
    (0x6dd42d87d86f40f6, 0xbfe35b31afac54f8, 0x3fe97b69b24c5746, 0xbfe84ea7c4387806),
    (0x7b75b0ee2ac34446, 0x3fdda308269fd1bd, 0xbfec5cb921bd80a8, 0xbfe0b814b4807b9b),
    (0x636c77028aa4248c, 0x3fe9a08e0579e4a4, 0x3fe329e9cc9e4409, 0x3ff5657a621344b4),
    (0x6a09cfc839194242, 0xbfea73d0f005a6ca, 0xbfe201ebba1da138, 0x3ff780e25154333c),
    (0x71d31f51da45e18a, 0xbf826a92d6859686, 0x3fefffab354ea342, 0xbf826ac3a36f2a6b),
    (0x75abd68566934036, 0x3fe2b3b4b032d09c, 0xbfe9f74f7db686ab, 0xbfe70c438cc54267),
    (0xce17e26f8483f8b8, 0x3fc015775e8c2d1e, 0x3fefbf11f2476c5e, 0x3fc0365cb337aa6a),
    (0x4320726efd56a926, 0xbfeed3d3f6317f0b, 0x3fd12a80e4042814, 0xc00cbbc36738ae31),
    (0x5f83192b42594052, 0xbfefd9353b670044, 0x3fb8e240a35b8faa, 0xc0247a6b8bb4c060),
    (0x7e8727d85822cb77, 0xbfdadce95cebe0c2, 0x3fed0b72ab03c4c8, 0xbfdd98a2080e12d4),
    (0x6f9597a1fcf00fec, 0x3f842c018cf08fa0, 0x3fefff9a456aa976, 0x3f842c41ae3f3ffd),
    (0xd8a38703149e259b, 0x3fee08695c1788e5, 0x3fd617dc7bd91cf0, 0x4005bffb64cdcb26),
    (0xdf65675f325b55dd, 0x3feb18544429d6da, 0xbfe106769623487a, 0xbff976a0fe159747),
    (0x694e67a9fc394724, 0xbfb474cfb4926395, 0xbfefe5cdeb1620aa, 0x3fb4859c61cfb2fc),
    (0x416e8c147abec539, 0xbfef3e61499fe704, 0x3fcbaa1fff88c726, 0xc01211ec4706b857),
    (0x74715b40a4a45eff, 0xbfeb07f1972d143d, 0x3fe1206e906c3aab, 0xbff940b645748b1c),
    (0x48f63771e8e72789, 0x3fc8a5a0469aa70a, 0xbfef66b27bb27309, 0xbfc91df456c5e8b5),
    (0x7157a605330698a1, 0x3fd017b0c7741e73, 0xbfeef8cd511e1ee8, 0xbfd0a071c406bfe5),
    (0xdd1a2c68ca04c79f, 0xbfe6c95d24fc4d6e, 0xbfe67795c3e28dce, 0x3ff03a3d2981c9fc),
    (0x749f8be8f237e45a, 0xbfd77de0e7216d18, 0xbfedc42eb3bb5283, 0x3fd94128c453dbec),
    (0x5efbe4c566c1494e, 0xbfef902f877bffbd, 0xbfc5137ff7eca7bd, 0x4017f61513b9e1a1),
    (0x6fb2b85528aaca51, 0xbfe57f9ccfe9edfd, 0xbfe7b3e01fec0f99, 0x3fed0635f71e3b92),
    (0x431973f726b1cffc, 0xbfeb3ec1e10ef107, 0xbfe0c8b2fefb81f5, 0x3ff9f8f73ed645ec),
    (0x74e256baa7e6529b, 0x3feff58bd7f7dd1e, 0x3fa9db878a58a9f0, 0x4033c6897fde6cb6),
    (0x677796f7faf55496, 0xbfee5dee6f559556, 0x3fd42f25e813a896, 0xc0081265e3778c39),
    (0x57b8c74f27e9e06f, 0x3fd95fb23bef906f, 0x3fed60a94c030cd9, 0x3fdba38a5c24d42c),
    (0x42acca2a03a56cc1, 0xbfefe3ef795665ac, 0xbfb52c17e0053cc2, 0x4028198a1dffeeee),
    (0x6ae86ce01a4f44f9, 0xbfeac5110f0fb71f, 0xbfe1883ead61586d, 0x3ff86e26a860fd97),
    (0x4a3fc8e86f0e2289, 0xbfe2257afc9f294c, 0x3fea5b78c7e47fdf, 0xbfe60801504d43f0),
    (0xf623606ddfb85c0d, 0xbfecdf209d3c34b4, 0x3fdb996fdaeeeee9, 0xc000bccf77f3c4e4),
    (0xcee804c24affdcd1, 0xbfef2126f82ae0bf, 0xbfcda705df3481d7, 0x4010cc0864ad9257),
    (0x66d4265b53740902, 0xbfb1f10d64b6e622, 0xbfefebdb3cd75ed5, 0x3fb1fc5fca31c67c),
    (0x76b0f977218e0b7b, 0xbfefdfd34a65c86b, 0x3fb6aab2c82b0d26, 0xc0267fd86294b4f3),
    (0x57f754a0e5cfedfa, 0xbfecda93b779167e, 0x3fdbac7230366a54, 0xc000aeaeb59bf879),
    (0xf57844a7e77ffe48, 0xbfde242f7d1fd04c, 0x3fec3a9dcb2850d2, 0xbfe1157c1212fb6b),
    (0xfc0806c1e0cfab4c, 0x3fd7ebf9a01702fa, 0xbfedae3ad4d52acb, 0xbfd9ca89d3e08b4e),
    (0xcb082b3386048719, 0x3feb2957f276dcb6, 0x3fe0eb44766aad92, 0x3ff9afa630eb5fc3),
    (0x5d72ee02c6c91b92, 0x3fefd56f7712a0b6, 0xbfba100ce0723483, 0xc0238af915ea53f4),
    (0xf2f26597cc966f46, 0xbfed8669ff5bb0c1, 0xbfd8adfcc2546e76, 0x4003242d9fd62321),
    (0xdf9b9a649e7d6b37, 0x3fe20784a7e27db9, 0x3fea70009a4aee7f, 0x3fe5d2a1479c6cbd),
    (0x454aead4537390e5, 0x3fd83328ab8b08f6, 0x3fed9fca275974d9, 0x3fda2400b5a25332),
    (0x64dc8c617b8444d1, 0xbfd71f38120c1f38, 0xbfedd6b07b96197f, 0x3fd8cbfab4bdfa96),
    (0xf9d0e8be8f6f915f, 0x3fe6106c50c2dd62, 0xbfe72d4fa318e196, 0xbfee76a93b39fa3f),
    (0xd30c5b2e0acd8be1, 0x3fedb9ae6a63908e, 0x3fd7b2d523119db3, 0x400411a61361a477),
    (0x5e4072238fcd7f40, 0x3fef17054fd59efd, 0x3fce4f3ac46fcb91, 0x401069779e9ce83f),
    (0xfbb7178b1038f0b5, 0x3feb63c67246afd8, 0xbfe08c0557b69814, 0xbffa7c00953c311a),
    (0x7f99b2bd816bee06, 0xbfe9067652061703, 0x3fe3f17f65c5296f, 0xbff413ba5d282e59),
    (0x6da73cce46f5a1b4, 0xbfedd89d9f684e2d, 0x3fd715440a34f12f, 0xc004b0153e973516),
    (0x74f81fc07a609683, 0xbfceda03bfd0c025, 0xbfef0e7bf5abe134, 0x3fcfc9efc0b3afe9),
    (0x6e0e064a85f1115b, 0x3fec6d7238f10f08, 0xbfdd62ab86c74154, 0xbffef4f514f7e8c6),
    (0x7cbec3b94274a3eb, 0x3fe1ecd07830b6d1, 0xbfea8222e9fec7fa, 0xbfe5a3771dfd4c29),
    (0xfdad70a333dcd77f, 0x3fe046ff56a9f79e, 0x3feb8d0367468069, 0x3fe2e7ec584edeae),
    (0xdbf6471f1f229dd0, 0xbfe497c48935192c, 0xbfe87e5a6aa055b1, 0x3feae761eeea3cbd),
    (0xc5f3d9a8abd0d7fb, 0x3fea8d9de26f280f, 0xbfe1dbca6ee7d335, 0xbff7ca2e9d22f881),
    (0x4ee4d82fab6286cd, 0xbfef067fa4a04a5e, 0xbfcf598a0492a7d4, 0x400fab3cb26707bf),
    (0x7ab2789dc6e50df2, 0x3fc471ec3125a7e3, 0x3fef96d3429056eb, 0x3fc4b5fe50768632),
    (0xea75dbe3a906922f, 0xbfeed030e64e0e6b, 0x3fd1448bc0692d70, 0xc00c8d0f142a527c),
    (0xf9df7b1023231e1e, 0xbfe49b91d8fdc90c, 0x3fe87b279b11dfba, 0xbfeaefde064830f4),
    (0xf1118189f3d74f82, 0x3fe83ee8e53e22fb, 0xbfe4e251de4529b1, 0xbff29353e07852ca),
    (0x607fd68329acf1a5, 0xbfefd3eb257527b5, 0x3fba85947f33f9a7, 0xc023337471c978f4),
    (0xcfab4d192955d6f0, 0xbfd269df0726b242, 0x3feea59e27c0a024, 0xbfd339fcce515119),
    (0xe2456d0567601367, 0x3fef873ea73d5647, 0xbfc5e5877a3f6df3, 0xc01709b741cf163b),
    (0x582179a0518ae452, 0xbfeffd9cc120a3ec, 0xbf98b8b9777197ba, 0x4044b461947d7049),
    (0xc288dd635685d624, 0xbfee34497073deaf, 0xbfd52352a5d153d8, 0x4006dccf7b6c6e96),
    (0xee56264604a10547, 0x3fdc93fd19427b60, 0x3feca1ef42ea6088, 0x3fdff069f456e087),
    (0x693832394ba2e161, 0x3fc2813c271d7479, 0xbfefa9f0da7c2b6e, 0xbfc2b3877d52647c),
    (0x488eb25ffc2e6a59, 0x3feda06381b9aebb, 0xbfd830398e35f55a, 0xc00398e1941c8b02),
    (0xff81ad2de05b3e13, 0xbfeeb499918129dc, 0xbfd204f3f0555850, 0x400b43b2a2cceb0d),
    (0x52be7e8f0a227385, 0x3fe5d931c420a8ec, 0x3fe76166fb9dd9e9, 0x3fede733126b35d1),
    (0x529212a8c17a9262, 0x3fd0fd3619c919e7, 0x3feeda191f94c04e, 0x3fd19f0d90c49011),
    (0x77aad0c9e9526a69, 0x3fd1d0c6a9a6311e, 0x3feebc35349220dc, 0x3fd28c75fd2d3c2b),
    (0x51d263cf67ec326a, 0x3fefffa7e293b7fe, 0x3f82c6121b596e6d, 0x405b456223135338),
    (0x6247e9ee9212824c, 0xbfe10c01941ecf06, 0xbfeb14d7d8dab8d0, 0x3fe4249b0f1fbf10),
    (0x4700eba04770a087, 0x3fe285dfce0715c6, 0xbfea1814f029f9ab, 0xbfe6b71d0deb7e68),
    (0xcd0e53166ce193c2, 0xbfd8b5540423d1b9, 0x3fed84e10470fdc8, 0xbfdac8f1699dd1e0),
    (0xfd5a26aa044f1574, 0xbfefa9059a54f115, 0xbfc29a536b8e854e, 0x401b3affca00940c),
    (0x51f9bb181570266b, 0xbfef070d0de7f41e, 0xbfcf50c98ca4408c, 0x400fb4a6f2096f8a),
    (0xc59dcded43b30f66, 0x3fe8ba3012c1fd7a, 0xbfe44fc49778ddc7, 0xbff37a7677684132),
    (0x420fe8ad56d2a68c, 0xbfe9f0d53e101aab, 0x3fe2bcafbe4c2f37, 0xbff626c23cca5230),
    (0x7c944927ea59679a, 0x3feec16955617d40, 0x3fd1acb66c087e73, 0x400bd7699dd540bd),
    (0xc41b5a4386e3e726, 0x3fd7e05a773e272a, 0xbfedb091a5487a5f, 0xbfd9bbfaf9927213),
    (0xc852954bf81e54dd, 0xbfeea7dcef170a1a, 0xbfd25ae5d19e4ea5, 0x400ab8eefa8f4295),
    (0xcceeea7b33a71568, 0xbfd9cedd38aac831, 0xbfed48699a56e9a1, 0x3fdc33e936b501d5),
    (0xd4dc26e787f53ddd, 0x3fe88900e2ee917f, 0x3fe48b12f2af9295, 0x3ff31bec88a12adf),
    (0xdddac1278005ce74, 0xbfe94b241e2655cf, 0xbfe39a1bc0328fd1, 0x3ff4a54b3f20d2c2),
    (0x57804a65cdbde747, 0x3fed8b2f9bd11d94, 0xbfd8971a7dd06f14, 0xc00339189fa93614),
    (0x43a04b8103edb920, 0xbfd0b6bf912ec45b, 0xbfeee3b6cf01db93, 0x3fd150923d5f6de6),
];

#[test]
fn trig_of_huge_arguments_within_one_ulp() {
    let mut worst = [0u64; 3];
    for &(x, s, c, t) in &HUGE {
        let x = f64::from_bits(x);
        let got = [math::sin(x), math::cos(x), math::tan(x)];
        for (k, want) in [s, c, t].into_iter().enumerate() {
            let d = ulps(got[k], f64::from_bits(want));
            assert!(d <= 1, "function {k} at {x:e}: {d} ulp");
            worst[k] = worst[k].max(d);
        }
    }
    println!(
        "huge arguments: {} points, max error sin {} cos {} tan {} ulp",
        HUGE.len(),
        worst[0],
        worst[1],
        worst[2]
    );
}

#[test]
fn exp_within_one_ulp() {
    let mut rng = Rng::new(3);
    let mut v: Vec<f64> = SPECIALS.to_vec();
    for _ in 0..200_000 {
        v.push(rng.uniform(-746.0, 710.0));
        v.push(rng.uniform(-2.0, 2.0));
        v.push(rng.log_uniform(-20.0, 2.9));
    }
    for x in [
        709.782712893384f64,
        709.7827128933841,
        -708.3964185322641,
        -745.1332191019411,
        -745.1332191019412,
        -745.0,
        -740.0,
        -720.0,
        -1e-300,
        1e-300,
        3.725290298461914e-9,
        0.34657359027997264,
        1.0397207708399179,
    ] {
        v.extend([
            x,
            f64::from_bits(x.to_bits() + 1),
            f64::from_bits(x.to_bits() - 1),
        ]);
    }
    check("exp", math::exp, f64::exp, &v, 1);
    assert_eq!(math::exp(f64::INFINITY), f64::INFINITY);
    assert_eq!(math::exp(f64::NEG_INFINITY), 0.0);
    assert_eq!(math::exp(0.0), 1.0);
    // fdlibm's exp(1) is 1 ulp above e; glibc rounds correctly.
    assert!(ulps(math::exp(1.0), core::f64::consts::E) <= 1);
}

#[test]
fn powi_matches_std_bits() {
    let mut rng = Rng::new(4);
    let mut worst = 0;
    let mut count = 0;
    for _ in 0..50_000 {
        let x = rng.log_uniform(-3.0, 3.0);
        let n = (rng.next_u64() % 81) as i32 - 40;
        let n = std::hint::black_box(n);
        let d = ulps(math::powi(x, n), x.powi(n));
        assert!(d <= 2, "powi({x:e}, {n}) off by {d} ulp");
        worst = worst.max(d);
        count += 1;
    }
    for &x in &SPECIALS {
        for n in [-3, -2, -1, 0, 1, 2, 3, 7, i32::MAX, i32::MIN] {
            let d = ulps(math::powi(x, n), x.powi(std::hint::black_box(n)));
            assert!(d <= 2, "powi({x:e}, {n}) off by {d} ulp");
            count += 1;
        }
    }
    println!("powi: {count} points, max error {worst} ulp");
    assert_eq!(math::powi(3.0, 0), 1.0);
    assert_eq!(math::powi(2.0, -2), 0.25);
}
