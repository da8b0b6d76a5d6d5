//! The effect library: each candidate explanation of a sim-to-real gap is a physical extension
//! of the tibia model with one or two parameters, a prior and bounds, declared once in
//! [`LIBRARY`]. Adding an effect is adding one entry (and, if it needs new physics, a knob in
//! [`Knobs`]).
//!
//! A parameter's `off` value is the base model's own value (0 for an absent extension, 1 for a
//! multiplier on physics the seed model already has, the subject's G/E for the shear modulus),
//! so "none" is every effect at `off`. Priors are physiological: they say how large a real
//! specimen's departure from the base model plausibly is.

use serde::Serialize;

/// Every continuous knob of the diagnosable tibia model, at the base model's values by default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Knobs {
    /// Factor on the shear compliance 1/kGA (seed model 1).
    pub shear_compliance: f64,
    /// Factor on the flexural rotary inertia (seed model 1).
    pub rotary_inertia: f64,
    /// Factor on the principal-axis twist (seed model 1).
    pub twist: f64,
    /// G/E of compact bone; `None`: the subject's value.
    pub compact_g_over_e: Option<f64>,
    /// Factor on the marrow mass (seed model 1).
    pub marrow_mass: f64,
    /// Mass added at the metaphyses [kg], shared by their cancellous volume.
    pub end_mass: f64,
    /// Soft tissue left on the bone, as a uniform translational mass per length [kg/m].
    pub flesh_mass: f64,
    /// Modal damping ratio of the base model (a base parameter when damping is observed).
    pub base_damping: f64,
    /// Viscous damping by soft tissue, as its modal damping ratio at 1 kHz (∝ 1/f).
    pub flesh_damping: f64,
    /// Loss factor η of bone with constant-Q dispersion `E(f) = E (f/1 kHz)^(2η/π)`.
    pub bone_loss_factor: f64,
    /// Translational support stiffness at the knee and ankle ends [N/m].
    pub knee_support: f64,
    pub ankle_support: f64,
    /// Interosseous ligament stiffness per length coupling a fibula beam [N/m²]; `None`: no fibula.
    pub ligament: Option<f64>,
    /// Accelerometer of mass [kg] on a contact spring of stiffness 10^x N/m at the subject's
    /// first accelerometer; `None`: no sensor mass.
    pub sensor: Option<(f64, f64)>,
}

impl Default for Knobs {
    fn default() -> Self {
        Knobs {
            shear_compliance: 1.0,
            rotary_inertia: 1.0,
            twist: 1.0,
            compact_g_over_e: None,
            marrow_mass: 1.0,
            end_mass: 0.0,
            flesh_mass: 0.0,
            base_damping: 0.0,
            flesh_damping: 0.0,
            bone_loss_factor: 0.0,
            knee_support: 0.0,
            ankle_support: 0.0,
            ligament: None,
            sensor: None,
        }
    }
}

/// Every continuous knob of the diagnosable leg (seed 001's viscoelastic leg, `--model leg`),
/// at the base model's values by default: scalar factors on the geometric arrays' coefficients,
/// so no knob needs a rebuild.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LegKnobs {
    /// Factor on the bone law's modulus (both bones) and on the bones' mass.
    pub bone_modulus: f64,
    pub bone_mass: f64,
    /// Factor on the flesh (soft tissue and ligament) mass.
    pub flesh_mass: f64,
    /// Relaxation time added to the flesh law [ms]: B3 → 1/(1/B3 + τ). The seed's runs 4-6
    /// flesh (B3 = 1e8/s) is relaxed across the band; τ = 1/6000 s is runs 7-8's lossy flesh.
    pub flesh_relaxation_ms: f64,
    /// Constant-Q loss factor η added to bone: E → E (ω/ω₀)^(2γ) e^(iπγ), γ = atan(η)/π, ω₀ at 1 kHz.
    pub bone_loss_factor: f64,
    /// log10 of factors on the knee (proximal) and ankle (distal) end springs of both bones.
    pub knee_support_log10: f64,
    pub ankle_support_log10: f64,
    /// log10 of a factor on the interosseous ligament's moduli (B1, B2, B4).
    pub ligament_log10: f64,
    /// Mass [kg] at the tibia's two end nodes, half each.
    pub end_mass: f64,
    /// Accelerometer of mass [kg] on a contact of 10^x N/m at the sensor; `None`: none.
    pub sensor: Option<(f64, f64)>,
    /// Fractional bone stiffness and mass changes per region ([`REGION_COUNT`] distal to proximal),
    /// the where-report's region map (0 in every candidate).
    pub region_stiffness: [f64; REGION_COUNT],
    pub region_mass: [f64; REGION_COUNT],
}

/// Regions of the where-report's map along the bone.
pub const REGION_COUNT: usize = 5;

impl Default for LegKnobs {
    fn default() -> Self {
        LegKnobs {
            bone_modulus: 1.0,
            bone_mass: 1.0,
            flesh_mass: 1.0,
            flesh_relaxation_ms: 0.0,
            bone_loss_factor: 0.0,
            knee_support_log10: 0.0,
            ankle_support_log10: 0.0,
            ligament_log10: 0.0,
            end_mass: 0.0,
            sensor: None,
            region_stiffness: [0.0; REGION_COUNT],
            region_mass: [0.0; REGION_COUNT],
        }
    }
}

/// An effect on the leg model: its parameters there (which may differ from the tibia's: the
/// leg already has flesh, supports and a fibula, so there the effect is a departure from the
/// seed's values) and how they set the knobs.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LegForm {
    pub parameters: &'static [EffectParameter],
    #[serde(skip)]
    pub apply: fn(&mut LegKnobs, &[f64]),
}

/// Whether an effect exists on the leg model.
#[derive(Clone, Copy, Debug, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OnTheLeg {
    Form(LegForm),
    /// Why it is not a candidate there.
    NotApplicable(&'static str),
}

/// One parameter of an effect.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct EffectParameter {
    pub name: &'static str,
    pub unit: &'static str,
    /// The base model's value: the effect absent.
    pub off: f64,
    pub prior_mean: f64,
    pub prior_sd: f64,
    pub lo: f64,
    pub hi: f64,
    /// Physiological magnitude for the withheld-effect benchmark: the truth departs from `off`
    /// by `[min, max]` (sign random when `signed`).
    pub truth: [f64; 2],
    pub signed: bool,
}

/// A candidate effect.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Effect {
    pub name: &'static str,
    pub description: &'static str,
    pub parameters: &'static [EffectParameter],
    #[serde(skip)]
    pub apply: fn(&mut Knobs, &[f64]),
    /// The same effect on the leg model (`diagnose --model leg`).
    pub leg: OnTheLeg,
}

#[allow(clippy::too_many_arguments, reason = "one row of the effect table per call, in the table's column order")]
const fn p(name: &'static str, unit: &'static str, off: f64, sd: f64, lo: f64, hi: f64, truth: [f64; 2], signed: bool) -> EffectParameter {
    EffectParameter { name, unit, off, prior_mean: off, prior_sd: sd, lo, hi, truth, signed }
}

const END_MASS: &[EffectParameter] = &[p("end_mass", "kg", 0.0, 0.025, 0.0, 0.2, [0.015, 0.04], false)];
const BONE_LOSS: &[EffectParameter] = &[p("bone_loss_factor", "-", 0.0, 0.04, 0.0, 0.3, [0.03, 0.06], false)];
const SENSOR: &[EffectParameter] = &[
    EffectParameter {
        name: "sensor_mass",
        unit: "kg",
        off: 0.0,
        prior_mean: 0.0,
        prior_sd: 0.005,
        // a sensor DOF needs inertia: 0.1 g stands for "no sensor mass"
        lo: 1e-4,
        hi: 0.05,
        truth: [0.002, 0.008],
        signed: false,
    },
    EffectParameter {
        name: "log10_contact_stiffness",
        unit: "log10(N/m)",
        off: 7.5,
        prior_mean: 7.5,
        prior_sd: 0.5,
        lo: 5.0,
        hi: 10.0,
        truth: [0.0, 0.5],
        signed: true,
    },
];

const BERNOULLI: &str = "the leg's bones are seed 001's Euler-Bernoulli bending beams (no shear, rotary inertia, twist or torsion)";

/// The library. Magnitudes: Cowper's shear coefficient and the beam's rotary inertia are
/// uncertain by tens of percent on a real section; end masses of 10–40 g are the condyles'
/// cancellous mass uncertainty; 0.1–0.2 kg/m of soft tissue is 10–20 % of the bone's mass per
/// length; viscous soft tissue adding 0.8–1.6 % damping at 1 kHz (2–4 % at the first bending
/// modes) is what residual periosteum and muscle add to an excised bone; η = 0.03–0.06 matches seed 000's damping ratios 1.7–2.5 %; 2–4·10⁵ N/m supports
/// move the first bending modes by a few percent; 2–8 g accelerometers are common lab sensors;
/// 2–5·10⁵ N/m² of ligament coupling shifts the first bending modes by 1–7 %.
pub const LIBRARY: &[Effect] = &[
    Effect {
        name: "shear_deformation",
        description: "shear flexibility in bending other than Cowper's Timoshenko value",
        parameters: &[p("shear_compliance_factor", "-", 1.0, 0.4, 0.0, 4.0, [0.35, 0.6], true)],
        apply: |k, t| k.shear_compliance = t[0],
        leg: OnTheLeg::NotApplicable(BERNOULLI),
    },
    Effect {
        name: "rotary_inertia",
        description: "rotary inertia of the sections in flexure other than rho*I",
        parameters: &[p("rotary_inertia_factor", "-", 1.0, 0.4, 0.0, 4.0, [0.35, 0.6], true)],
        apply: |k, t| k.rotary_inertia = t[0],
        leg: OnTheLeg::NotApplicable(BERNOULLI),
    },
    Effect {
        name: "marrow_mass",
        description: "marrow mass other than modelled (e.g. drained or fatty marrow)",
        parameters: &[p("marrow_mass_factor", "-", 1.0, 0.3, 0.0, 3.0, [0.3, 0.5], true)],
        apply: |k, t| k.marrow_mass = t[0],
        leg: OnTheLeg::NotApplicable("the leg's bone mass factor, a base parameter, already carries it"),
    },
    Effect {
        name: "cancellous_end_masses",
        description: "mass at the metaphyses (condyles, malleolus) other than modelled",
        // Added only: removing lumped mass from the end nodes could leave them massless
        // (and less cancellous mass overall is what the calibrated rho2 already absorbs).
        parameters: END_MASS,
        apply: |k, t| k.end_mass = t[0],
        leg: OnTheLeg::Form(LegForm { parameters: END_MASS, apply: |k, t| k.end_mass = t[0] }),
    },
    Effect {
        name: "flesh_added_mass",
        description: "soft tissue moving with the bone, uniform along it",
        parameters: &[p("flesh_mass_per_length", "kg/m", 0.0, 0.12, 0.0, 2.0, [0.1, 0.2], false)],
        apply: |k, t| k.flesh_mass = t[0],
        leg: OnTheLeg::Form(LegForm {
            parameters: &[p("flesh_mass_factor", "-", 1.0, 0.3, 0.3, 3.0, [0.25, 0.45], true)],
            apply: |k, t| k.flesh_mass = t[0],
        }),
    },
    Effect {
        name: "flesh_damping",
        description: "viscous damping by soft tissue (modal damping ratio falling as 1/f)",
        parameters: &[p("flesh_damping_ratio_at_1khz", "-", 0.0, 0.015, 0.0, 0.2, [0.008, 0.016], false)],
        apply: |k, t| k.flesh_damping = t[0],
        leg: OnTheLeg::Form(LegForm {
            parameters: &[p("flesh_relaxation_time", "ms", 0.0, 0.2, 0.0, 2.0, [0.1, 0.25], false)],
            apply: |k, t| k.flesh_relaxation_ms = t[0],
        }),
    },
    Effect {
        name: "bone_viscoelastic_damping",
        description: "bone loss factor with constant-Q stiffness dispersion",
        parameters: BONE_LOSS,
        apply: |k, t| k.bone_loss_factor = t[0],
        leg: OnTheLeg::Form(LegForm { parameters: BONE_LOSS, apply: |k, t| k.bone_loss_factor = t[0] }),
    },
    Effect {
        name: "knee_support_stiffness",
        description: "translational stiffness holding the knee end",
        parameters: &[p("knee_support_stiffness", "N/m", 0.0, 3e5, 0.0, 1e7, [2e5, 4e5], false)],
        apply: |k, t| k.knee_support = t[0],
        leg: OnTheLeg::Form(LegForm {
            parameters: &[p("log10_knee_support_factor", "-", 0.0, 0.5, -2.0, 2.0, [0.3, 0.6], true)],
            apply: |k, t| k.knee_support_log10 = t[0],
        }),
    },
    Effect {
        name: "ankle_support_stiffness",
        description: "translational stiffness holding the ankle end",
        parameters: &[p("ankle_support_stiffness", "N/m", 0.0, 3e5, 0.0, 1e7, [2e5, 4e5], false)],
        apply: |k, t| k.ankle_support = t[0],
        leg: OnTheLeg::Form(LegForm {
            parameters: &[p("log10_ankle_support_factor", "-", 0.0, 0.5, -2.0, 2.0, [0.3, 0.6], true)],
            apply: |k, t| k.ankle_support_log10 = t[0],
        }),
    },
    Effect {
        name: "interosseous_ligament",
        description: "fibula coupled to the shaft by the interosseous ligament",
        // Above ~7·10⁵ N/m² the default fibula's first bending modes veer into the tibia's
        // (seed 001 run 5's extra peak): frequency labels lose their meaning there, so the
        // frequency diagnosis bounds the coupling below it (FRF data are needed beyond).
        parameters: &[p("ligament_stiffness_per_length", "N/m^2", 0.0, 3e5, 0.0, 7e5, [2e5, 5e5], false)],
        apply: |k, t| k.ligament = Some(t[0]),
        leg: OnTheLeg::Form(LegForm {
            // run 5's tight ligament is 10^3 times the loose one
            parameters: &[p("log10_ligament_modulus_factor", "-", 0.0, 1.0, -1.0, 3.5, [1.0, 2.5], false)],
            apply: |k, t| k.ligament_log10 = t[0],
        }),
    },
    Effect {
        name: "sensor_mounting",
        description: "accelerometer mass on a compliant contact at the measuring point",
        parameters: SENSOR,
        apply: |k, t| k.sensor = Some((t[0], t[1])),
        leg: OnTheLeg::Form(LegForm { parameters: SENSOR, apply: |k, t| k.sensor = Some((t[0], t[1])) }),
    },
    Effect {
        name: "axis_twist",
        description: "twist of the principal planes along the bone other than measured",
        parameters: &[p("twist_factor", "-", 1.0, 0.6, 0.0, 5.0, [0.6, 1.0], true)],
        apply: |k, t| k.twist = t[0],
        leg: OnTheLeg::NotApplicable(BERNOULLI),
    },
    Effect {
        name: "anisotropic_shear_modulus",
        description: "compact bone shear modulus G/E other than the subject's",
        parameters: &[p("compact_g_over_e", "-", f64::NAN, 0.06, 0.05, 0.6, [0.07, 0.12], true)],
        apply: |k, t| k.compact_g_over_e = Some(t[0]),
        leg: OnTheLeg::NotApplicable(BERNOULLI),
    },
];

/// The library entry named `name`.
pub fn find(name: &str) -> Option<&'static Effect> {
    LIBRARY.iter().find(|e| e.name == name)
}
