//! What commands write: one JSON document on stdout, files replaced atomically, never over
//! a file the command reads.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// Prints the command's one JSON document.
pub fn print_json(v: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(v).expect("JSON values serialise"));
}

/// Writes a file atomically: a temporary file beside it, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut w = AtomicFile::create(path)?;
    w.write_all(bytes).with_context(|| format!("writing {}", w.tmp.display()))?;
    w.commit()
}

/// A file written in pieces (a long table streams to disk rather than memory) that appears
/// under its name only when complete: a temporary file beside it, renamed by [`commit`];
/// dropped uncommitted (an error part way), the temporary file is removed.
///
/// [`commit`]: AtomicFile::commit
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let tmp = dir.join(format!(".{}.tmp{}", path.file_name().and_then(|n| n.to_str()).unwrap_or("out"), std::process::id()));
        let file = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
        Ok(AtomicFile { path: path.to_path_buf(), tmp, file: Some(std::io::BufWriter::new(file)) })
    }

    /// Flushes and renames the file into place.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("committed once");
        file.into_inner().map_err(|e| e.into_error()).with_context(|| format!("writing {}", self.tmp.display()))?;
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("renaming {} to {}", self.tmp.display(), self.path.display()))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.as_mut().expect("not committed").write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().expect("not committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // committed: the temporary name is gone; otherwise the partial file must not stay
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// What makes two paths the same file.
#[derive(PartialEq, Eq)]
enum FileIdentity {
    /// An existing file: its device and inode, so a hard link or a symlink under another name
    /// is recognised (elsewhere: its canonical path).
    #[cfg(unix)]
    Inode(u64, u64),
    #[cfg(not(unix))]
    Canonical(PathBuf),
    /// A file still to be written: its canonical directory and its name.
    Planned(PathBuf),
}

fn identity(path: &Path) -> Option<FileIdentity> {
    match std::fs::metadata(path) {
        #[cfg(unix)]
        Ok(m) => {
            use std::os::unix::fs::MetadataExt;
            Some(FileIdentity::Inode(m.dev(), m.ino()))
        }
        #[cfg(not(unix))]
        Ok(_) => path.canonicalize().ok().map(FileIdentity::Canonical),
        Err(_) => {
            let name = path.file_name()?;
            let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let dir = dir.canonicalize().unwrap_or_else(|_| std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()));
            Some(FileIdentity::Planned(dir.join(name)))
        }
    }
}

/// Refuses a command line whose output files would replace one of its inputs or each other:
/// the same path, the same path through `..` or a symlink, or another hard link of the same
/// file. `outputs` and `inputs` are (option, path) pairs, `None` for an option not given;
/// inputs that do not exist cannot be overwritten and are skipped.
pub fn refuse_overwriting(outputs: &[(&str, Option<&Path>)], inputs: &[(&str, Option<&Path>)]) -> Result<()> {
    let inputs: Vec<(&str, &Path, FileIdentity)> =
        inputs.iter().filter_map(|&(o, p)| p.filter(|p| p.exists()).and_then(|p| identity(p).map(|id| (o, p, id)))).collect();
    let mut seen: Vec<(&str, &Path, FileIdentity)> = Vec::new();
    for &(option, path) in outputs {
        let Some((path, id)) = path.and_then(|p| identity(p).map(|id| (p, id))) else { continue };
        if let Some((input, ipath, _)) = inputs.iter().find(|(_, _, i)| *i == id) {
            anyhow::bail!(
                "{option} {} is the input {input} {}: refusing to overwrite it; write the output elsewhere",
                path.display(),
                ipath.display()
            );
        }
        if let Some((other, opath, _)) = seen.iter().find(|(_, _, i)| *i == id) {
            anyhow::bail!("{option} {} and {other} {} are the same file; give each output its own path", path.display(), opath.display());
        }
        seen.push((option, path, id));
    }
    Ok(())
}

/// Refuses a result with a value that is not a finite number (a result with one is wrong
/// everywhere after it, and JSON would print it as `null`): the error names the first one.
/// `values` are (name, value) pairs; `at` says where in the run they are (`"t = 0.5 s"`).
pub fn refuse_non_finite<'a>(at: &str, values: impl IntoIterator<Item = (&'a str, f64)>) -> Result<()> {
    match values.into_iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => anyhow::bail!(
            "the result is not finite: {name} = {v} at {at}; the inputs are beyond what the model can represent (loads, step or parameters far outside their physical range)"
        ),
        None => Ok(()),
    }
}
