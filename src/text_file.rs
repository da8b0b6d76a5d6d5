//! Reading a text input file (subjects, load tables, measurements, meshes, reduced models):
//! UTF-8, and when it is not, the position of the first bad byte, so the user can find it.

use std::path::Path;

/// Reads a whole file as UTF-8 text. A file that is not UTF-8 gives an
/// [`std::io::ErrorKind::InvalidData`] error naming the first invalid byte's offset, line and
/// column (line and column from 1, the column counted in characters).
pub fn read_utf8(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    utf8(bytes).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

/// The bytes as text, or where they stop being UTF-8.
pub fn utf8(bytes: Vec<u8>) -> Result<String, String> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let before = &bytes[..at];
        let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
        // the prefix is valid UTF-8, so its characters can be counted
        let column = 1 + std::str::from_utf8(&before[line_start..]).map_or(0, |s| s.chars().count());
        format!("not valid UTF-8 text: byte 0x{:02X} at byte offset {at} (line {line}, column {column}); save the file as UTF-8", bytes[at])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_first_invalid_byte() {
        // "é" in Latin-1 (0xE9) on the third line, after a valid two-byte "ä" on the second
        let text = b"a,b\n\xC3\xA4,1\nxy\xE9z\n".to_vec();
        let e = utf8(text).unwrap_err();
        assert!(e.contains("byte 0xE9 at byte offset 11 (line 3, column 3)"), "{e}");
        assert_eq!(utf8(b"fine\n".to_vec()).unwrap(), "fine\n");
        // a truncated sequence at the very start
        assert!(utf8(vec![0xC3]).unwrap_err().contains("offset 0 (line 1, column 1)"));
    }
}
