//! The CDR of ROS 2 messages, little-endian with its encapsulation header (`00 01 00 00`):
//! each primitive aligned to its size from the end of that header, strings as a `u32`
//! length (the terminating NUL counted) and their bytes, sequences as a `u32` count.

use anyhow::{Result, bail};

/// Writes one message.
pub struct Writer {
    buf: Vec<u8>,
}

impl Default for Writer {
    fn default() -> Self {
        Self::new()
    }
}

impl Writer {
    /// A message with its encapsulation header (CDR, little-endian).
    pub fn new() -> Self {
        Self {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `uint32` (a sequence's count too).
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `uint8` or `bool`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// The message's bytes.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one message.
pub struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A message's bytes, its encapsulation header checked (CDR little-endian; a
    /// big-endian one, `00 00`, is refused: no ROS 2 host sends it).
    pub fn new(buf: &'a [u8]) -> Result<Self> {
        match buf.get(..2) {
            Some([0x00, 0x01]) => Ok(Self { buf, at: 4 }),
            Some(h) => bail!("encapsulation {h:02x?} is not little-endian CDR (00 01)"),
            None => bail!("{} bytes: no encapsulation header", buf.len()),
        }
    }

    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8]> {
        while !(self.at - 4).is_multiple_of(align) {
            self.at += 1;
        }
        let s = self.buf.get(self.at..self.at + n).ok_or_else(|| {
            anyhow::anyhow!("cut short at byte {} of {}", self.at, self.buf.len())
        })?;
        self.at += n;
        Ok(s)
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8, 8)?.try_into()?))
    }

    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4, 4)?.try_into()?))
    }

    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32> {
        Ok(i32::from_le_bytes(self.take(4, 4)?.try_into()?))
    }

    /// A `string` (at most `most` bytes).
    pub fn string(&mut self, most: usize) -> Result<String> {
        let n = self.u32()? as usize;
        if n == 0 || n > most + 1 {
            bail!("a string of {n} bytes (at most {most})");
        }
        let b = self.take(n, 1)?;
        Ok(std::str::from_utf8(&b[..n - 1])?.to_string())
    }

    /// Whether every byte was read (a few of alignment may stay).
    pub fn at_end(&self) -> bool {
        self.buf.len() - self.at < 8
    }
}
