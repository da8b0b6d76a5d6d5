//! The Timoshenko beam as a slave (Thomsen 1990, seed 000; Craig–Bampton reduced, seed 002):
//! the beam's reduced-model file on the modal machinery of [`ModalSlave`]. What is the beam's
//! own is its identity: its name, its description and its state blobs (magic `TIBIAFMU`).

use crate::cosim::modal::common_notes;
use crate::cosim::{About, ModalBody, ModalSlave};
use crate::reduction::ReducedModel;

/// The beam as a [`ModalBody`].
pub struct BeamBody;

/// A running beam slave.
pub type TibiaSlave = ModalSlave<BeamBody>;

impl ModalBody for BeamBody {
    const IDENTIFIER: &'static str = "tibiafmu_beam";
    const BODY: &'static str = "beam";
    const SNAPSHOT: (&'static [u8; 8], &'static str) = (b"TIBIAFMU", "tibiafmu");

    fn is_of(rm: &ReducedModel) -> bool {
        rm.settings.solid.is_none()
    }

    fn about(rm: &ReducedModel) -> About {
        let s = &rm.settings;
        let [frame, numbers] = common_notes(rm);
        let beam = format!(
            "Timoshenko beam, {} element(s) per segment between stations, torsion constant by {}, shear coefficients by {}. A gauge reads the axial strain of the stretch and both curvatures at its surface point and the shear strain of torsion (the section's stress function) and transverse shear along the hoop direction.",
            s.elements_per_segment,
            setting_name(&s.torsion),
            setting_name(&s.shear),
        );
        About {
            identifier: Self::IDENTIFIER,
            name: format!("tibiafmu {}", rm.subject_id),
            description: format!(
                "Flexible tibia of subject {}: Craig-Bampton reduced Timoshenko beam ({} modal coordinates), driven by knee and ankle joint loads, reporting periosteal gauge strains, accelerations and port displacements",
                rm.subject_id,
                rm.n_modes()
            ),
            notes: vec![frame, numbers, beam],
        }
    }
}

/// A setting as the reduced-model file spells it (`prandtl_fe`).
pub(crate) fn setting_name<T: serde::Serialize>(t: &T) -> String {
    match serde_json::to_value(t) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(v) => v.to_string(),
        Err(_) => "?".into(),
    }
}
