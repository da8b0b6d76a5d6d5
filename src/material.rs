//! The three bone materials of seed 000 and their calibration priors.
//!
//! Compact and cancellous bone are elastic (shear modulus tied to Young's modulus by a fixed
//! ratio, G/E = 0.23 in the seed), marrow is perfectly flexible: it carries mass only.

use serde::{Deserialize, Serialize};

/// A physical parameter with its prior: `mean` is the nominal value the model uses,
/// `sd` the prior standard deviation when the parameter is calibrated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prior {
    pub mean: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
}

impl Prior {
    pub fn new(mean: f64, sd: f64) -> Self {
        Prior { mean, sd: Some(sd) }
    }
}

/// An elastic bone material (compact or cancellous).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticMaterial {
    /// Young's modulus along the bone axis [Pa].
    pub youngs_modulus: Prior,
    /// Shear modulus as a fraction of Young's modulus (transversely isotropic bone: not 1/(2(1+nu))).
    pub g_over_e: f64,
    /// Density [kg/m^3].
    pub density: Prior,
    /// Poisson ratio used for the Cowper shear coefficient only.
    #[serde(default = "default_poisson")]
    pub poisson: f64,
}

fn default_poisson() -> f64 {
    0.3
}

/// Marrow: mass without stiffness.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassMaterial {
    /// Density [kg/m^3].
    pub density: Prior,
}

/// The materials of one subject.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Materials {
    pub compact: ElasticMaterial,
    pub cancellous: ElasticMaterial,
    pub marrow: MassMaterial,
}

/// Index of a material in per-material arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MaterialId {
    Compact = 0,
    Cancellous = 1,
    Marrow = 2,
}

impl MaterialId {
    pub const ALL: [MaterialId; 3] = [MaterialId::Compact, MaterialId::Cancellous, MaterialId::Marrow];
    pub fn name(self) -> &'static str {
        match self {
            MaterialId::Compact => "compact",
            MaterialId::Cancellous => "cancellous",
            MaterialId::Marrow => "marrow",
        }
    }
}

/// The values that enter the stiffness and mass matrices: E of the two elastic materials and
/// the three densities (the five calibration parameters of seed 000, in its order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialValues {
    /// Young's moduli [Pa]: compact, cancellous.
    pub e: [f64; 2],
    /// Densities [kg/m^3]: compact, cancellous, marrow.
    pub rho: [f64; 3],
}

impl MaterialValues {
    /// As the parameter vector (E1, E2, rho1, rho2, rho3).
    pub fn to_vec(self) -> [f64; 5] {
        [self.e[0], self.e[1], self.rho[0], self.rho[1], self.rho[2]]
    }
    pub fn from_vec(b: [f64; 5]) -> Self {
        MaterialValues { e: [b[0], b[1]], rho: [b[2], b[3], b[4]] }
    }
}

impl Materials {
    /// The nominal values (prior means).
    pub fn values(&self) -> MaterialValues {
        MaterialValues {
            e: [self.compact.youngs_modulus.mean, self.cancellous.youngs_modulus.mean],
            rho: [self.compact.density.mean, self.cancellous.density.mean, self.marrow.density.mean],
        }
    }

    /// The priors of the five calibration parameters in seed order (E1, E2, rho1, rho2, rho3).
    pub fn priors(&self) -> [Prior; 5] {
        [self.compact.youngs_modulus, self.cancellous.youngs_modulus, self.compact.density, self.cancellous.density, self.marrow.density]
    }

    /// Seed 000 table 2 priors. The prior sd of rho2 and rho3 is illegible in the scan; we take
    /// 200 kg/m^3 for both: the seed's posterior sd (41 and 110) bounds them from below, cancellous
    /// apparent density spans roughly 300-1100 kg/m^3 across sites, and marrow of an embalmed
    /// specimen is a mix of fat (~900) and fixative-soaked tissue (>1000).
    pub fn thomsen1990() -> Self {
        Materials {
            compact: ElasticMaterial {
                youngs_modulus: Prior::new(20.0e9, 1.0e9),
                g_over_e: 0.23,
                density: Prior::new(2000.0, 100.0),
                poisson: 0.3,
            },
            cancellous: ElasticMaterial {
                youngs_modulus: Prior::new(0.27e9, 0.11e9),
                g_over_e: 0.23,
                density: Prior::new(850.0, 200.0),
                poisson: 0.3,
            },
            marrow: MassMaterial { density: Prior::new(1000.0, 200.0) },
        }
    }
}
