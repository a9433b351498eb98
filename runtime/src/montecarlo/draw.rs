//! The draws of a campaign: draw `i` is a function of the campaign seed and
//! `i` alone (its own random stream), shared by every configuration and
//! scenario (common random numbers), and turns into `--set` values of the
//! `[disturbances]` section.

use crate::disturbance::Rng;
use crate::error::Result;
use crate::settings::{InertiaDraw, MonteCarlo, Settings};

/// The stream of the campaign seed that draw 0 takes; draw `i` takes
/// `DRAW_STREAM + i` (away from the streams a run uses).
const DRAW_STREAM: u64 = 1 << 32;

/// The uncertain quantities of one draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Draw {
    /// Draw index.
    pub index: u32,
    /// The run's `disturbances.seed` (turbulence and sensor noise), below 2^63.
    pub seed: u64,
    /// The plant's mass factor, `disturbances.mass_scale`.
    pub mass_scale: f64,
    /// The plant's inertia factors, `disturbances.inertia_scale`.
    pub inertia_scale: [f64; 3],
    /// Mean wind speed (m/s), horizontal.
    pub wind_speed: f64,
    /// Direction the mean wind blows towards, from earth x (rad, `[0, 2 pi)`).
    pub wind_direction: f64,
    /// Motor time constant (s).
    pub motor_time_constant: f64,
    /// Dryden intensities (m/s): `montecarlo.turbulence_per_wind` times the wind speed.
    pub turbulence_intensity: [f64; 3],
}

/// `x`, or 0 below 1e-300 in magnitude (the settings refuse nearly subnormal
/// numbers; a tiny range times a tiny draw must not make an invalid overlay).
fn flush(x: f64) -> f64 {
    if x.abs() < 1e-300 {
        0.0
    } else {
        x
    }
}

/// `1 + e (2 u - 1)` for `u` uniform in (0, 1]: uniform in `[1 - e, 1 + e]`.
fn around_one(rng: &mut Rng, e: f64) -> f64 {
    1.0 + e * (2.0 * rng.uniform() - 1.0)
}

impl Draw {
    /// Draw `index` of the campaign `mc`. Every quantity is drawn, in a
    /// fixed order, whatever the ranges, so that changing one range leaves
    /// the others' values alone.
    pub fn new(mc: &MonteCarlo, index: u32) -> Draw {
        let mut rng = Rng::new(mc.seed, DRAW_STREAM + index as u64);
        let seed = rng.next_u64() >> 1;
        let mass_scale = around_one(&mut rng, mc.mass_error);
        let mut inertia_scale: [f64; 3] =
            std::array::from_fn(|_| around_one(&mut rng, mc.inertia_error));
        if mc.inertia_axes == InertiaDraw::Common {
            inertia_scale = [inertia_scale[0]; 3];
        }
        let wind_speed = flush(mc.wind_speed_max * rng.uniform());
        let wind_direction = std::f64::consts::TAU * (1.0 - rng.uniform());
        let motor_time_constant = flush(mc.motor_time_constant_max * rng.uniform());
        Draw {
            index,
            seed,
            mass_scale,
            inertia_scale,
            wind_speed,
            wind_direction,
            motor_time_constant,
            turbulence_intensity: mc.turbulence_per_wind.map(|k| flush(k * wind_speed)),
        }
    }

    /// The mean wind vector (m/s, earth frame).
    pub fn mean_wind(&self) -> [f64; 3] {
        let (s, c) = self.wind_direction.sin_cos();
        [flush(self.wind_speed * c), flush(self.wind_speed * s), 0.0]
    }

    /// The overlay of `[disturbances]` this draw is, and `yaw_hold.enabled`
    /// from `montecarlo.yaw_hold`, as `(key, value)` pairs in `--set` syntax
    /// (numbers written so that they parse back exactly).
    pub fn sets(&self, mc: &MonteCarlo) -> Vec<(String, String)> {
        let arr = |v: &[f64]| {
            let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", items.join(","))
        };
        let n = mc.noise;
        [
            ("seed", self.seed.to_string()),
            ("mass_scale", format!("{:?}", self.mass_scale)),
            ("inertia_scale", arr(&self.inertia_scale)),
            ("mean_wind", arr(&self.mean_wind())),
            ("turbulence_intensity", arr(&self.turbulence_intensity)),
            ("unmodelled_drag", arr(&mc.unmodelled_drag)),
            ("noise_position", format!("{:?}", n[0])),
            ("noise_velocity", format!("{:?}", n[1])),
            ("noise_angle", format!("{:?}", n[2])),
            ("noise_rate", format!("{:?}", n[3])),
            (
                "motor_time_constant",
                format!("{:?}", self.motor_time_constant),
            ),
            ("computation_delay", mc.computation_delay.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (format!("disturbances.{k}"), v))
        .chain([("yaw_hold.enabled".to_string(), mc.yaw_hold.to_string())])
        .collect()
    }

    /// The overlay as `dnmpc run` arguments: `--set key=value ...`.
    pub fn set_args(&self, mc: &MonteCarlo) -> String {
        self.sets(mc)
            .iter()
            .map(|(k, v)| format!("--set {k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// `base` with this draw's overlay applied (as `--set` would).
    pub fn settings(&self, base: &Settings) -> Result<Settings> {
        let mut s = base.clone();
        for (k, v) in self.sets(&base.montecarlo) {
            s = s.with(&k, &v)?;
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_their_ranges_and_repeat() {
        let mc = MonteCarlo::default();
        for i in 0..200 {
            let d = Draw::new(&mc, i);
            assert_eq!(d, Draw::new(&mc, i));
            assert!((0.8..=1.2).contains(&d.mass_scale), "{d:?}");
            assert!(d.inertia_scale.iter().all(|v| (0.7..=1.3).contains(v)));
            assert!((0.0..=5.0).contains(&d.wind_speed));
            assert!((0.0..std::f64::consts::TAU).contains(&d.wind_direction));
            assert!(d.seed < 1 << 63);
        }
        assert_ne!(Draw::new(&mc, 0), Draw::new(&mc, 1));
        // one factor for all three axes; the other quantities unchanged
        let common = MonteCarlo {
            inertia_axes: InertiaDraw::Common,
            ..MonteCarlo::default()
        };
        let (a, b) = (Draw::new(&mc, 5), Draw::new(&common, 5));
        assert_eq!(b.inertia_scale, [a.inertia_scale[0]; 3]);
        assert_eq!(
            (a.mass_scale, a.wind_speed, a.seed),
            (b.mass_scale, b.wind_speed, b.seed)
        );
    }

    #[test]
    fn the_overlay_parses_back_exactly() {
        let base = Settings::default();
        let d = Draw::new(&base.montecarlo, 3);
        let s = d.settings(&base).unwrap();
        assert_eq!(s.disturbances.mass_scale, d.mass_scale);
        assert_eq!(s.disturbances.inertia_scale, d.inertia_scale);
        assert_eq!(s.disturbances.mean_wind, d.mean_wind());
        assert_eq!(s.disturbances.turbulence_intensity, d.turbulence_intensity);
        assert_eq!(s.disturbances.seed, d.seed);
        assert!(s.yaw_hold.enabled && !base.yaw_hold.enabled);
    }
}
