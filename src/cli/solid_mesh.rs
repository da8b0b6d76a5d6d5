//! `tibiafmu solid-mesh`: the subject's lofted tetrahedral twin as Gmsh MSH 2.2.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_overwriting, write_atomic};
use super::{load_subject, ModelArgs};

#[derive(Args)]
pub struct SolidMesh {
    #[command(flatten)]
    model: ModelArgs,
    /// Mesh density: 0 coarse, 1 medium, 2 fine.
    #[arg(long, default_value_t = 1)]
    mesh_level: usize,
    /// The .msh file to write.
    #[arg(short = 'o', long)]
    output: PathBuf,
}

impl SolidMesh {
    pub fn run(self) -> Result<()> {
        let SolidMesh { model: args, mesh_level, output } = self;
        refuse_overwriting(&[("-o", Some(output.as_path()))], &[("--subject", args.subject_file())])?;
        if mesh_level > 2 {
            anyhow::bail!("--mesh-level must be 0, 1 or 2, found {mesh_level}");
        }
        let subject = load_subject(&args.subject)?;
        let options = tibiafmu::solid::LoftOptions::level(mesh_level);
        let lofted = tibiafmu::solid::loft(&subject, &options).context("lofting the solid mesh")?;
        write_atomic(&output, tibiafmu::solid::write_gmsh22(&lofted.mesh).as_bytes())?;
        let m = &lofted.mesh;
        let summary = json!({
            "mesh": output.display().to_string(), "nodes": m.nodes.len(), "dof": 3 * m.nodes.len(), "tets": m.tets.len(),
            "element_sets": m.element_sets, "node_sets": m.node_sets.iter().map(|(n, v)| json!({"name": n, "nodes": v.len()})).collect::<Vec<_>>(),
            "volume_m3": m.volume(), "marrow_volume_m3": lofted.marrow.iter().map(|s| s.volume).sum::<f64>(), "options": options,
        });
        if args.json {
            print_json(&summary);
        } else {
            println!("wrote {} ({} nodes, {} tets)", output.display(), m.nodes.len(), m.tets.len());
        }
        Ok(())
    }
}
