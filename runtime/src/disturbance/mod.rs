//! Disturbances of the simulated flight (`[disturbances]` settings): the
//! wind (mean plus Dryden turbulence) and the sensor noise; the model error
//! and the motor lag live in the plant. All draw from one seed; with the
//! defaults nothing is drawn and every value is exactly zero.

pub mod dryden;
pub mod rng;

pub use dryden::Dryden;
pub use rng::Rng;

use crate::settings::Settings;
use crate::state::State;

/// The stream of the seed the turbulence draws from.
const TURBULENCE_STREAM: u64 = 1;
/// The stream of the seed the sensor noise draws from.
const NOISE_STREAM: u64 = 2;

/// Gaussian sensor noise, one standard deviation per state channel.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorNoise {
    /// Standard deviation of each state component (state order).
    pub std: State,
    rng: Rng,
}

impl SensorNoise {
    /// The noise of `[disturbances]`: position, velocity, angle, rate groups.
    pub fn new(s: &Settings) -> SensorNoise {
        let d = &s.disturbances;
        let groups = [
            d.noise_position,
            d.noise_velocity,
            d.noise_angle,
            d.noise_rate,
        ];
        SensorNoise {
            std: std::array::from_fn(|i| groups[i / 3]),
            rng: Rng::new(d.seed, NOISE_STREAM),
        }
    }

    /// The measured state: `x` plus an independent normal draw per channel
    /// whose deviation is not 0 (`x` itself when every deviation is 0).
    pub fn measure(&mut self, x: &State) -> State {
        let mut out = *x;
        for (v, sd) in out.iter_mut().zip(self.std) {
            if sd != 0.0 {
                *v += sd * self.rng.normal();
            }
        }
        out
    }

    /// Number of random words drawn so far.
    pub fn draws(&self) -> u64 {
        self.rng.draws
    }
}

/// The wind in the earth frame: the mean vector plus Dryden gusts along
/// the mean wind's horizontal direction (earth x if none), the horizontal
/// lateral axis and the vertical.
#[derive(Debug, Clone, PartialEq)]
pub struct Wind {
    /// Mean wind (m/s, earth frame).
    pub mean: [f64; 3],
    /// Unit vectors of the gusts' longitudinal, lateral and vertical axes.
    pub axes: [[f64; 3]; 3],
    /// The turbulence; `None` when every intensity is 0.
    pub turbulence: Option<Dryden>,
}

impl Wind {
    /// The wind of `[disturbances]`.
    pub fn new(s: &Settings) -> Wind {
        let d = &s.disturbances;
        let horizontal = d.mean_wind[0].hypot(d.mean_wind[1]);
        let long = if horizontal > 0.0 {
            [
                d.mean_wind[0] / horizontal,
                d.mean_wind[1] / horizontal,
                0.0,
            ]
        } else {
            [1.0, 0.0, 0.0]
        };
        let axes = [long, [-long[1], long[0], 0.0], [0.0, 0.0, 1.0]];
        let speed = d.mean_wind.iter().map(|v| v * v).sum::<f64>().sqrt();
        let airspeed = if d.turbulence_airspeed > 0.0 {
            d.turbulence_airspeed
        } else {
            speed.max(1.0)
        };
        let turbulence = d.turbulence_intensity.iter().any(|&v| v > 0.0).then(|| {
            Dryden::new(
                d.turbulence_intensity,
                d.turbulence_length_scale,
                airspeed,
                Rng::new(d.seed, TURBULENCE_STREAM),
            )
        });
        Wind {
            mean: d.mean_wind,
            axes,
            turbulence,
        }
    }

    /// The wind (m/s, earth frame) over the next `h` seconds (held), then
    /// the turbulence advanced by `h`.
    pub fn next(&mut self, h: f64) -> [f64; 3] {
        let mut v = self.mean;
        if let Some(t) = &mut self.turbulence {
            let g = t.gust();
            for (axis, gi) in self.axes.iter().zip(g) {
                for k in 0..3 {
                    v[k] += gi * axis[k];
                }
            }
            t.step(h);
        }
        v
    }

    /// Number of random words drawn so far.
    pub fn draws(&self) -> u64 {
        self.turbulence.as_ref().map_or(0, Dryden::draws)
    }
}
