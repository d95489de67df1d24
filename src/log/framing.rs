//! The MCAP records the recorder writes, framed by hand on the hot path.
//!
//! Every record is an opcode, a `u64` length and its fields, little-endian;
//! strings and byte arrays carry a `u32` length, maps and arrays a `u32`
//! byte length (MCAP specification, "Records"). The `mcap` crate's writer
//! streams each message into zstd in seven small writes; writing the paper
//! run's messages through it alone takes twice the simulation's time (see
//! docs/performance.md, *What the log costs*), so the recorder frames its own chunks and
//! compresses each one whole. The crate still writes `repair`'s output and
//! reads our logs in the tests.

pub mod parse;

/// Record opcodes (the reader and `repair` name them from here too).
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Bytes of a Message record before its data: opcode, length, channel id,
/// sequence, log time, publish time.
pub const MESSAGE_PREFIX: usize = 1 + 8 + 2 + 4 + 8 + 8;

/// One record being appended to a buffer; [`Rec::end`] fills in its length.
pub struct Rec<'a> {
    buf: &'a mut Vec<u8>,
    start: usize,
}

impl<'a> Rec<'a> {
    /// Start a record of opcode `op` at the end of `buf`.
    pub fn begin(buf: &'a mut Vec<u8>, op: u8) -> Self {
        let start = buf.len();
        buf.push(op);
        buf.extend_from_slice(&[0; 8]);
        Rec { buf, start }
    }

    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A string: `u32` length and UTF-8 bytes.
    pub fn str(&mut self, s: &str) -> &mut Self {
        self.bytes32(s.as_bytes())
    }

    /// A byte array with a `u32` length.
    pub fn bytes32(&mut self, b: &[u8]) -> &mut Self {
        self.u32(len32(b.len()));
        self.buf.extend_from_slice(b);
        self
    }

    /// A map or array with a `u32` byte length, its entries written by `f`.
    pub fn sized(&mut self, f: impl FnOnce(&mut Self)) -> &mut Self {
        let at = self.buf.len();
        self.u32(0);
        f(self);
        let n = len32(self.buf.len() - at - 4);
        self.buf[at..at + 4].copy_from_slice(&n.to_le_bytes());
        self
    }

    /// A `map<string, string>`.
    pub fn str_map<'k>(&mut self, m: impl IntoIterator<Item = (&'k str, &'k str)>) -> &mut Self {
        self.sized(|r| {
            for (k, v) in m {
                r.str(k).str(v);
            }
        })
    }

    /// Fill in the record's length.
    pub fn end(self) {
        let n = (self.buf.len() - self.start - 9) as u64;
        self.buf[self.start + 1..self.start + 9].copy_from_slice(&n.to_le_bytes());
    }
}

/// A length that MCAP stores as `u32`. Records here are bounded by the chunk
/// size, schemas and metadata, all far below 4 GiB.
fn len32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// Append a Message record's prefix with a zero length; the data follows,
/// then [`end_message`] sets the length. Returns the record's offset.
#[inline]
pub fn begin_message(buf: &mut Vec<u8>, channel: u16, sequence: u32, time: u64) -> usize {
    let start = buf.len();
    let mut p = [0u8; MESSAGE_PREFIX];
    p[0] = op::MESSAGE;
    p[9..11].copy_from_slice(&channel.to_le_bytes());
    p[11..15].copy_from_slice(&sequence.to_le_bytes());
    p[15..23].copy_from_slice(&time.to_le_bytes());
    p[23..31].copy_from_slice(&time.to_le_bytes());
    buf.extend_from_slice(&p);
    start
}

/// Set the length of the Message record that starts at `start`.
#[inline]
pub fn end_message(buf: &mut [u8], start: usize) {
    let n = (buf.len() - start - 9) as u64;
    buf[start + 1..start + 9].copy_from_slice(&n.to_le_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_record_is_laid_out_as_the_spec_says() {
        let mut b = vec![0xAA];
        let at = begin_message(&mut b, 0x0102, 7, 0x1122_3344_5566_7788);
        b.extend_from_slice(b"xyz");
        end_message(&mut b, at);
        assert_eq!(at, 1);
        let r = &b[1..];
        assert_eq!(r[0], op::MESSAGE);
        assert_eq!(u64::from_le_bytes(r[1..9].try_into().unwrap()), 22 + 3);
        assert_eq!(&r[9..11], &[0x02, 0x01]);
        assert_eq!(&r[11..15], &[7, 0, 0, 0]);
        assert_eq!(&r[15..23], &0x1122_3344_5566_7788u64.to_le_bytes());
        assert_eq!(&r[23..31], &0x1122_3344_5566_7788u64.to_le_bytes());
        assert_eq!(&r[31..], b"xyz");
        // the mcap crate parses it to the same message
        match mcap::parse_record(r[0], &r[9..]).unwrap() {
            mcap::records::Record::Message { header, data } => {
                assert_eq!((header.channel_id, header.sequence), (0x0102, 7));
                assert_eq!(header.log_time, 0x1122_3344_5566_7788);
                assert_eq!(header.publish_time, header.log_time);
                assert_eq!(&data[..], b"xyz");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn strings_maps_and_lengths() {
        let mut b = Vec::new();
        let mut r = Rec::begin(&mut b, op::METADATA);
        r.str("name").str_map([("a", "1"), ("bc", "")]);
        r.end();
        let want: Vec<u8> = [
            vec![op::METADATA],
            (4 + 4 + 4 + (4 + 1 + 4 + 1) + (4 + 2 + 4) as u64)
                .to_le_bytes()
                .to_vec(),
            4u32.to_le_bytes().to_vec(),
            b"name".to_vec(),
            20u32.to_le_bytes().to_vec(),
            1u32.to_le_bytes().to_vec(),
            b"a".to_vec(),
            1u32.to_le_bytes().to_vec(),
            b"1".to_vec(),
            2u32.to_le_bytes().to_vec(),
            b"bc".to_vec(),
            0u32.to_le_bytes().to_vec(),
        ]
        .concat();
        assert_eq!(b, want);
        match mcap::parse_record(b[0], &b[9..]).unwrap() {
            mcap::records::Record::Metadata(m) => {
                assert_eq!(m.name, "name");
                assert_eq!(m.metadata["a"], "1");
                assert_eq!(m.metadata["bc"], "");
            }
            other => panic!("{other:?}"),
        }
    }
}
