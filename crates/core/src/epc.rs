//! Tag identifiers (EPCs) as bytes, written as lower-case hex.

use std::fmt;
use std::str::FromStr;

/// An EPC: the tag id as raw bytes. Parsed from hex (either case, even
/// length), displayed as lower-case hex.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Epc(Box<[u8]>);

/// Why a string is not an EPC.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EpcError {
    /// The string is empty.
    #[error("empty EPC")]
    Empty,
    /// An odd number of hex digits.
    #[error(
        "EPC '{0}' has an odd number of hex digits ({1}); an EPC is whole bytes, e.g. 24 hex digits for 96 bits"
    )]
    OddLength(String, usize),
    /// A character that is not a hex digit.
    #[error("EPC '{0}' has a non-hex character '{1}' at position {2}")]
    NotHex(String, char, usize),
}

impl Epc {
    /// An EPC from raw bytes.
    pub fn from_bytes(bytes: &[u8]) -> Self {
        Epc(bytes.into())
    }

    /// The raw bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.0
    }

    /// Parse hex digits (either case, even length, no separators).
    pub fn parse_hex(s: &str) -> Result<Self, EpcError> {
        let b = s.as_bytes();
        if b.is_empty() {
            return Err(EpcError::Empty);
        }
        if !b.len().is_multiple_of(2) {
            return Err(EpcError::OddLength(s.to_string(), b.len()));
        }
        let mut out = Vec::with_capacity(b.len() / 2);
        for (i, pair) in b.chunks_exact(2).enumerate() {
            let hi = hex_val(pair[0]).ok_or_else(|| not_hex(s, 2 * i))?;
            let lo = hex_val(pair[1]).ok_or_else(|| not_hex(s, 2 * i + 1))?;
            out.push(hi << 4 | lo);
        }
        Ok(Epc(out.into_boxed_slice()))
    }
}

fn not_hex(s: &str, byte_pos: usize) -> EpcError {
    let c = s
        .get(byte_pos..)
        .and_then(|r| r.chars().next())
        .unwrap_or('?');
    EpcError::NotHex(s.to_string(), c, byte_pos + 1)
}

fn hex_val(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

impl FromStr for Epc {
    type Err = EpcError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Epc::parse_hex(s)
    }
}

impl fmt::Display for Epc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in self.0.iter() {
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for Epc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Epc({self})")
    }
}

impl serde::Serialize for Epc {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Epc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_case() {
        let e: Epc = "E2801160600002054E0B5F4A".parse().unwrap();
        assert_eq!(e.to_string(), "e2801160600002054e0b5f4a");
        assert_eq!(e.as_bytes().len(), 12);
        assert_eq!(e.to_string().parse::<Epc>().unwrap(), e);
    }

    #[test]
    fn errors() {
        assert_eq!("".parse::<Epc>(), Err(EpcError::Empty));
        assert!(matches!(
            "abc".parse::<Epc>(),
            Err(EpcError::OddLength(_, 3))
        ));
        assert!(matches!(
            "ab0g".parse::<Epc>(),
            Err(EpcError::NotHex(_, 'g', 4))
        ));
        assert!(matches!(
            "aéb".parse::<Epc>(),
            Err(EpcError::NotHex(_, 'é', 2))
        ));
    }
}
