//! Reading a log front to back, as the ROS 1 and MCAP readers do: fill a
//! buffer as far as the file goes, and take a claimed length without
//! trusting it (the buffer grows with what arrives).

use std::io::Read;

use crate::error::BagError;

/// Fill `buf` as far as `r` goes; returns how many bytes came (fewer than
/// `buf.len()` only at the end of the file). `file` names it in errors.
pub(crate) fn fill(r: &mut impl Read, buf: &mut [u8], file: &str) -> Result<usize, BagError> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(BagError::io(file, "read", e)),
        }
    }
    Ok(got)
}

/// Append up to `len` bytes of `r` to `out`; returns how many came. At
/// most 4 MiB is reserved ahead, so a damaged length does not allocate
/// what it claims.
pub(crate) fn take(
    r: &mut impl Read,
    len: u64,
    out: &mut Vec<u8>,
    file: &str,
) -> Result<usize, BagError> {
    out.reserve(len.min(4 << 20) as usize);
    r.take(len)
        .read_to_end(out)
        .map_err(|e| BagError::io(file, "read", e))
}
