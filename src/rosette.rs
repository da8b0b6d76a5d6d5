//! What a strain rosette on the periosteal surface reads (seed 002 table 3): axial, hoop and
//! engineering shear strain in the gauge's frame, and from Mohr's circle the principal
//! strains and the maximum shear strain, with their time derivatives.
//!
//! The surface is free and the cortex carries uniaxial stress along the bone, so the hoop
//! strain is `−ν ε_axial` ([`Rosette::at_free_surface`]); every model that recovers a gauge
//! (beam, solid twin, the diagnosis' static solves) reads it through this one formula, and
//! every output list names the six quantities in [`QUANTITIES`] order.

use serde::{Deserialize, Serialize};

/// The six rosette quantities, in output order (the order of [`Rosette::values`]).
pub const QUANTITIES: [&str; 6] = ["axial", "hoop", "shear", "principal_max", "principal_min", "shear_max"];

/// Rosette quantities of seed 002 table 3 (strain, dimensionless).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rosette {
    pub axial: f64,
    pub hoop: f64,
    pub shear: f64,
    pub principal_max: f64,
    pub principal_min: f64,
    /// Maximum engineering shear strain, `ε1 − ε2`.
    pub shear_max: f64,
}

impl Rosette {
    /// Principal and maximum shear strains from the in-plane strains (standard Mohr formulas).
    ///
    /// # Example
    /// ```
    /// use tibiafmu::rosette::Rosette;
    /// // uniaxial compression with Poisson expansion: principal strains are the components
    /// let r = Rosette::from_components(-600e-6, 180e-6, 0.0);
    /// assert!((r.principal_min + 600e-6).abs() < 1e-15 && (r.principal_max - 180e-6).abs() < 1e-15);
    /// assert!((r.shear_max - 780e-6).abs() < 1e-15);
    /// ```
    pub fn from_components(axial: f64, hoop: f64, shear: f64) -> Rosette {
        let c = 0.5 * (axial + hoop);
        let r = ((0.5 * (axial - hoop)).powi(2) + (0.5 * shear).powi(2)).sqrt();
        Rosette { axial, hoop, shear, principal_max: c + r, principal_min: c - r, shear_max: 2.0 * r }
    }

    /// A gauge on the free periosteal surface: hoop strain `−ν ε_axial` (uniaxial stress).
    pub fn at_free_surface(axial: f64, shear: f64, poisson: f64) -> Rosette {
        Rosette::from_components(axial, -poisson * axial, shear)
    }

    /// The time derivative of every quantity when the components change at the rates given
    /// (Mohr: `c = (a+h)/2`, `r = √(((a−h)/2)² + (s/2)²)`, `ε1,2 = c ± r`, `γmax = 2r`).
    /// Where the circle is a point (`r = 0`) the radius grows at `|(ȧ−ḣ)/2, ṡ/2|`, the
    /// one-sided derivative.
    pub fn rate(&self, d_axial: f64, d_hoop: f64, d_shear: f64) -> Rosette {
        let (x, dx) = (0.5 * (self.axial - self.hoop), 0.5 * (d_axial - d_hoop));
        let s = self.shear;
        let r = (x * x + 0.25 * s * s).sqrt();
        let dr = if r > 0.0 { (x * dx + 0.25 * s * d_shear) / r } else { (dx * dx + 0.25 * d_shear * d_shear).sqrt() };
        let dc = 0.5 * (d_axial + d_hoop);
        Rosette { axial: d_axial, hoop: d_hoop, shear: d_shear, principal_max: dc + dr, principal_min: dc - dr, shear_max: 2.0 * dr }
    }

    /// The quantities in [`QUANTITIES`] order.
    pub fn values(&self) -> [f64; 6] {
        [self.axial, self.hoop, self.shear, self.principal_max, self.principal_min, self.shear_max]
    }
}

/// One row of seed 002 table 3: peak strains at the anteromedial tibial midshaft during
/// walking [µε] (`None` where the study did not report the figure).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PublishedPeaks {
    pub study: &'static str,
    /// Measured on a living subject (else a simulation).
    pub in_vivo: bool,
    pub principal_max: f64,
    pub principal_min: f64,
    pub shear_max: Option<f64>,
}

/// Seed 002 table 3 (transcribed in `../shared/data/flexible_multibody_gait.json`): four in
/// vivo studies, a generic flexible model and the seed's own MRI-based flexible tibia.
pub const SEED002_TABLE3: [PublishedPeaks; 6] = [
    PublishedPeaks { study: "Lanyon et al. (in vivo)", in_vivo: true, principal_max: 395.0, principal_min: -434.0, shear_max: Some(829.0) },
    PublishedPeaks { study: "Burr et al. (in vivo)", in_vivo: true, principal_max: 437.0, principal_min: -544.0, shear_max: Some(871.0) },
    PublishedPeaks {
        study: "Milgrom et al. [39] (in vivo)",
        in_vivo: true,
        principal_max: 840.0,
        principal_min: -454.0,
        shear_max: Some(1183.0),
    },
    PublishedPeaks { study: "Milgrom et al. [40] (in vivo)", in_vivo: true, principal_max: 394.0, principal_min: -672.0, shear_max: None },
    PublishedPeaks {
        study: "Al Nazer et al. (generic flexible model)",
        in_vivo: false,
        principal_max: 490.0,
        principal_min: -588.0,
        shear_max: Some(1078.0),
    },
    PublishedPeaks {
        study: "seed model (MRI flexible tibia)",
        in_vivo: false,
        principal_max: 305.0,
        principal_min: -645.0,
        shear_max: Some(948.0),
    },
];

/// The seed's own simulation (the last row of [`SEED002_TABLE3`]).
pub const SEED002_SIMULATION: PublishedPeaks = SEED002_TABLE3[5];

/// The span `[smallest, largest]` of one figure over the in vivo rows of [`SEED002_TABLE3`].
pub fn seed002_in_vivo_range(figure: impl Fn(&PublishedPeaks) -> Option<f64>) -> [f64; 2] {
    SEED002_TABLE3
        .iter()
        .filter(|r| r.in_vivo)
        .filter_map(figure)
        .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], v| [lo.min(v), hi.max(v)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_the_derivative_of_the_mohr_quantities_along_a_path() {
        // components linear in t: a central difference of the quantities differs from `rate`
        // by O(h²) relative (smooth away from r = 0), 1e-8 for h = 1e-4; the rates are of
        // order 1e-4, so 1e-11 absolute leaves a factor ~10 for the third derivative
        let at = |t: f64| Rosette::at_free_surface(-600e-6 + 300e-6 * t, 200e-6 - 500e-6 * t, 0.3);
        let (t, h) = (0.4, 1e-4);
        let r = at(t);
        let d = r.rate(300e-6, -0.3 * 300e-6, -500e-6);
        let fd: Vec<f64> = at(t + h).values().iter().zip(at(t - h).values()).map(|(a, b)| (a - b) / (2.0 * h)).collect();
        for (q, (a, b)) in QUANTITIES.iter().zip(d.values().iter().zip(&fd)) {
            assert!((a - b).abs() <= 1e-11, "{q}: rate {a:e}, central difference {b:e}");
        }
    }

    #[test]
    fn at_a_point_circle_the_radius_grows_at_the_speed_of_the_deviator() {
        let d = Rosette::default().rate(0.0, 0.0, 2e-4);
        assert_eq!(d.shear_max, 2e-4);
        assert_eq!(d.principal_max, 1e-4);
        assert_eq!(d.principal_min, -1e-4);
    }
}
