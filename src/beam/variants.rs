//! The model-reduction study of seed 000 section 5: how much each simplification (a)-(g)
//! moves the six lowest flexural frequencies of the full model.

use serde::Serialize;

use crate::beam::{free_free, ModalError};
use crate::beam::{BeamModel, ModelError, ModelOptions, Variant};
use crate::material::MaterialValues;
use crate::section::StationSection;

/// The six flexural modes the seed's Fig. 8 compares.
pub const FLEXURAL_LABELS: [&str; 6] = ["FML-1", "FAP-1", "FML-2", "FAP-2", "FML-3", "FAP-3"];

#[derive(Clone, Debug, Serialize)]
pub struct FrequencyChange {
    #[serde(rename = "type")]
    pub label: String,
    pub full_hz: f64,
    pub reduced_hz: f64,
    pub change_pct: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct VariantResult {
    pub variant: &'static str,
    pub description: &'static str,
    pub changes: Vec<FrequencyChange>,
    /// Smallest and largest |change| [%] over the six modes.
    pub abs_change_range_pct: [f64; 2],
}

#[derive(Debug, thiserror::Error)]
pub enum VariantError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Modal(#[from] ModalError),
    #[error("variant ({0}) has no mode {1}")]
    MissingMode(&'static str, String),
}

/// Runs every variant against the full model built from the same analysed sections.
pub fn run_variants(
    sections: &[StationSection],
    g_over_e: [f64; 2],
    base: ModelOptions,
    values: &MaterialValues,
) -> Result<Vec<VariantResult>, VariantError> {
    let full = BeamModel::from_sections(sections.to_vec(), g_over_e, base)?;
    let full_modes = free_free(&full, values)?;
    Variant::ALL
        .iter()
        .map(|&v| {
            let model = BeamModel::from_sections(sections.to_vec(), g_over_e, base.with_variant(Some(v)))?;
            let modes = free_free(&model, values)?;
            let changes = FLEXURAL_LABELS
                .iter()
                .map(|&l| {
                    let f0 = full_modes.by_label(l).ok_or(VariantError::MissingMode("full", l.into()))?.f_hz;
                    let f1 = modes.by_label(l).ok_or(VariantError::MissingMode(v.letter(), l.into()))?.f_hz;
                    Ok(FrequencyChange { label: l.into(), full_hz: f0, reduced_hz: f1, change_pct: 100.0 * (f1 - f0) / f0 })
                })
                .collect::<Result<Vec<_>, VariantError>>()?;
            let abs: Vec<f64> = changes.iter().map(|c| c.change_pct.abs()).collect();
            let range = [abs.iter().cloned().fold(f64::INFINITY, f64::min), abs.iter().cloned().fold(0.0, f64::max)];
            Ok(VariantResult { variant: v.letter(), description: v.description(), changes, abs_change_range_pct: range })
        })
        .collect()
}
