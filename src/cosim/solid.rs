//! The solid (tetrahedral) twin as a slave. It writes the same reduced-model file as the beam
//! ([`crate::reduction`]), so it runs the same modal machinery ([`ModalSlave`]); what it has
//! of its own is its identity: its name, its description (mesh, spiders) and its state
//! blobs, which a beam slave refuses.

use crate::cosim::modal::common_notes;
use crate::cosim::tibia::setting_name;
use crate::cosim::{About, ModalBody, ModalSlave};
use crate::reduction::ReducedModel;

/// The solid twin as a [`ModalBody`].
pub struct SolidBody;

/// A running slave of the solid twin.
pub type SolidSlave = ModalSlave<SolidBody>;

impl ModalBody for SolidBody {
    const IDENTIFIER: &'static str = "tibiafmu_solid";
    const BODY: &'static str = "solid twin";
    const SNAPSHOT: (&'static [u8; 8], &'static str) = (b"TIBIASLD", "tibiafmu solid");

    fn is_of(rm: &ReducedModel) -> bool {
        rm.settings.solid.is_some()
    }

    fn about(rm: &ReducedModel) -> About {
        let [frame, numbers] = common_notes(rm);
        let (mesh, coupling) = match &rm.settings.solid {
            Some(s) => {
                let mesh = match &s.mesh_file {
                    Some(f) => format!("the mesh file {} ({} m per file unit, SHA-256 {})", f.path, f.scale, f.sha256),
                    None => {
                        let m = &s.mesh;
                        format!(
                            "a mesh lofted from the subject's contours ({} nodes around each ring, {} element layer(s) through the cortex, {} from the centre to the endosteal contour, {} slab(s) between stations)",
                            m.sectors, m.cortex_layers, m.interior_layers, m.axial_divisions
                        )
                    }
                };
                (mesh, setting_name(&s.coupling))
            }
            None => ("an unknown mesh".into(), "unknown".into()),
        };
        let solid = format!(
            "Solid twin: linear tetrahedra on {mesh}; the knee and ankle ports hold the end faces through {coupling} spiders. A gauge reads the constant strain of the tets at its periosteal point (averaged over the slabs just below and above its station); an accelerometer moves with the tet that holds it (shape functions)."
        );
        About {
            identifier: Self::IDENTIFIER,
            name: format!("tibiafmu solid {}", rm.subject_id),
            description: format!(
                "Flexible tibia of subject {}: Craig-Bampton reduced solid (tetrahedral) twin ({} modal coordinates), driven by knee and ankle joint loads through {coupling} spiders on the end faces, reporting periosteal gauge strains, accelerations and port displacements",
                rm.subject_id,
                rm.n_modes()
            ),
            notes: vec![frame, numbers, solid],
        }
    }
}
