//! The one state-blob format of every slave (what an FMU serialises as its FMU state):
//!
//! ```text
//! magic    8 bytes   names the model, so a blob cannot be restored into another kind
//! version  u32 LE    of this format
//! sizes    u32 LE    each, in the model's order (e.g. inputs, modes): the blob's shape
//! payload  f64 LE    the model's state values, their count fixed by the sizes
//! ```
//!
//! The reader refuses anything that is not exactly a blob this slave wrote: wrong magic,
//! version, sizes or length, or a non-finite number. What the values mean (and any further
//! check, such as a damping ratio's range) is the slave's. A blob holds the whole state a
//! restore needs, switches included: a switch (whether initialization has ended, a Boolean
//! parameter) is a value 0 or 1 ([`switch`]).

/// Version of this format (2: the payload ends with the slave's switches).
pub const VERSION: u32 = 2;

/// A switch read from a blob: exactly 0 or 1.
pub fn switch(x: f64, what: &str) -> Result<bool, SnapshotError> {
    match x {
        0.0 => Ok(false),
        1.0 => Ok(true),
        _ => Err(SnapshotError::Invalid(format!("{what} {x}, neither 0 nor 1"))),
    }
}

/// Why bytes are not a state this slave can restore.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    #[error("not a {0} state (bad magic header)")]
    Magic(&'static str),
    #[error("state version {0} is not {VERSION}")]
    Version(u32),
    #[error("state is for {found}, this model has {expected}")]
    Sizes { found: String, expected: String },
    #[error("state has {found} bytes, expected {expected}")]
    Length { found: usize, expected: usize },
    #[error("state holds non-finite numbers")]
    NotFinite,
    #[error("state holds {0}")]
    Invalid(String),
}

/// The shape of one slave's blobs.
#[derive(Clone, Copy, Debug)]
pub struct Layout<'a> {
    pub magic: &'static [u8; 8],
    /// What the magic stands for, in messages (`tibiafmu leg`).
    pub what: &'static str,
    /// The sizes in header order, with their names (`("inputs", 12)`).
    pub sizes: &'a [(&'static str, usize)],
    /// Number of f64 values in the payload.
    pub values: usize,
}

impl Layout<'_> {
    fn header(&self) -> usize {
        12 + 4 * self.sizes.len()
    }

    /// Length of a blob of this layout in bytes.
    pub fn bytes(&self) -> usize {
        self.header() + 8 * self.values
    }
}

/// Writes a blob: header, then `values` (exactly [`Layout::values`] of them).
pub fn write(layout: &Layout, values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    let mut b = Vec::with_capacity(layout.bytes());
    b.extend_from_slice(layout.magic);
    b.extend_from_slice(&VERSION.to_le_bytes());
    for &(_, n) in layout.sizes {
        b.extend_from_slice(&(n as u32).to_le_bytes());
    }
    for x in values {
        b.extend_from_slice(&x.to_le_bytes());
    }
    debug_assert_eq!(b.len(), layout.bytes(), "the payload has the layout's number of values");
    b
}

/// Reads a blob of `layout`, returning its values (all finite).
pub fn read(layout: &Layout, b: &[u8]) -> Result<Vec<f64>, SnapshotError> {
    let header = layout.header();
    if b.len() < header || &b[..8] != layout.magic {
        return Err(SnapshotError::Magic(layout.what));
    }
    let word = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    if word(8) != VERSION {
        return Err(SnapshotError::Version(word(8)));
    }
    let found: Vec<usize> = (0..layout.sizes.len()).map(|k| word(12 + 4 * k) as usize).collect();
    if layout.sizes.iter().zip(&found).any(|(&(_, n), &f)| n != f) {
        let expected = layout.sizes.iter().map(|(_, n)| n.to_string()).collect::<Vec<_>>().join(" and ");
        let found = layout.sizes.iter().zip(&found).map(|((name, _), f)| format!("{f} {name}")).collect::<Vec<_>>().join(" and ");
        return Err(SnapshotError::Sizes { found, expected });
    }
    if b.len() != layout.bytes() {
        return Err(SnapshotError::Length { found: b.len(), expected: layout.bytes() });
    }
    let values: Vec<f64> = b[header..].chunks_exact(8).map(|c| f64::from_le_bytes(std::array::from_fn(|i| c[i]))).collect();
    if values.iter().any(|v| !v.is_finite()) {
        return Err(SnapshotError::NotFinite);
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAYOUT: Layout = Layout { magic: b"TESTBLOB", what: "test", sizes: &[("inputs", 2), ("modes", 1)], values: 4 };

    #[test]
    fn a_blob_reads_back_bit_identically() {
        let v = [0.1, -2.5e-300, f64::MAX, -0.0];
        let b = write(&LAYOUT, v);
        assert_eq!(b.len(), 8 + 4 + 2 * 4 + 4 * 8);
        let back = read(&LAYOUT, &b).unwrap();
        assert!(back.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn every_corruption_is_refused_saying_what_is_wrong() {
        let good = write(&LAYOUT, [1.0, 2.0, 3.0, 4.0]);
        let refuse = |b: &[u8]| read(&LAYOUT, b).unwrap_err().to_string();
        assert_eq!(refuse(&good[..10]), "not a test state (bad magic header)");
        let mut b = good.clone();
        b[0] = b'X';
        assert_eq!(refuse(&b), "not a test state (bad magic header)");
        let mut b = good.clone();
        b[8] = 1;
        assert_eq!(refuse(&b), "state version 1 is not 2");
        let mut b = good.clone();
        b[16] = 3;
        assert_eq!(refuse(&b), "state is for 2 inputs and 3 modes, this model has 2 and 1");
        assert_eq!(refuse(&good[..good.len() - 1]), format!("state has {} bytes, expected {}", good.len() - 1, good.len()));
        let b = write(&LAYOUT, [1.0, f64::NAN, 3.0, 4.0]);
        assert_eq!(refuse(&b), "state holds non-finite numbers");
        assert_eq!(switch(1.0, "initialized"), Ok(true));
        assert_eq!(switch(0.5, "initialized").unwrap_err().to_string(), "state holds initialized 0.5, neither 0 nor 1");
    }
}
