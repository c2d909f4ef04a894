//! EPC shards: a stable partition of a scan's tags, so that N machines (or
//! N tasks of a batch engine) each localize a share of the tags and their
//! outputs concatenate into the unsharded result.
//!
//! Shard `K` of `N` (written `K/N`, numbered 1..N like `--shard` in test
//! runners) holds the tags whose EPC hashes to `K - 1`:
//!
//! ```text
//! shard(epc) = fnv1a_64(lower-case hex of the EPC, as ASCII) mod N
//! ```
//!
//! FNV-1a 64 (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`)
//! over the EPC exactly as tags.csv's `epc` column writes it, so any tool
//! that holds that column (a SQL engine, a Parquet reader) computes the
//! same shard; it is pure integer arithmetic on bytes, so it is the same on
//! every platform and every version of tagtwin (a test pins its values).
//!
//! Per-tag work is independent once the scan-level quantities are fixed:
//! every shard reads the whole scan (the inventory rounds, and so the
//! non-reads, come from every tag's reads) and localizes only its tags.

use std::fmt;
use std::str::FromStr;

use tagtwin_core::Epc;

/// FNV-1a 64 offset basis.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a 64 prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// FNV-1a 64 of `bytes`.
pub fn fnv1a_64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(FNV_OFFSET, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(FNV_PRIME)
    })
}

/// FNV-1a 64 of the EPC's lower-case hex (what tags.csv writes), without
/// building the string.
pub fn epc_hash(epc: &Epc) -> u64 {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    epc.as_bytes().iter().fold(FNV_OFFSET, |h, &b| {
        let h = (h ^ u64::from(HEX[usize::from(b >> 4)])).wrapping_mul(FNV_PRIME);
        (h ^ u64::from(HEX[usize::from(b & 0xf)])).wrapping_mul(FNV_PRIME)
    })
}

/// One shard of a scan's tags: `K/N`, `1 <= K <= N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EpcShard {
    /// 1-based shard number `K`.
    k: u32,
    /// Number of shards `N`.
    n: u32,
}

/// Why a shard spec is not `K/N`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// Not two whole numbers around a slash.
    #[error(
        "'{0}' is not a shard spec: write K/N with whole numbers, e.g. 1/4 for the first of four shards"
    )]
    Syntax(String),
    /// `N` is zero.
    #[error("'{0}': the number of shards N must be at least 1 (e.g. 1/4)")]
    NoShards(String),
    /// `K` outside `1..=N`.
    #[error(
        "'{spec}': shards are numbered 1 to {n}, so K = {k} does not exist (e.g. 1/{n} .. {n}/{n})"
    )]
    OutOfRange {
        /// The spec as given.
        spec: String,
        /// The shard number given.
        k: u64,
        /// The number of shards.
        n: u64,
    },
}

impl EpcShard {
    /// Shard `k` of `n` (1-based).
    pub fn new(k: u32, n: u32) -> Result<Self, ShardError> {
        let spec = format!("{k}/{n}");
        if n == 0 {
            return Err(ShardError::NoShards(spec));
        }
        if k == 0 || k > n {
            return Err(ShardError::OutOfRange {
                spec,
                k: u64::from(k),
                n: u64::from(n),
            });
        }
        Ok(EpcShard { k, n })
    }

    /// The 1-based shard number `K`.
    pub fn number(&self) -> u32 {
        self.k
    }

    /// The number of shards `N`.
    pub fn count(&self) -> u32 {
        self.n
    }

    /// The 0-based shard an EPC falls in among `n` (`epc_hash mod n`).
    pub fn index_of(epc: &Epc, n: u32) -> u32 {
        (epc_hash(epc) % u64::from(n.max(1))) as u32
    }

    /// Whether `epc` belongs to this shard.
    pub fn contains(&self, epc: &Epc) -> bool {
        Self::index_of(epc, self.n) + 1 == self.k
    }
}

impl FromStr for EpcShard {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let spec = s.trim();
        let syntax = || ShardError::Syntax(s.to_string());
        let (k, n) = spec.split_once('/').ok_or_else(syntax)?;
        let num = |x: &str| -> Result<u64, ShardError> {
            let x = x.trim();
            if x.is_empty() || !x.bytes().all(|c| c.is_ascii_digit()) {
                return Err(syntax());
            }
            x.parse::<u64>().map_err(|_| syntax())
        };
        let (k, n) = (num(k)?, num(n)?);
        if n == 0 {
            return Err(ShardError::NoShards(spec.to_string()));
        }
        if k == 0 || k > n {
            return Err(ShardError::OutOfRange {
                spec: spec.to_string(),
                k,
                n,
            });
        }
        let n = u32::try_from(n).map_err(|_| syntax())?;
        let k = u32::try_from(k).map_err(|_| syntax())?;
        EpcShard::new(k, n)
    }
}

impl fmt::Display for EpcShard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_reference_values() {
        // The published FNV-1a 64 test vectors.
        assert_eq!(fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn epc_hash_is_the_hash_of_the_lower_case_hex_and_is_pinned() {
        let epc: Epc = "3034ABCD0000000000000001".parse().unwrap();
        assert_eq!(epc_hash(&epc), fnv1a_64(b"3034abcd0000000000000001"));
        // Pinned: a change here re-shards every user's data.
        assert_eq!(epc_hash(&epc), 0x9921_8466_04e6_037e);
        assert_eq!(
            EpcShard::index_of(&epc, 4),
            (0x9921_8466_04e6_037eu64 % 4) as u32
        );
    }

    #[test]
    fn every_epc_is_in_exactly_one_shard() {
        for i in 0..500u32 {
            let epc: Epc = format!("3034{i:020x}").parse().unwrap();
            for n in [1u32, 2, 3, 7] {
                let hits = (1..=n)
                    .filter(|&k| EpcShard::new(k, n).unwrap().contains(&epc))
                    .count();
                assert_eq!(hits, 1);
            }
        }
    }

    #[test]
    fn specs() {
        assert_eq!(
            "2/4".parse::<EpcShard>().unwrap(),
            EpcShard::new(2, 4).unwrap()
        );
        assert_eq!(" 1/1 ".parse::<EpcShard>().unwrap().to_string(), "1/1");
        for bad in [
            "3/2",
            "0/0",
            "a/b",
            "1/0",
            "0/4",
            "",
            "1",
            "1/",
            "/2",
            "-1/2",
            "1/2/3",
            "1.0/2",
            "99999999999/99999999999",
        ] {
            let e = bad.parse::<EpcShard>();
            assert!(e.is_err(), "{bad}");
        }
        assert!(matches!(
            "1/0".parse::<EpcShard>(),
            Err(ShardError::NoShards(_))
        ));
        assert!(matches!(
            "0/0".parse::<EpcShard>(),
            Err(ShardError::NoShards(_))
        ));
        assert!(matches!(
            "3/2".parse::<EpcShard>(),
            Err(ShardError::OutOfRange { k: 3, n: 2, .. })
        ));
        assert!(matches!(
            "a/b".parse::<EpcShard>(),
            Err(ShardError::Syntax(_))
        ));
        assert!(
            "3/2"
                .parse::<EpcShard>()
                .unwrap_err()
                .to_string()
                .contains("numbered 1 to 2")
        );
    }
}
