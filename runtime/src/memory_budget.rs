//! A memory budget: sizes that come from input are checked against it before memory is taken,
//! so an oversize job ends in an error that says what was too big, not in an abort.

use std::fmt;

/// Bytes a job may take for the buffers whose size comes from its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryBudget {
    bytes: u64,
}

/// A job that does not fit its [`MemoryBudget`].
#[derive(Debug, thiserror::Error)]
#[error("{what} needs {}, more than the memory budget of {} (--max-memory); {hint}", human(*.needed), human(*.budget))]
pub struct BudgetError {
    /// What would have been allocated.
    pub what: String,
    /// Bytes it needs.
    pub needed: u64,
    /// The budget, bytes.
    pub budget: u64,
    /// What the user can do.
    pub hint: String,
}

/// `n` bytes as B, KiB, MiB or GiB with one decimal.
pub fn human(n: u64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u < UNITS.len() - 1 {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{n} B") } else { format!("{v:.1} {}", UNITS[u]) }
}

impl MemoryBudget {
    /// A budget of `bytes`.
    pub const fn new(bytes: u64) -> MemoryBudget {
        MemoryBudget { bytes }
    }

    /// The default: half of this machine's physical memory (Linux `/proc/meminfo`), or 8 GiB
    /// where it cannot be read.
    pub fn machine_default() -> MemoryBudget {
        let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
            s.lines().find(|l| l.starts_with("MemTotal:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        });
        MemoryBudget { bytes: total.map_or(8 << 30, |kib| kib * 1024 / 2) }
    }

    /// Bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Parses `4G`, `512M`, `800K`, `2.5G` or a plain number of bytes (units are powers of 1024).
    pub fn parse(text: &str) -> Result<MemoryBudget, String> {
        let t = text.trim();
        let (num, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
            Some((i, _)) => (&t[..i], t[i..].to_ascii_uppercase()),
            None => (t, String::new()),
        };
        let scale: f64 = match unit.trim_end_matches("IB").trim_end_matches('B') {
            "" => 1.0,
            "K" => 1024.0,
            "M" => 1024.0 * 1024.0,
            "G" => 1024.0 * 1024.0 * 1024.0,
            "T" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
            _ => return Err(format!("{text:?}: a size such as 4G, 512M or 1048576")),
        };
        let v: f64 = num.trim().parse().map_err(|_| format!("{text:?}: a size such as 4G, 512M or 1048576"))?;
        if !v.is_finite() || v <= 0.0 || v * scale > u64::MAX as f64 {
            return Err(format!("{text:?}: must be a positive size"));
        }
        Ok(MemoryBudget { bytes: (v * scale) as u64 })
    }

    /// Ok if `needed` bytes fit; otherwise the error names `what` and the `hint`.
    pub fn check(&self, what: impl Into<String>, needed: u64, hint: impl Into<String>) -> Result<(), BudgetError> {
        if needed <= self.bytes {
            return Ok(());
        }
        Err(BudgetError { what: what.into(), needed, budget: self.bytes, hint: hint.into() })
    }

    /// `count · unit` bytes, saturating (for sizes multiplied from input).
    pub fn bytes_of(count: u64, unit: u64) -> u64 {
        count.saturating_mul(unit)
    }
}

impl Default for MemoryBudget {
    fn default() -> Self {
        MemoryBudget::machine_default()
    }
}

impl fmt::Display for MemoryBudget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&human(self.bytes))
    }
}
