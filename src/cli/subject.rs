//! `tibiafmu subject`: the embedded default subject, or a subject file checked.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use tibiafmu::subject::Subject;

#[derive(Args)]
pub struct SubjectCommand {
    /// Print the embedded default subject as JSON (a starting point for your own).
    #[arg(long)]
    default: bool,
    /// Validate this subject file and summarise it.
    #[arg(long, conflicts_with = "default")]
    check: Option<PathBuf>,
}

impl SubjectCommand {
    pub fn run(self) -> Result<()> {
        let SubjectCommand { default, check } = self;
        if default {
            println!("{}", tibiafmu::subject::default_subject().to_json());
        } else if let Some(path) = check {
            let s = Subject::from_file(&path).with_context(|| format!("subject file {}", path.display()))?;
            eprintln!(
                "{}: valid, {} stations over {:.1} mm, {} gauges, {} accelerometers",
                s.id,
                s.stations.len(),
                s.length() * 1e3,
                s.gauges.len(),
                s.accelerometers.len()
            );
        } else {
            anyhow::bail!("give --default or --check FILE");
        }
        Ok(())
    }
}
