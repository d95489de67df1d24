//! Message encodings of the data channels (`log.encoding`): `msgpack`
//! (MessagePack maps, `rmp_serde::to_vec_named`) or `json` (compact JSON
//! objects, `serde_json::to_vec`), with the same field names and the same
//! JSON Schemas. The channel's `message_encoding` says which; a reader picks
//! its decoder from it.
//!
//! Every message type implements [`Encode`]: by default through serde (so a
//! new field is one line in the struct, for both encodings); `State`, written
//! every step, has a hand-written encoder whose fields are listed once in
//! [`State::write_fields`](crate::log::messages::State) for both encodings.
//! JSON numbers are serde_json's (its zmij shortest form, which parses back to
//! the same f64); a non-finite value, which JSON cannot hold, is an error
//! naming the field, never a silent `null`.

use serde::{Deserialize, Serialize};

use super::topics::{JSON, MSGPACK};

/// The encoding of the data channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// MessagePack maps: compact and fast; read by the analyser, the Python
    /// `mcap` + `msgpack` packages and PlotJuggler, not by Foxglove or
    /// Lichtblick.
    #[default]
    Msgpack,
    /// JSON objects: decoded by Foxglove, Lichtblick and PlotJuggler.
    Json,
}

impl Encoding {
    /// The channel's `message_encoding`: `msgpack` or `json`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Msgpack => MSGPACK,
            Encoding::Json => JSON,
        }
    }

    /// The encoding of a channel's `message_encoding`, if it is one of ours.
    pub fn from_name(s: &str) -> Option<Encoding> {
        match s {
            MSGPACK => Some(Encoding::Msgpack),
            JSON => Some(Encoding::Json),
            _ => None,
        }
    }
}

/// Why a message could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// MessagePack (serde).
    #[error("encoding a message as MessagePack failed: {0}")]
    Msgpack(#[from] rmp_serde::encode::Error),
    /// JSON (serde), including a non-finite number in an event.
    #[error("encoding a message as JSON failed: {0}")]
    Json(#[from] serde_json::Error),
    /// A non-finite number in a `State` field (JSON has no NaN or infinity).
    #[error("field `{0}` holds a non-finite number, which JSON cannot represent")]
    NonFinite(&'static str),
}

/// A log message, written in either encoding.
pub trait Encode: Serialize {
    /// Append the message to `out` in `enc`.
    fn encode(&self, enc: Encoding, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        encode_serde(self, enc, out)
    }
}

/// Any serde message in `enc`: `rmp_serde::encode::write_named` or
/// `serde_json::to_writer` (non-finite numbers refused).
pub fn encode_serde<T: Serialize + ?Sized>(
    msg: &T,
    enc: Encoding,
    out: &mut Vec<u8>,
) -> Result<(), EncodeError> {
    match enc {
        Encoding::Msgpack => rmp_serde::encode::write_named(out, msg)?,
        Encoding::Json => {
            let mut ser = serde_json::Serializer::with_formatter(out, NoNull);
            msg.serialize(&mut ser)?;
        }
    }
    Ok(())
}

/// serde_json's compact formatter, except that `null` is an error: our
/// messages hold no `null` (an absent `xi` is skipped), so a `null` can only
/// be serde_json's stand-in for a NaN or an infinity.
struct NoNull;

impl serde_json::ser::Formatter for NoNull {
    fn write_null<W: std::io::Write + ?Sized>(&mut self, _: &mut W) -> std::io::Result<()> {
        Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "a non-finite number, which JSON cannot represent",
        ))
    }
}

/// Where a hand-written encoder puts a map of fields: the same calls make
/// MessagePack ([`MsgpackMap`]) or JSON ([`JsonMap`]).
pub trait MapSink {
    /// Start a map of `fields` entries.
    fn begin(&mut self, fields: u8);
    /// A float field.
    fn f64(&mut self, key: &'static str, v: f64);
    /// An unsigned integer field.
    fn uint(&mut self, key: &'static str, v: u64);
    /// An array of unsigned integers.
    fn u32s(&mut self, key: &'static str, v: &[u32]);
    /// An array of floats.
    fn f64s(&mut self, key: &'static str, v: &[f64]);
    /// An array of small unsigned integers (class indices).
    fn u8s(&mut self, key: &'static str, v: &[u8]);
    /// End the map.
    fn end(&mut self) -> Result<(), EncodeError>;
}

/// MessagePack, byte for byte what `rmp_serde::encode::write_named` writes
/// (MessagePack specification: "map", "str", "int", "float", "array";
/// integers in their shortest form).
pub struct MsgpackMap<'a>(pub &'a mut Vec<u8>);

impl MsgpackMap<'_> {
    #[inline(always)]
    fn key(&mut self, key: &'static str) {
        // our keys are fixstr (under 32 bytes)
        self.0.push(0xa0 | key.len() as u8);
        self.0.extend_from_slice(key.as_bytes());
    }

    #[inline(always)]
    fn uint_value(&mut self, v: u64) {
        let out = &mut *self.0;
        if v < 128 {
            out.push(v as u8);
        } else if v < 1 << 8 {
            out.extend_from_slice(&[0xcc, v as u8]);
        } else if v < 1 << 16 {
            out.push(0xcd);
            out.extend_from_slice(&(v as u16).to_be_bytes());
        } else if v < 1 << 32 {
            out.push(0xce);
            out.extend_from_slice(&(v as u32).to_be_bytes());
        } else {
            out.push(0xcf);
            out.extend_from_slice(&v.to_be_bytes());
        }
    }

    #[inline(always)]
    fn array_len(&mut self, n: usize) {
        let out = &mut *self.0;
        if n < 16 {
            out.push(0x90 | n as u8);
        } else if n < 1 << 16 {
            out.push(0xdc);
            out.extend_from_slice(&(n as u16).to_be_bytes());
        } else {
            out.push(0xdd);
            out.extend_from_slice(&(n as u32).to_be_bytes());
        }
    }

    #[inline(always)]
    fn f64_value(&mut self, x: f64) {
        let mut b = [0xcb; 9];
        b[1..].copy_from_slice(&x.to_be_bytes());
        self.0.extend_from_slice(&b);
    }
}

impl MapSink for MsgpackMap<'_> {
    #[inline(always)]
    fn begin(&mut self, fields: u8) {
        if fields < 16 {
            // fixmap: most messages have under 16 fields
            self.0.push(0x80 | fields);
        } else {
            // map 16 (a graded, turbulent exchange State has 17)
            self.0.extend_from_slice(&[0xde, 0, fields]);
        }
    }
    #[inline(always)]
    fn f64(&mut self, key: &'static str, v: f64) {
        self.key(key);
        self.f64_value(v);
    }
    #[inline(always)]
    fn uint(&mut self, key: &'static str, v: u64) {
        self.key(key);
        self.uint_value(v);
    }
    #[inline(always)]
    fn u32s(&mut self, key: &'static str, v: &[u32]) {
        self.key(key);
        self.array_len(v.len());
        for &i in v {
            self.uint_value(u64::from(i));
        }
    }
    #[inline(always)]
    fn f64s(&mut self, key: &'static str, v: &[f64]) {
        self.key(key);
        self.array_len(v.len());
        for &x in v {
            self.f64_value(x);
        }
    }
    #[inline(always)]
    fn u8s(&mut self, key: &'static str, v: &[u8]) {
        self.key(key);
        self.array_len(v.len());
        for &i in v {
            self.uint_value(u64::from(i));
        }
    }
    #[inline(always)]
    fn end(&mut self) -> Result<(), EncodeError> {
        Ok(())
    }
}

/// Compact JSON, byte for byte what `serde_json::to_vec` writes (keys in
/// field order, floats in their shortest form (zmij, as serde_json), integers in decimal).
pub struct JsonMap<'a> {
    out: &'a mut Vec<u8>,
    first: bool,
    /// The first field that held a non-finite number.
    bad: Option<&'static str>,
    zmij: zmij::Buffer,
    itoa: itoa::Buffer,
}

impl<'a> JsonMap<'a> {
    /// A JSON map appended to `out`.
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        JsonMap {
            out,
            first: true,
            bad: None,
            zmij: zmij::Buffer::new(),
            itoa: itoa::Buffer::new(),
        }
    }

    #[inline(always)]
    fn key(&mut self, key: &'static str) {
        if !self.first {
            self.out.push(b',');
        }
        self.first = false;
        self.out.push(b'"');
        self.out.extend_from_slice(key.as_bytes());
        self.out.extend_from_slice(b"\":");
    }

    #[inline(always)]
    fn f64_value(&mut self, key: &'static str, x: f64) {
        if x.is_finite() {
            self.out
                .extend_from_slice(self.zmij.format_finite(x).as_bytes());
        } else {
            self.bad.get_or_insert(key);
            self.out.push(b'0');
        }
    }
}

impl MapSink for JsonMap<'_> {
    #[inline(always)]
    fn begin(&mut self, _fields: u8) {
        self.out.push(b'{');
    }
    #[inline(always)]
    fn f64(&mut self, key: &'static str, v: f64) {
        self.key(key);
        self.f64_value(key, v);
    }
    #[inline(always)]
    fn uint(&mut self, key: &'static str, v: u64) {
        self.key(key);
        self.out.extend_from_slice(self.itoa.format(v).as_bytes());
    }
    #[inline(always)]
    fn u32s(&mut self, key: &'static str, v: &[u32]) {
        self.key(key);
        self.out.push(b'[');
        for (k, &i) in v.iter().enumerate() {
            if k > 0 {
                self.out.push(b',');
            }
            self.out.extend_from_slice(self.itoa.format(i).as_bytes());
        }
        self.out.push(b']');
    }
    #[inline(always)]
    fn f64s(&mut self, key: &'static str, v: &[f64]) {
        self.key(key);
        self.out.push(b'[');
        for (k, &x) in v.iter().enumerate() {
            if k > 0 {
                self.out.push(b',');
            }
            self.f64_value(key, x);
        }
        self.out.push(b']');
    }
    #[inline(always)]
    fn u8s(&mut self, key: &'static str, v: &[u8]) {
        self.key(key);
        self.out.push(b'[');
        for (k, &i) in v.iter().enumerate() {
            if k > 0 {
                self.out.push(b',');
            }
            self.out.extend_from_slice(self.itoa.format(i).as_bytes());
        }
        self.out.push(b']');
    }
    fn end(&mut self) -> Result<(), EncodeError> {
        self.out.push(b'}');
        match self.bad {
            Some(key) => Err(EncodeError::NonFinite(key)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::messages::BedCollision;

    #[test]
    fn names_round_trip() {
        for e in [Encoding::Msgpack, Encoding::Json] {
            assert_eq!(Encoding::from_name(e.name()), Some(e));
        }
        assert_eq!(Encoding::from_name("cbor"), None);
    }

    #[test]
    fn a_non_finite_event_field_is_an_error_not_null() {
        let b = BedCollision {
            t: 1.0,
            step: 500,
            id: 3,
            x: 0.1,
            xu: 0.1,
            y: 0.004,
            u_in: f64::NAN,
            v_in: -0.2,
            u_out: 0.5,
            v_out: 0.1,
            theta_in: 0.3,
            alpha: 0.1,
            xi: None,
            stopped: false,
            class: Some(1),
            sphere: Some(12),
            hidden: Some(true),
        };
        let mut out = Vec::new();
        let e = encode_serde(&b, Encoding::Json, &mut out).unwrap_err();
        assert!(e.to_string().contains("non-finite"), "{e}");
        let b = BedCollision { u_in: 0.25, ..b };
        let mut out = Vec::new();
        encode_serde(&b, Encoding::Json, &mut out).unwrap();
        assert_eq!(out, serde_json::to_vec(&b).unwrap());
        let back: BedCollision = serde_json::from_slice(&out).unwrap();
        assert_eq!(back, b);
    }
}
