//! Reading an FMU's resource file from a directory the FMU cannot trust: the master names it
//! (`fmuResourceLocation`) and an unpacked archive may hold anything under that name. Only a
//! regular file is read: a FIFO would block `fmi2Instantiate` until some process writes to it,
//! a device such as `/dev/zero` never ends. The file is opened without waiting (`O_NONBLOCK`:
//! opening a FIFO nobody writes returns at once) and its type checked on the open file, so
//! swapping the path between a check and the open changes nothing; then at most
//! [`RESOURCE_LIMIT`] bytes are read.

use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Largest resource file read, 256 MiB. The largest resource this tool writes is the leg's
/// (14.1 MB for the seed mesh's 140 reduced coordinates, most of it the 700-state modal
/// form), which grows with the square of its coordinates: the limit holds a leg of about 590,
/// far beyond what a master can step in real time, while a hostile file cannot make a
/// master's process read more than that.
pub const RESOURCE_LIMIT: u64 = 256 << 20;

/// Why a resource file was not read.
#[derive(Debug, thiserror::Error)]
pub enum ResourceError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path} is not a regular file but a {kind}")]
    NotRegular { path: String, kind: &'static str },
    #[error("{path} is larger than the {RESOURCE_LIMIT} bytes a resource may have")]
    TooLarge { path: String },
    #[error("{path} is not UTF-8 text (from byte {at})")]
    NotText { path: String, at: usize },
}

/// The text of `dir/name`, if it is a regular file of at most [`RESOURCE_LIMIT`] bytes.
pub fn read_resource(dir: &Path, name: &str) -> Result<String, ResourceError> {
    let file = dir.join(name);
    let path = file.display().to_string();
    let io = |source| ResourceError::Io { path: path.clone(), source };
    let f = open_without_waiting(&file).map_err(io)?;
    let meta = f.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(ResourceError::NotRegular { path, kind: kind(&meta.file_type()) });
    }
    if meta.len() > RESOURCE_LIMIT {
        return Err(ResourceError::TooLarge { path });
    }
    // the file may grow while it is read: the bound holds on what is read, not on the size
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(RESOURCE_LIMIT + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > RESOURCE_LIMIT {
        return Err(ResourceError::TooLarge { path });
    }
    String::from_utf8(bytes).map_err(|e| ResourceError::NotText { path, at: e.utf8_error().valid_up_to() })
}

#[cfg(unix)]
fn open_without_waiting(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    // O_NOCTTY: a terminal device named as the resource does not become the master's
    std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY).open(path)
}

#[cfg(not(unix))]
fn open_without_waiting(path: &Path) -> std::io::Result<File> {
    File::open(path)
}

fn kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "device";
        }
        if t.is_socket() {
            return "socket";
        }
    }
    if t.is_dir() {
        "directory"
    } else {
        "special file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.json"), "{}").unwrap();
        assert_eq!(read_resource(dir.path(), "a.json").unwrap(), "{}");
        std::fs::create_dir(dir.path().join("d")).unwrap();
        assert!(matches!(read_resource(dir.path(), "d"), Err(ResourceError::NotRegular { kind: "directory", .. })));
        std::fs::File::create(dir.path().join("big")).unwrap().set_len(RESOURCE_LIMIT + 1).unwrap();
        assert!(matches!(read_resource(dir.path(), "big"), Err(ResourceError::TooLarge { .. })));
        std::fs::write(dir.path().join("bin"), b"{\"a\": \xff}").unwrap();
        assert_eq!(
            read_resource(dir.path(), "bin").unwrap_err().to_string(),
            format!("{} is not UTF-8 text (from byte 6)", dir.path().join("bin").display())
        );
        assert!(matches!(read_resource(dir.path(), "missing"), Err(ResourceError::Io { .. })));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero")).unwrap();
            assert!(matches!(read_resource(dir.path(), "zero"), Err(ResourceError::NotRegular { kind: "device", .. })));
        }
    }
}
