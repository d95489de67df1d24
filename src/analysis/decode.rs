//! Fast decoding of `bedload.State` messages (MessagePack maps, `LOG-FORMAT.md`)
//! into reused buffers, and of the data messages of `json` channels
//! (serde_json), chosen by the channel's message encoding.
//!
//! The state is decoded on every step of a replay, so it gets a small
//! hand-written MessagePack reader that fills [`StateBuf`] without allocating
//! once the buffers have grown to the particle count. It accepts any valid
//! MessagePack encoding of the fields (any integer or float width, keys in
//! any order, unknown keys skipped) and agrees with
//! `rmp_serde::from_slice::<State>` (tested). Events, which are rare, are
//! decoded with `rmp_serde` into the message structs of `log::messages`.

use serde::de::DeserializeOwned;

use crate::log::encoding::Encoding;
use crate::log::messages::{BedCollision, ParticleCollision, Pickup, State};

/// A decoded `bedload.State`, reused from message to message: the log
/// format's own message type (one definition of its fields), whose vectors
/// the decoder refills without allocating.
pub type StateBuf = State;

/// A MessagePack decoding error, with the byte position inside the message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bad bedload.State message at byte {pos}: {what}")]
pub struct DecodeError {
    /// Byte position inside the message.
    pub pos: usize,
    /// What was expected.
    pub what: String,
}

struct Rd<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Rd<'a> {
    #[inline]
    fn err<T>(&self, what: impl Into<String>) -> Result<T, DecodeError> {
        Err(DecodeError {
            pos: self.p,
            what: what.into(),
        })
    }
    #[inline]
    fn byte(&mut self) -> Result<u8, DecodeError> {
        match self.b.get(self.p) {
            Some(&c) => {
                self.p += 1;
                Ok(c)
            }
            None => self.err("unexpected end of message"),
        }
    }
    #[inline]
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        if self.b.len() - self.p < N {
            return self.err("unexpected end of message");
        }
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.p..self.p + N]);
        self.p += N;
        Ok(a)
    }
    #[inline]
    fn skip_n(&mut self, n: usize) -> Result<(), DecodeError> {
        if self.b.len() - self.p < n {
            return self.err("unexpected end of message");
        }
        self.p += n;
        Ok(())
    }

    /// A number (any MessagePack int or float) as f64.
    #[inline]
    fn f64(&mut self) -> Result<f64, DecodeError> {
        let c = self.byte()?;
        Ok(match c {
            0xcb => f64::from_be_bytes(self.bytes::<8>()?),
            0xca => f32::from_be_bytes(self.bytes::<4>()?) as f64,
            0x00..=0x7f => c as f64,
            0xe0..=0xff => (c as i8) as f64,
            0xcc => self.byte()? as f64,
            0xcd => u16::from_be_bytes(self.bytes::<2>()?) as f64,
            0xce => u32::from_be_bytes(self.bytes::<4>()?) as f64,
            0xcf => u64::from_be_bytes(self.bytes::<8>()?) as f64,
            0xd0 => (self.byte()? as i8) as f64,
            0xd1 => i16::from_be_bytes(self.bytes::<2>()?) as f64,
            0xd2 => i32::from_be_bytes(self.bytes::<4>()?) as f64,
            0xd3 => i64::from_be_bytes(self.bytes::<8>()?) as f64,
            _ => {
                self.p -= 1;
                return self.err(format!("expected a number, found marker 0x{c:02X}"));
            }
        })
    }

    /// A non-negative integer.
    #[inline]
    fn uint(&mut self) -> Result<u64, DecodeError> {
        let c = self.byte()?;
        let v: i128 = match c {
            0x00..=0x7f => c as i128,
            0xe0..=0xff => (c as i8) as i128,
            0xcc => self.byte()? as i128,
            0xcd => u16::from_be_bytes(self.bytes::<2>()?) as i128,
            0xce => u32::from_be_bytes(self.bytes::<4>()?) as i128,
            0xcf => u64::from_be_bytes(self.bytes::<8>()?) as i128,
            0xd0 => (self.byte()? as i8) as i128,
            0xd1 => i16::from_be_bytes(self.bytes::<2>()?) as i128,
            0xd2 => i32::from_be_bytes(self.bytes::<4>()?) as i128,
            0xd3 => i64::from_be_bytes(self.bytes::<8>()?) as i128,
            _ => {
                self.p -= 1;
                return self.err(format!("expected an integer, found marker 0x{c:02X}"));
            }
        };
        if v < 0 {
            return self.err("expected a non-negative integer");
        }
        Ok(v as u64)
    }

    fn array_len(&mut self) -> Result<usize, DecodeError> {
        let c = self.byte()?;
        let n = match c {
            0x90..=0x9f => (c & 0x0f) as usize,
            0xdc => u16::from_be_bytes(self.bytes::<2>()?) as usize,
            0xdd => u32::from_be_bytes(self.bytes::<4>()?) as usize,
            _ => {
                self.p -= 1;
                return self.err(format!("expected an array, found marker 0x{c:02X}"));
            }
        };
        // Every element takes at least one byte: bound the length before allocating.
        if n > self.b.len() - self.p {
            return self.err(format!("array of {n} elements in a shorter message"));
        }
        Ok(n)
    }

    fn map_len(&mut self) -> Result<usize, DecodeError> {
        let c = self.byte()?;
        Ok(match c {
            0x80..=0x8f => (c & 0x0f) as usize,
            0xde => u16::from_be_bytes(self.bytes::<2>()?) as usize,
            0xdf => u32::from_be_bytes(self.bytes::<4>()?) as usize,
            _ => {
                self.p -= 1;
                return self.err(format!("expected a map, found marker 0x{c:02X}"));
            }
        })
    }

    fn str(&mut self) -> Result<&'a [u8], DecodeError> {
        let c = self.byte()?;
        let n = match c {
            0xa0..=0xbf => (c & 0x1f) as usize,
            0xd9 => self.byte()? as usize,
            0xda => u16::from_be_bytes(self.bytes::<2>()?) as usize,
            0xdb => u32::from_be_bytes(self.bytes::<4>()?) as usize,
            _ => {
                self.p -= 1;
                return self.err(format!("expected a string key, found marker 0x{c:02X}"));
            }
        };
        let s0 = self.p;
        self.skip_n(n)?;
        Ok(&self.b[s0..s0 + n])
    }

    /// Skips one value of any type (depth-limited).
    fn skip_value(&mut self, depth: u32) -> Result<(), DecodeError> {
        if depth > 64 {
            return self.err("nesting deeper than 64");
        }
        let c = self.byte()?;
        match c {
            0x00..=0x7f | 0xe0..=0xff | 0xc0 | 0xc2 | 0xc3 => Ok(()),
            0x80..=0x8f => self.skip_items(2 * (c & 0x0f) as usize, depth),
            0x90..=0x9f => self.skip_items((c & 0x0f) as usize, depth),
            0xa0..=0xbf => self.skip_n((c & 0x1f) as usize),
            0xcc | 0xd0 => self.skip_n(1),
            0xcd | 0xd1 => self.skip_n(2),
            0xce | 0xd2 | 0xca => self.skip_n(4),
            0xcf | 0xd3 | 0xcb => self.skip_n(8),
            0xd9 | 0xc4 => {
                let n = self.byte()? as usize;
                self.skip_n(n)
            }
            0xda | 0xc5 => {
                let n = u16::from_be_bytes(self.bytes::<2>()?) as usize;
                self.skip_n(n)
            }
            0xdb | 0xc6 => {
                let n = u32::from_be_bytes(self.bytes::<4>()?) as usize;
                self.skip_n(n)
            }
            0xdc => {
                let n = u16::from_be_bytes(self.bytes::<2>()?) as usize;
                self.skip_items(n, depth)
            }
            0xdd => {
                let n = u32::from_be_bytes(self.bytes::<4>()?) as usize;
                self.skip_items(n, depth)
            }
            0xde => {
                let n = u16::from_be_bytes(self.bytes::<2>()?) as usize;
                self.skip_items(2 * n, depth)
            }
            0xdf => {
                let n = u32::from_be_bytes(self.bytes::<4>()?) as usize;
                self.skip_items(2 * n, depth)
            }
            0xd4 => self.skip_n(2),
            0xd5 => self.skip_n(3),
            0xd6 => self.skip_n(5),
            0xd7 => self.skip_n(9),
            0xd8 => self.skip_n(17),
            0xc7 => {
                let n = self.byte()? as usize;
                self.skip_n(n + 1)
            }
            0xc8 => {
                let n = u16::from_be_bytes(self.bytes::<2>()?) as usize;
                self.skip_n(n + 1)
            }
            0xc9 => {
                let n = u32::from_be_bytes(self.bytes::<4>()?) as usize;
                self.skip_n(n + 1)
            }
            _ => {
                self.p -= 1;
                self.err(format!("invalid marker 0x{c:02X}"))
            }
        }
    }

    fn skip_items(&mut self, n: usize, depth: u32) -> Result<(), DecodeError> {
        for _ in 0..n {
            self.skip_value(depth + 1)?;
        }
        Ok(())
    }

    fn f64_array(&mut self, out: &mut Vec<f64>) -> Result<(), DecodeError> {
        let n = self.array_len()?;
        out.clear();
        // Fast path: all elements f64 (what rmp_serde writes).
        if self.b.len() - self.p >= 9 * n
            && self.b[self.p..self.p + 9 * n]
                .chunks_exact(9)
                .all(|c| c[0] == 0xcb)
        {
            out.extend(self.b[self.p..self.p + 9 * n].chunks_exact(9).map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(&c[1..]);
                f64::from_be_bytes(a)
            }));
            self.p += 9 * n;
            return Ok(());
        }
        for _ in 0..n {
            let x = self.f64()?;
            out.push(x);
        }
        Ok(())
    }

    fn u32_array(&mut self, out: &mut Vec<u32>) -> Result<(), DecodeError> {
        let n = self.array_len()?;
        out.clear();
        for _ in 0..n {
            let x = self.uint()?;
            if x > u32::MAX as u64 {
                return self.err("id does not fit in u32");
            }
            out.push(x as u32);
        }
        Ok(())
    }
}

/// Decodes a `bedload.State` message into `out`, reusing its buffers.
pub fn decode_state(data: &[u8], out: &mut StateBuf) -> Result<(), DecodeError> {
    let mut r = Rd { b: data, p: 0 };
    let n = r.map_len()?;
    let mut seen = 0u16;
    out.uf.clear();
    out.vf.clear();
    out.blocked = None;
    out.capped = None;
    out.class = None;
    out.overlaps = None;
    out.blocked_class = None;
    out.capped_class = None;
    for _ in 0..n {
        let k = r.str()?;
        seen |= state_field(&mut r, k, out)?;
    }
    if seen != STATE_REQUIRED {
        let missing: Vec<&str> = STATE_FIELDS
            .iter()
            .enumerate()
            .filter(|(i, _)| seen & (1 << i) == 0)
            .map(|(_, n)| *n)
            .collect();
        return r.err(format!("missing field(s) {}", missing.join(", ")));
    }
    check_lengths(out).or_else(|what| r.err(what))
}

/// The required fields of `bedload.State`, bit `i` for field `i`.
const STATE_FIELDS: [&str; 9] = ["t", "step", "id", "x", "xu", "y", "u", "v", "multi"];
const STATE_REQUIRED: u16 = (1 << STATE_FIELDS.len()) - 1;

/// Reads the value of field `k` into `out`; its bit in [`STATE_FIELDS`]
/// (0 for the optional `uf`, `vf`, `blocked`, `capped` and for unknown keys, which are skipped).
fn state_field(r: &mut Rd<'_>, k: &[u8], out: &mut StateBuf) -> Result<u16, DecodeError> {
    Ok(match k {
        b"t" => {
            out.t = r.f64()?;
            1
        }
        b"step" => {
            out.step = r.uint()?;
            1 << 1
        }
        b"id" => {
            r.u32_array(&mut out.id)?;
            1 << 2
        }
        b"x" => {
            r.f64_array(&mut out.x)?;
            1 << 3
        }
        b"xu" => {
            r.f64_array(&mut out.xu)?;
            1 << 4
        }
        b"y" => {
            r.f64_array(&mut out.y)?;
            1 << 5
        }
        b"u" => {
            r.f64_array(&mut out.u)?;
            1 << 6
        }
        b"v" => {
            r.f64_array(&mut out.v)?;
            1 << 7
        }
        b"multi" => {
            let m = r.uint()?;
            if m > u32::MAX as u64 {
                return r.err("multi does not fit in u32");
            }
            out.multi = m as u32;
            1 << 8
        }
        b"uf" => {
            r.f64_array(&mut out.uf)?;
            0
        }
        b"vf" => {
            r.f64_array(&mut out.vf)?;
            0
        }
        b"class" => {
            let n = r.array_len()?;
            let mut c = out.class.take().unwrap_or_default();
            c.clear();
            for _ in 0..n {
                let x = r.uint()?;
                let Ok(x) = u8::try_from(x) else {
                    return r.err("a class index does not fit in u8");
                };
                c.push(x);
            }
            out.class = Some(c);
            0
        }
        b"blocked_class" | b"capped_class" => {
            let slot = if k == b"blocked_class" {
                &mut out.blocked_class
            } else {
                &mut out.capped_class
            };
            let mut c = slot.take().unwrap_or_default();
            r.u32_array(&mut c)?;
            *slot = Some(c);
            0
        }
        b"blocked" | b"capped" | b"overlaps" => {
            let c = r.uint()?;
            let Ok(c) = u32::try_from(c) else {
                return r.err(format!(
                    "{} does not fit in u32",
                    String::from_utf8_lossy(k)
                ));
            };
            match k {
                b"blocked" => out.blocked = Some(c),
                b"capped" => out.capped = Some(c),
                _ => out.overlaps = Some(c),
            }
            0
        }
        _ => {
            r.skip_value(0)?;
            0
        }
    })
}

/// Every array of a state has one entry per particle (`uf`, `vf`: or none).
fn check_lengths(s: &State) -> Result<(), String> {
    let len = s.id.len();
    let required = [
        ("x", s.x.len()),
        ("xu", s.xu.len()),
        ("y", s.y.len()),
        ("u", s.u.len()),
        ("v", s.v.len()),
    ];
    let optional = [
        ("uf", s.uf.len()),
        ("vf", s.vf.len()),
        ("class", s.class.as_ref().map_or(0, Vec::len)),
    ];
    let bad = required
        .iter()
        .find(|(_, l)| *l != len)
        .or_else(|| optional.iter().find(|(_, l)| *l != 0 && *l != len));
    match bad {
        Some((name, l)) => Err(format!("`{name}` has {l} entries, `id` has {len}")),
        None => Ok(()),
    }
}

/// The kinds of scalar fields of an event message.
#[derive(Clone, Copy)]
enum Kind {
    /// A number, read as f64.
    F,
    /// A non-negative integer.
    U,
    /// A boolean.
    B,
    /// A number or nil (an `Option<f64>` that may be absent).
    OptF,
    /// A non-negative integer that may be absent (or nil).
    OptU,
    /// A boolean that may be absent (or nil).
    OptB,
}

/// Decodes a MessagePack map of scalar fields: `fields[i] = (name, kind)`;
/// values go to `f[i]` (numbers, nil as NaN with `present` unset), `u[i]`
/// (integers) or `b[i]`. Returns the bit set of fields present; unknown
/// keys are skipped (as `rmp_serde` does).
fn scalar_map<const N: usize>(
    r: &mut Rd<'_>,
    fields: &[(&[u8], Kind); N],
    f: &mut [f64; N],
    u: &mut [u64; N],
    b: &mut [bool; N],
) -> Result<u64, DecodeError> {
    let n = r.map_len()?;
    let mut seen = 0u64;
    for _ in 0..n {
        let k = r.str()?;
        let Some(i) = fields.iter().position(|(name, _)| *name == k) else {
            r.skip_value(0)?;
            continue;
        };
        match fields[i].1 {
            Kind::F => f[i] = r.f64()?,
            Kind::OptU | Kind::OptB if r.b.get(r.p) == Some(&0xc0) => {
                r.p += 1;
                continue;
            }
            Kind::U | Kind::OptU => u[i] = r.uint()?,
            Kind::B | Kind::OptB => {
                b[i] = match r.byte()? {
                    0xc2 => false,
                    0xc3 => true,
                    c => {
                        r.p -= 1;
                        return r.err(format!("expected a boolean, found marker 0x{c:02X}"));
                    }
                }
            }
            Kind::OptF => {
                if r.b.get(r.p) == Some(&0xc0) {
                    r.p += 1;
                    continue;
                }
                f[i] = r.f64()?;
            }
        }
        seen |= 1 << i;
    }
    let required = fields
        .iter()
        .enumerate()
        .filter(|(_, (_, k))| !matches!(k, Kind::OptF | Kind::OptU | Kind::OptB))
        .fold(0u64, |m, (i, _)| m | 1 << i);
    if seen & required != required {
        let missing: Vec<String> = fields
            .iter()
            .enumerate()
            .filter(|(i, _)| required & !seen & (1 << i) != 0)
            .map(|(_, (n, _))| String::from_utf8_lossy(n).into_owned())
            .collect();
        return r.err(format!("missing field(s) {}", missing.join(", ")));
    }
    Ok(seen)
}

fn id32(r: &Rd<'_>, x: u64, what: &str) -> Result<u32, DecodeError> {
    u32::try_from(x).or_else(|_| r.err(format!("{what} does not fit in u32")))
}

/// Decodes a `bedload.BedCollision` (agrees with `rmp_serde::from_slice`).
pub fn decode_bed(data: &[u8]) -> Result<BedCollision, DecodeError> {
    use Kind::*;
    const FIELDS: [(&[u8], Kind); 17] = [
        (b"t", F),
        (b"step", U),
        (b"id", U),
        (b"x", F),
        (b"xu", F),
        (b"y", F),
        (b"u_in", F),
        (b"v_in", F),
        (b"u_out", F),
        (b"v_out", F),
        (b"theta_in", F),
        (b"alpha", F),
        (b"xi", OptF),
        (b"stopped", B),
        (b"class", OptU),
        (b"sphere", OptU),
        (b"hidden", OptB),
    ];
    let mut r = Rd { b: data, p: 0 };
    let (mut f, mut u, mut b) = ([0.0; 17], [0u64; 17], [false; 17]);
    let seen = scalar_map(&mut r, &FIELDS, &mut f, &mut u, &mut b)?;
    Ok(BedCollision {
        t: f[0],
        step: u[1],
        id: id32(&r, u[2], "id")?,
        x: f[3],
        xu: f[4],
        y: f[5],
        u_in: f[6],
        v_in: f[7],
        u_out: f[8],
        v_out: f[9],
        theta_in: f[10],
        alpha: f[11],
        xi: (seen & (1 << 12) != 0).then_some(f[12]),
        stopped: b[13],
        class: opt_u8(&r, seen, 14, u[14], "class")?,
        sphere: match seen & (1 << 15) != 0 {
            true => Some(id32(&r, u[15], "sphere")?),
            false => None,
        },
        hidden: (seen & (1 << 16) != 0).then_some(b[16]),
    })
}

/// Decodes a `bedload.ParticleCollision` (agrees with `rmp_serde::from_slice`).
pub fn decode_collision(data: &[u8]) -> Result<ParticleCollision, DecodeError> {
    use Kind::*;
    const FIELDS: [(&[u8], Kind); 20] = [
        (b"t", F),
        (b"step", U),
        (b"i", U),
        (b"j", U),
        (b"r_c", F),
        (b"phi", F),
        (b"xi", F),
        (b"yi", F),
        (b"xj", F),
        (b"yj", F),
        (b"ui_in", F),
        (b"vi_in", F),
        (b"uj_in", F),
        (b"vj_in", F),
        (b"ui_out", F),
        (b"vi_out", F),
        (b"uj_out", F),
        (b"vj_out", F),
        (b"class_i", OptU),
        (b"class_j", OptU),
    ];
    let mut r = Rd { b: data, p: 0 };
    let (mut f, mut u, mut b) = ([0.0; 20], [0u64; 20], [false; 20]);
    let seen = scalar_map(&mut r, &FIELDS, &mut f, &mut u, &mut b)?;
    Ok(ParticleCollision {
        t: f[0],
        step: u[1],
        i: id32(&r, u[2], "i")?,
        j: id32(&r, u[3], "j")?,
        r_c: f[4],
        phi: f[5],
        xi: f[6],
        yi: f[7],
        xj: f[8],
        yj: f[9],
        ui_in: f[10],
        vi_in: f[11],
        uj_in: f[12],
        vj_in: f[13],
        ui_out: f[14],
        vi_out: f[15],
        uj_out: f[16],
        vj_out: f[17],
        class_i: opt_u8(&r, seen, 18, u[18], "class_i")?,
        class_j: opt_u8(&r, seen, 19, u[19], "class_j")?,
    })
}

/// An optional class index: field `i` if present, which must fit in u8.
fn opt_u8(r: &Rd<'_>, seen: u64, i: u32, x: u64, what: &str) -> Result<Option<u8>, DecodeError> {
    if seen & (1 << i) == 0 {
        return Ok(None);
    }
    u8::try_from(x)
        .map(Some)
        .or_else(|_| r.err(format!("{what} does not fit in u8")))
}

/// A serde_json error as a decoding error (its column as the position).
fn json_err(e: serde_json::Error) -> DecodeError {
    DecodeError {
        pos: e.column().saturating_sub(1),
        what: format!("JSON: {e}"),
    }
}

/// Decodes a `bedload.State` message of either encoding into `out` (JSON
/// through serde_json, whose `float_roundtrip` parsing gives back the f64
/// that was written; the same checks of the array lengths).
pub fn decode_state_as(enc: Encoding, data: &[u8], out: &mut StateBuf) -> Result<(), DecodeError> {
    match enc {
        Encoding::Msgpack => decode_state(data, out),
        Encoding::Json => {
            let s: State = serde_json::from_slice(data).map_err(json_err)?;
            check_lengths(&s).map_err(|what| DecodeError { pos: 0, what })?;
            *out = s;
            Ok(())
        }
    }
}

/// Decodes an event message of either encoding (MessagePack through `fast`,
/// the hand-written decoder; JSON through serde_json).
pub fn decode_event_as<T: DeserializeOwned>(
    enc: Encoding,
    data: &[u8],
    fast: fn(&[u8]) -> Result<T, DecodeError>,
) -> Result<T, DecodeError> {
    match enc {
        Encoding::Msgpack => fast(data),
        Encoding::Json => serde_json::from_slice(data).map_err(json_err),
    }
}

/// Decodes any MessagePack message with `rmp_serde`.
pub fn decode_msgpack<T: DeserializeOwned>(data: &[u8]) -> Result<T, DecodeError> {
    rmp_serde::from_slice(data).map_err(|e| DecodeError {
        pos: 0,
        what: e.to_string(),
    })
}

/// Decodes a `bedload.Pickup` MessagePack message (`rmp_serde`).
pub fn decode_pickup(data: &[u8]) -> Result<Pickup, DecodeError> {
    decode_msgpack(data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn state_strategy() -> impl Strategy<Value = State> {
        (
            0usize..20,
            any::<u64>(),
            -1e3f64..1e3,
            any::<u32>(),
            proptest::option::of((any::<u32>(), any::<u32>())),
            any::<Option<u8>>(),
        )
            .prop_flat_map(|(n, step, t, multi, exchange, graded)| {
                (
                    proptest::collection::vec(any::<u32>(), n),
                    proptest::collection::vec(-1e3f64..1e3, n * 5),
                )
                    .prop_map(move |(id, f)| State {
                        t,
                        step,
                        id,
                        x: f[0..n].to_vec(),
                        xu: f[n..2 * n].to_vec(),
                        y: f[2 * n..3 * n].to_vec(),
                        u: f[3 * n..4 * n].to_vec(),
                        v: f[4 * n..5 * n].to_vec(),
                        multi,
                        blocked: exchange.map(|e| e.0),
                        capped: exchange.map(|e| e.1),
                        class: graded.map(|g| (0..n).map(|k| g.wrapping_add(k as u8)).collect()),
                        overlaps: graded.map(u32::from),
                        ..State::default()
                    })
            })
    }

    proptest! {
        #[test]
        fn event_decoders_agree_with_rmp_serde(
            f in proptest::collection::vec(-1e3f64..1e3, 16),
            step in any::<u64>(),
            ids in (any::<u32>(), any::<u32>()),
            stopped in any::<bool>(),
            with_xi in any::<bool>(),
        ) {
            let b = BedCollision {
                t: f[0], step, id: ids.0, x: f[1], xu: f[2], y: f[3], u_in: f[4], v_in: f[5],
                u_out: f[6], v_out: f[7], theta_in: f[8], alpha: f[9],
                xi: with_xi.then_some(f[10]), stopped,
                class: with_xi.then_some(ids.1 as u8), sphere: with_xi.then_some(ids.0), hidden: with_xi.then_some(stopped),
            };
            let bytes = rmp_serde::to_vec_named(&b).unwrap();
            prop_assert_eq!(decode_bed(&bytes).unwrap(), rmp_serde::from_slice::<BedCollision>(&bytes).unwrap());
            let c = ParticleCollision {
                t: f[0], step, i: ids.0, j: ids.1, r_c: f[1], phi: f[2], xi: f[3], yi: f[4],
                xj: f[5], yj: f[6], ui_in: f[7], vi_in: f[8], uj_in: f[9], vj_in: f[10],
                ui_out: f[11], vi_out: f[12], uj_out: f[13], vj_out: f[14],
                class_i: with_xi.then_some(ids.0 as u8), class_j: with_xi.then_some(ids.1 as u8),
            };
            let bytes = rmp_serde::to_vec_named(&c).unwrap();
            prop_assert_eq!(decode_collision(&bytes).unwrap(), rmp_serde::from_slice::<ParticleCollision>(&bytes).unwrap());
            for cut in [0, 1, bytes.len() / 2, bytes.len() - 1] {
                prop_assert!(decode_collision(&bytes[..cut]).is_err());
            }
        }

        #[test]
        fn event_decoders_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode_bed(&bytes);
            let _ = decode_collision(&bytes);
        }

        #[test]
        fn agrees_with_rmp_serde(s in state_strategy()) {
            let bytes = rmp_serde::to_vec_named(&s).unwrap();
            let mut b = StateBuf::default();
            decode_state(&bytes, &mut b).unwrap();
            let back: State = rmp_serde::from_slice(&bytes).unwrap();
            prop_assert_eq!(b.t, back.t);
            prop_assert_eq!(b.step, back.step);
            prop_assert_eq!(&b.id, &back.id);
            prop_assert_eq!(&b.x, &back.x);
            prop_assert_eq!(&b.xu, &back.xu);
            prop_assert_eq!(&b.y, &back.y);
            prop_assert_eq!(&b.u, &back.u);
            prop_assert_eq!(&b.v, &back.v);
            prop_assert_eq!(b.multi, back.multi);
            prop_assert_eq!(b.blocked, back.blocked);
            prop_assert_eq!(b.capped, back.capped);
            prop_assert_eq!(b.blocked, s.blocked);
            prop_assert_eq!(b.capped, s.capped);
            prop_assert_eq!(&b.class, &back.class);
            prop_assert_eq!(b.overlaps, back.overlaps);
            prop_assert_eq!(&b.class, &s.class);
        }

        #[test]
        fn json_state_decodes_to_the_same_values(s in state_strategy()) {
            let mut json = Vec::new();
            s.write_json(&mut json).unwrap();
            let (mut a, mut b) = (StateBuf::default(), StateBuf::default());
            decode_state_as(Encoding::Json, &json, &mut a).unwrap();
            decode_state_as(Encoding::Msgpack, &rmp_serde::to_vec_named(&s).unwrap(), &mut b).unwrap();
            prop_assert_eq!(a, b);
            for cut in [0, 1, json.len() / 2, json.len() - 1] {
                prop_assert!(decode_state_as(Encoding::Json, &json[..cut], &mut StateBuf::default()).is_err());
            }
        }

        #[test]
        fn never_panics_on_garbage(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let mut b = StateBuf::default();
            let _ = decode_state(&bytes, &mut b);
        }

        #[test]
        fn truncated_messages_are_errors(s in state_strategy(), cut in 0usize..1000) {
            let bytes = rmp_serde::to_vec_named(&s).unwrap();
            let cut = cut % bytes.len();
            let mut b = StateBuf::default();
            prop_assert!(decode_state(&bytes[..cut], &mut b).is_err());
        }
    }

    #[test]
    fn skips_unknown_keys_and_reads_other_widths() {
        // {"extra": [1, {"a": nil}], "t": 1 (int), "step": 3, "id": [7],
        //  "x": [0.5 f32], "xu": [1], "y": [2], "u": [-1], "v": [0], "multi": 0}
        let mut m = vec![0x8a];
        m.extend([
            0xa5, b'e', b'x', b't', b'r', b'a', 0x92, 0x01, 0x81, 0xa1, b'a', 0xc0,
        ]);
        m.extend([0xa1, b't', 0x01]);
        m.extend([0xa4, b's', b't', b'e', b'p', 0x03]);
        m.extend([0xa2, b'i', b'd', 0x91, 0x07]);
        m.extend([0xa1, b'x', 0x91, 0xca]);
        m.extend(0.5f32.to_be_bytes());
        m.extend([0xa2, b'x', b'u', 0x91, 0x01]);
        m.extend([0xa1, b'y', 0x91, 0x02]);
        m.extend([0xa1, b'u', 0x91, 0xff]);
        m.extend([0xa1, b'v', 0x91, 0x00]);
        m.extend([0xa5, b'm', b'u', b'l', b't', b'i', 0x00]);
        let mut b = StateBuf::default();
        decode_state(&m, &mut b).unwrap();
        assert_eq!(b.t, 1.0);
        assert_eq!(b.step, 3);
        assert_eq!(b.id, vec![7]);
        assert_eq!(b.x, vec![0.5]);
        assert_eq!(b.u, vec![-1.0]);
    }

    #[test]
    fn missing_field_is_named() {
        let mut m = vec![0x81, 0xa1, b't', 0x01];
        m.truncate(4);
        let e = decode_state(&m, &mut StateBuf::default()).unwrap_err();
        assert!(e.what.contains("step"), "{e}");
    }
}
