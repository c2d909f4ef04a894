//! The two wire encodings of ROS messages, behind one cursor: ROS 1
//! serialization (little-endian, packed, strings and arrays prefixed by a
//! `u32` length; wiki.ros.org/roscpp/Overview/MessagesSerializationAndAdaptingTypes)
//! and OMG CDR as ROS 2 writes it (a 4-byte encapsulation header, `00 01`
//! little-endian or `00 00` big-endian, then every primitive aligned to its
//! size counted from the end of that header; strings are a `u32` length that
//! counts a terminating NUL; DDS-XTypes 1.3, section 7.4.3.5).

/// Which encoding a message is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 1 serialization.
    Ros1,
    /// CDR (ROS 2).
    Cdr,
}

/// A message cut short or malformed at a byte offset of the message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WireError {
    /// Byte offset in the message where reading failed.
    pub offset: usize,
    /// What was being read.
    pub what: String,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "byte {} of the message: {}", self.offset, self.what)
    }
}

/// A read position in one serialized message.
#[derive(Clone, Debug)]
pub struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    align: bool,
    big_endian: bool,
}

macro_rules! prim {
    ($name:ident, $t:ty, $n:expr) => {
        #[doc = concat!("Read a `", stringify!($t), "`.")]
        pub fn $name(&mut self) -> Result<$t, WireError> {
            self.align_to($n);
            let b = self.take($n, stringify!($t))?;
            let mut a = [0u8; $n];
            a.copy_from_slice(b);
            Ok(if self.big_endian {
                <$t>::from_be_bytes(a)
            } else {
                <$t>::from_le_bytes(a)
            })
        }
    };
}

impl<'a> Cursor<'a> {
    /// A cursor at the start of a message in `encoding` (for CDR, checks and
    /// skips the encapsulation header).
    pub fn new(buf: &'a [u8], encoding: Encoding) -> Result<Self, WireError> {
        match encoding {
            Encoding::Ros1 => Ok(Cursor {
                buf,
                pos: 0,
                origin: 0,
                align: false,
                big_endian: false,
            }),
            Encoding::Cdr => {
                if buf.len() < 4 {
                    return Err(WireError {
                        offset: buf.len(),
                        what: "the CDR encapsulation header (4 bytes) is cut short".into(),
                    });
                }
                let big_endian = match (buf[0], buf[1]) {
                    (0, 0) => true,
                    (0, 1) => false,
                    (a, b) => {
                        return Err(WireError {
                            offset: 0,
                            what: format!(
                                "CDR encapsulation {a:#04x} {b:#04x} is not plain CDR (00 00 or 00 01)"
                            ),
                        });
                    }
                };
                Ok(Cursor {
                    buf,
                    pos: 4,
                    origin: 4,
                    align: true,
                    big_endian,
                })
            }
        }
    }

    /// Byte offset in the message.
    pub fn offset(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn align_to(&mut self, n: usize) {
        if self.align {
            let r = (self.pos - self.origin) % n;
            if r != 0 {
                self.pos = (self.pos + n - r).min(self.buf.len().max(self.pos));
            }
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], WireError> {
        if self.remaining() < n {
            return Err(WireError {
                offset: self.pos,
                what: format!(
                    "{what} needs {n} byte(s) but the message ends {} byte(s) later",
                    self.remaining()
                ),
            });
        }
        let b = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    prim!(u8, u8, 1);
    prim!(i8, i8, 1);
    prim!(u16, u16, 2);
    prim!(i16, i16, 2);
    prim!(u32, u32, 4);
    prim!(i32, i32, 4);
    prim!(u64, u64, 8);
    prim!(i64, i64, 8);
    prim!(f32, f32, 4);
    prim!(f64, f64, 8);

    /// A sequence or string length.
    pub fn seq_len(&mut self) -> Result<usize, WireError> {
        let at = self.pos;
        let n = self.u32()? as usize;
        if n > self.remaining() {
            return Err(WireError {
                offset: at,
                what: format!(
                    "a length of {n} but only {} byte(s) follow",
                    self.remaining()
                ),
            });
        }
        Ok(n)
    }

    /// `n` raw bytes (a `uint8[]` body).
    pub fn bytes(&mut self, n: usize) -> Result<&'a [u8], WireError> {
        self.take(n, "a byte array")
    }

    /// A string (ROS 1: length + bytes; CDR: length with NUL + bytes + NUL).
    pub fn string(&mut self) -> Result<&'a str, WireError> {
        let n = self.seq_len()?;
        let at = self.pos;
        let mut b = self.take(n, "a string")?;
        if self.align && !b.is_empty() {
            b = &b[..b.len() - 1];
        }
        std::str::from_utf8(b).map_err(|_| WireError {
            offset: at,
            what: "a string that is not UTF-8".into(),
        })
    }

    /// Skip a string.
    pub fn skip_string(&mut self) -> Result<(), WireError> {
        let n = self.seq_len()?;
        self.take(n, "a string").map(|_| ())
    }

    /// `n` consecutive `f64`s.
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], WireError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// Whether this is CDR (ROS 2).
    pub fn is_cdr(&self) -> bool {
        self.align
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_from_the_end_of_the_header() {
        // header, u8 1, pad 3, u32 7, f64 2.5 at offset 8 (from 4)
        let mut b = vec![0, 1, 0, 0, 1, 0, 0, 0, 7, 0, 0, 0];
        b.extend_from_slice(&2.5f64.to_le_bytes());
        let mut c = Cursor::new(&b, Encoding::Cdr).expect("header");
        assert_eq!(c.u8().expect("u8"), 1);
        assert_eq!(c.u32().expect("u32"), 7);
        assert_eq!(c.f64().expect("f64"), 2.5);
        assert_eq!(c.remaining(), 0);
        assert!(c.u8().is_err());
    }

    #[test]
    fn strings_in_both_encodings() {
        let mut r1 = vec![3, 0, 0, 0];
        r1.extend_from_slice(b"map");
        assert_eq!(
            Cursor::new(&r1, Encoding::Ros1)
                .expect("ros1")
                .string()
                .expect("s"),
            "map"
        );
        let mut c = vec![0, 1, 0, 0, 4, 0, 0, 0];
        c.extend_from_slice(b"map\0");
        assert_eq!(
            Cursor::new(&c, Encoding::Cdr)
                .expect("cdr")
                .string()
                .expect("s"),
            "map"
        );
    }
}
