//! Serde of a fixed byte array of any length (serde derives arrays up to 32 only): a tuple
//! of its bytes, the layout in memory and so in CDR, in every format.

use serde::de::{Error, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserializer, Serializer};

/// Writes the bytes as a tuple of `N`.
pub fn serialize<S: Serializer, const N: usize>(b: &[u8; N], s: S) -> Result<S::Ok, S::Error> {
    let mut t = s.serialize_tuple(N)?;
    for x in b {
        t.serialize_element(x)?;
    }
    t.end()
}

struct Bytes<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for Bytes<N> {
    type Value = [u8; N];

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{N} bytes")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[u8; N], A::Error> {
        let mut out = [0u8; N];
        for (k, x) in out.iter_mut().enumerate() {
            *x = seq
                .next_element()?
                .ok_or_else(|| A::Error::invalid_length(k, &self))?;
        }
        Ok(out)
    }
}

/// Reads a tuple of `N` bytes.
pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[u8; N], D::Error> {
    d.deserialize_tuple(N, Bytes::<N>)
}
