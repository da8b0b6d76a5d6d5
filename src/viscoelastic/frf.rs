//! Frequency responses of seed 001's shaker tests, shared by the pinned tibia (runs 1–3) and
//! the leg (runs 4–8): the accelerance over frequency and its peaks, the sweep, and the
//! strapped accelerometer whose mount the seed found to shape the measured response.

use nalgebra::Complex;
use serde::Serialize;

/// A response over frequency.
#[derive(Clone, Debug, Serialize)]
pub struct Frf {
    pub f_hz: Vec<f64>,
    /// Accelerance |A| [m/s² per N].
    pub accelerance: Vec<f64>,
    #[serde(skip)]
    pub complex: Vec<Complex<f64>>,
    pub peaks: Vec<Peak>,
}

impl Frf {
    /// The response of complex accelerances `c` at `f_hz`: magnitudes and their peaks.
    pub fn from_complex(f_hz: &[f64], c: Vec<Complex<f64>>) -> Frf {
        let a: Vec<f64> = c.iter().map(|z| z.norm()).collect();
        Frf { peaks: peaks(f_hz, &a), f_hz: f_hz.to_vec(), accelerance: a, complex: c }
    }

    /// This response as read through a strapped sensor.
    pub fn through_mount(&self, mount: &SensorMount) -> Frf {
        Frf::from_complex(&self.f_hz, mount.apply(&self.f_hz, &self.complex))
    }
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct Peak {
    pub f_hz: f64,
    pub amplitude: f64,
}

/// Local maxima of |A| (strictly above both neighbours).
pub fn peaks(f: &[f64], a: &[f64]) -> Vec<Peak> {
    (1..a.len().saturating_sub(1)).filter(|&i| a[i] > a[i - 1] && a[i] > a[i + 1]).map(|i| Peak { f_hz: f[i], amplitude: a[i] }).collect()
}

/// `n` frequencies evenly spaced over (0, f_max] (0 Hz itself carries no acceleration).
pub fn sweep(f_max: f64, n: usize) -> Vec<f64> {
    (1..=n).map(|i| f_max * i as f64 / n as f64).collect()
}

/// An accelerometer strapped to the drive point (seed 001: the measured response depends on
/// the strap pressure): a mass on a contact spring and dashpot along the measuring direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SensorMount {
    /// Sensor mass [kg].
    pub mass: f64,
    /// Contact stiffness [N/m] and damping [N s/m] between sensor and surface.
    pub stiffness: f64,
    pub damping: f64,
}

impl SensorMount {
    pub fn validate(&self) -> Result<(), String> {
        let v = [self.mass, self.stiffness, self.damping];
        if v.iter().any(|x| !x.is_finite()) || self.mass <= 0.0 || self.stiffness <= 0.0 || self.damping < 0.0 {
            return Err(format!("sensor mount needs mass > 0, stiffness > 0, damping >= 0, found {v:?}"));
        }
        Ok(())
    }

    /// What the strapped sensor reads, from the bare drive-point accelerance `a` (force and
    /// sensor at the same point): with `H = a/(−ω²)`, contact `k̃ = k + jωc` and transmissibility
    /// `T = k̃/(k̃ − ω²m)`, the sensor's reaction on the bone gives
    /// `a_meas = −ω² T H / (1 − H k̃ (T − 1))`.
    pub fn apply(&self, f_hz: &[f64], a: &[Complex<f64>]) -> Vec<Complex<f64>> {
        f_hz.iter()
            .zip(a)
            .map(|(&f, &a)| {
                let w = 2.0 * std::f64::consts::PI * f;
                let h = a / (-(w * w));
                let k = Complex::new(self.stiffness, w * self.damping);
                let t = k / (k - w * w * self.mass);
                -(w * w) * t * h / (Complex::new(1.0, 0.0) - h * k * (t - 1.0))
            })
            .collect()
    }
}
