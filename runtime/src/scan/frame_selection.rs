//! Choosing a subset of a scan's frames, for self-supervised input/target pairs.

use std::fmt;
use std::str::FromStr;

use crate::SplitMix64;

/// Which frames of a scan to fuse. Positions index the scan's *valid* frames in order.
///
/// Text form (the `--frames` flag): `all`, `every:K` or `every:K+OFFSET`, `random:FRACTION` or
/// `random:FRACTION@SEED` (exactly `round(FRACTION·n)` frames, seeded), `block:START..END`
/// (positions, end exclusive), `block:FRACTION` or `block:FRACTION@SEED` (one contiguous run of
/// `round(FRACTION·n)` frames at a seeded start).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameSelection {
    /// Every frame.
    All,
    /// Every `k`-th frame starting at `offset`.
    Every {
        /// Step, ≥ 1.
        k: usize,
        /// First position, `< k`.
        offset: usize,
    },
    /// A seeded random subset of the given fraction.
    Random {
        /// Fraction of frames kept, in (0, 1].
        fraction: f64,
        /// Seed of the choice.
        seed: u64,
    },
    /// A contiguous run of positions `start..end`.
    Range {
        /// First position.
        start: usize,
        /// One past the last position.
        end: usize,
    },
    /// A contiguous run of the given fraction at a seeded random start.
    Block {
        /// Fraction of frames kept, in (0, 1].
        fraction: f64,
        /// Seed of the start.
        seed: u64,
    },
}

/// The default seed of the random selections.
pub const DEFAULT_SELECTION_SEED: u64 = 0;

/// Why a frame selection string is malformed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "invalid frame selection {spec:?}: {reason} (expected all, every:K[+OFFSET], random:F[@SEED], block:START..END or block:F[@SEED])"
)]
pub struct FrameSelectionError {
    spec: String,
    reason: String,
}

impl FrameSelection {
    /// The chosen positions among `n` frames, ascending.
    pub fn select(&self, n: usize) -> Vec<usize> {
        let count = |fraction: f64| ((fraction * n as f64).round() as usize).clamp(usize::from(n > 0), n);
        match *self {
            FrameSelection::All => (0..n).collect(),
            FrameSelection::Every { k, offset } => (offset..n).step_by(k.max(1)).collect(),
            FrameSelection::Random { fraction, seed } => {
                let mut all: Vec<usize> = (0..n).collect();
                SplitMix64::new(seed).shuffle(&mut all);
                let mut chosen = all[..count(fraction)].to_vec();
                chosen.sort_unstable();
                chosen
            }
            FrameSelection::Range { start, end } => (start.min(n)..end.min(n)).collect(),
            FrameSelection::Block { fraction, seed } => {
                let len = count(fraction);
                let start = SplitMix64::new(seed).below(n - len + 1);
                (start..start + len).collect()
            }
        }
    }
}

impl FromStr for FrameSelection {
    type Err = FrameSelectionError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let err = |reason: &str| FrameSelectionError { spec: spec.to_string(), reason: reason.to_string() };
        let fraction_seed = |s: &str| -> Result<(f64, u64), FrameSelectionError> {
            let (f, seed) = match s.split_once('@') {
                Some((f, seed)) => (f, seed.parse::<u64>().map_err(|_| err("seed must be a non-negative integer"))?),
                None => (s, DEFAULT_SELECTION_SEED),
            };
            let fraction = f.parse::<f64>().map_err(|_| err("fraction must be a number"))?;
            if !(fraction > 0.0 && fraction <= 1.0) {
                return Err(err("fraction must be in (0, 1]"));
            }
            Ok((fraction, seed))
        };
        let (kind, arg) = spec.split_once(':').unwrap_or((spec, ""));
        match kind {
            "all" if arg.is_empty() => Ok(FrameSelection::All),
            "every" => {
                let (k, offset) = arg.split_once('+').unwrap_or((arg, "0"));
                let k = k.parse::<usize>().map_err(|_| err("K must be a positive integer"))?;
                let offset = offset.parse::<usize>().map_err(|_| err("OFFSET must be a non-negative integer"))?;
                if k == 0 || offset >= k {
                    return Err(err("need K ≥ 1 and OFFSET < K"));
                }
                Ok(FrameSelection::Every { k, offset })
            }
            "random" => fraction_seed(arg).map(|(fraction, seed)| FrameSelection::Random { fraction, seed }),
            "block" => match arg.split_once("..") {
                Some((a, b)) => {
                    let start = a.parse::<usize>().map_err(|_| err("START must be an integer"))?;
                    let end = b.parse::<usize>().map_err(|_| err("END must be an integer"))?;
                    if end <= start {
                        return Err(err("END must be greater than START"));
                    }
                    Ok(FrameSelection::Range { start, end })
                }
                None => fraction_seed(arg).map(|(fraction, seed)| FrameSelection::Block { fraction, seed }),
            },
            _ => Err(err("unknown kind")),
        }
    }
}

impl fmt::Display for FrameSelection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FrameSelection::All => write!(f, "all"),
            FrameSelection::Every { k, offset: 0 } => write!(f, "every:{k}"),
            FrameSelection::Every { k, offset } => write!(f, "every:{k}+{offset}"),
            FrameSelection::Random { fraction, seed } => write!(f, "random:{fraction}@{seed}"),
            FrameSelection::Range { start, end } => write!(f, "block:{start}..{end}"),
            FrameSelection::Block { fraction, seed } => write!(f, "block:{fraction}@{seed}"),
        }
    }
}
