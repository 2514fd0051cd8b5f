//! Fixed-capacity inline strings, so that messages hold no heap data.
//!
//! Messages are `Copy` and live in the recorder's lock-free queue; their strings (session and
//! site names, event reasons) are therefore stored inline with a byte capacity. Decoding writes
//! into them without allocating.

use std::fmt;

/// A UTF-8 string of at most `N` bytes stored inline (`N` must fit in a `u16`).
#[derive(Clone, Copy)]
pub struct InlineStr<const N: usize> {
    len: u16,
    bytes: [u8; N],
}

impl<const N: usize> InlineStr<N> {
    /// Capacity in bytes.
    pub const CAPACITY: usize = N;

    /// The empty string.
    pub const fn empty() -> Self {
        Self {
            len: 0,
            bytes: [0; N],
        }
    }

    /// Copies `s`; `None` if it is longer than `N` bytes.
    pub fn new(s: &str) -> Option<Self> {
        if s.len() > N || s.len() > usize::from(u16::MAX) {
            return None;
        }
        let mut out = Self::empty();
        out.bytes[..s.len()].copy_from_slice(s.as_bytes());
        out.len = s.len() as u16;
        Some(out)
    }

    /// Copies `s`, cut at the last character boundary that fits in `N` bytes.
    pub fn truncated(s: &str) -> Self {
        let mut out = Self::empty();
        out.push_truncated(s);
        out
    }

    /// Appends as much of `s` as fits, cut at a character boundary; returns whether all of it fit.
    pub fn push_truncated(&mut self, s: &str) -> bool {
        let used = usize::from(self.len);
        let room = N.min(usize::from(u16::MAX)).saturating_sub(used);
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.bytes[used..used + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len = (used + take) as u16;
        take == s.len()
    }

    /// The string.
    pub fn as_str(&self) -> &str {
        // Every constructor copies whole characters of a `&str`, so the bytes are valid UTF-8.
        std::str::from_utf8(self.as_bytes()).unwrap_or_default()
    }

    /// The string's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// Length in bytes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// Whether the string is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl<const N: usize> Default for InlineStr<N> {
    fn default() -> Self {
        Self::empty()
    }
}

impl<const N: usize> PartialEq for InlineStr<N> {
    fn eq(&self, other: &Self) -> bool {
        self.as_bytes() == other.as_bytes()
    }
}

impl<const N: usize> Eq for InlineStr<N> {}

impl<const N: usize> std::hash::Hash for InlineStr<N> {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.as_bytes().hash(state);
    }
}

impl<const N: usize> fmt::Debug for InlineStr<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> fmt::Display for InlineStr<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `write!` into an inline string: text past the capacity is dropped (cut at a character
/// boundary) rather than reported, so formatting a reason in the control loop cannot fail.
impl<const N: usize> fmt::Write for InlineStr<N> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push_truncated(s);
        Ok(())
    }
}

impl<const N: usize> serde::Serialize for InlineStr<N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de, const N: usize> serde::Deserialize<'de> for InlineStr<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Self::new(&s).ok_or_else(|| {
            serde::de::Error::custom(format!("string of {} bytes, at most {N} allowed", s.len()))
        })
    }
}
