//! Memory budgets. Every large allocation of a reader, a projection or a fit is estimated from
//! the shapes first and refused above a limit, so a hostile or mistaken input gets an error that
//! names the estimate instead of an abort or the OOM killer.
//!
//! The limit is process-wide, like a thread pool: the default is [`DEFAULT_SHARE`] of physical
//! memory, and [`set_limit`] (the CLI's `--max-memory`) overrides it.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::TrainError;

/// Share of physical memory the default limit allows.
pub const DEFAULT_SHARE: f64 = 0.75;

/// The limit when physical memory cannot be read (not Linux): 8 GiB.
const FALLBACK_LIMIT: u64 = 8 << 30;

/// 0 means "the default".
static LIMIT: AtomicU64 = AtomicU64::new(0);

/// Physical memory in bytes (`MemTotal` of `/proc/meminfo`), where the OS says.
pub fn physical() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// The default limit: [`DEFAULT_SHARE`] of physical memory.
pub fn default_limit() -> u64 {
    physical().map_or(FALLBACK_LIMIT, |p| (p as f64 * DEFAULT_SHARE) as u64)
}

/// The limit in force, in bytes.
pub fn limit() -> u64 {
    match LIMIT.load(Ordering::Relaxed) {
        0 => default_limit(),
        l => l,
    }
}

/// Sets the limit (`None`: back to the default). A limit of 0 bytes is refused.
///
/// # Errors
///
/// [`TrainError::InvalidParameter`] when the limit is 0.
pub fn set_limit(bytes: Option<u64>) -> Result<(), TrainError> {
    match bytes {
        Some(0) => Err(TrainError::param("max-memory", "must be more than 0 bytes")),
        Some(b) => {
            LIMIT.store(b, Ordering::Relaxed);
            Ok(())
        }
        None => {
            LIMIT.store(0, Ordering::Relaxed);
            Ok(())
        }
    }
}

/// Refuses `bytes` (an estimate; `None` when it overflows u64) above the limit; `what` says what
/// needs it and from which shapes.
///
/// # Errors
///
/// [`TrainError::Memory`] when `bytes` is unknown (more than u64 holds) or passes the limit.
pub fn check(what: impl FnOnce() -> String, bytes: Option<u64>) -> Result<(), TrainError> {
    let limit = limit();
    match bytes {
        Some(b) if b <= limit => Ok(()),
        _ => Err(TrainError::Memory { what: what(), needed: bytes, limit }),
    }
}

/// Refuses a file larger than the limit before it is read whole.
///
/// # Errors
///
/// [`TrainError::Io`] when the file's size cannot be read; [`TrainError::Memory`] when reading it
/// would pass the limit.
pub fn check_file(path: &std::path::Path) -> Result<(), TrainError> {
    let len = std::fs::metadata(path)
        .map_err(|source| TrainError::Io { path: path.into(), source })?
        .len();
    check(|| format!("reading {}", path.display()), Some(len))
}

/// Bytes of `count` f64 values, `None` on overflow.
pub fn f64s(count: u64) -> Option<u64> {
    count.checked_mul(8)
}

/// A byte count for people: `1.5 GiB`, `12 MiB`, `512 B`.
pub fn human(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{bytes} B") } else { format!("{v:.1} {}", UNITS[u]) }
}

/// Parses a size: bytes, or a number with a suffix K, M, G or T (powers of 1024; `KiB`, `MB`,
/// `GB` and the like are read the same way).
///
/// # Errors
///
/// [`TrainError::InvalidParameter`] when the text is not a number with an optional unit (K, M, G, T,
/// with or without iB) or overflows.
pub fn parse_size(text: &str) -> Result<u64, TrainError> {
    let bad = || {
        TrainError::param(
            "max-memory",
            format!("'{text}' is not a size: give bytes or a number with K, M, G or T (e.g. 8G)"),
        )
    };
    let t = text.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let shift = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B')
    {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(bad()),
    };
    let value: f64 = number.trim().parse().map_err(|_| bad())?;
    let bytes = value * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(bad());
    }
    Ok(bytes as u64)
}

/// The shapes a fit's memory depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FitShape {
    /// Samples N.
    pub n: usize,
    /// Context dimension C.
    pub c: usize,
    /// Sample dimension W.
    pub w: usize,
    /// Components K.
    pub k: usize,
    /// Restarts (each keeps its model until the best is chosen).
    pub n_init: usize,
    /// Whether the learner fits a softmax gating by Newton steps (EM): a ((C + 1) K)^2 Hessian.
    pub softmax_gating: bool,
}

impl FitShape {
    /// An upper estimate of a fit's peak memory in bytes (`None` when it overflows u64): the
    /// data and its standardised copies, per running restart the N x K weight arrays, every
    /// component's moments (W x W covariances, (C + 1) x W experts, C x C context Gaussians) and a
    /// weighted copy of the data per thread, and every restart's finished model.
    pub fn estimate(&self) -> Option<u64> {
        let threads = rayon::current_num_threads() as u64;
        let (n, c, w, k) = (self.n as u64, self.c as u64, self.w as u64, self.k as u64);
        let running = (self.n_init as u64).min(threads).max(1);
        let data = n.checked_mul(c.checked_add(w)?)?.checked_mul(3)?;
        let per_component = w
            .checked_mul(w)?
            .checked_mul(3)?
            .checked_add((c + 1).checked_mul(w)?.checked_mul(2)?)?
            .checked_add(c.checked_mul(c)?.checked_mul(3)?)?;
        let mut per_restart = n
            .checked_mul(k)?
            .checked_mul(8)?
            .checked_add(k.checked_mul(per_component)?)?
            .checked_add(threads.checked_mul(n.checked_mul(c + 1 + w)?)?)?;
        if self.softmax_gating {
            let params = (c + 1).checked_mul(k)?;
            per_restart = per_restart.checked_add(params.checked_mul(params)?.checked_mul(2)?)?;
        }
        let models = (self.n_init as u64).checked_mul(k.checked_mul(per_component)?)?;
        let values = data.checked_add(running.checked_mul(per_restart)?)?.checked_add(models)?;
        f64s(values)
    }

    /// Refuses the fit when [`FitShape::estimate`] is above the limit.
    ///
    /// # Errors
    ///
    /// [`TrainError::Memory`] when the estimate passes the limit.
    pub fn check(&self) -> Result<(), TrainError> {
        check(
            || {
                format!(
                    "the fit (N = {}, C = {}, W = {}, K = {}, {} restarts)",
                    self.n, self.c, self.w, self.k, self.n_init
                )
            },
            self.estimate(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_and_without_units() {
        assert_eq!(parse_size("512").unwrap(), 512);
        assert_eq!(parse_size("8G").unwrap(), 8 << 30);
        assert_eq!(parse_size("1.5 GiB").unwrap(), 3 << 29);
        assert_eq!(parse_size("64mb").unwrap(), 64 << 20);
        for bad in ["", "x", "8X", "-1G", "nan", "0", "1e30T"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_estimate_grows_with_w_squared_and_overflows_to_none() {
        let s = FitShape { n: 2, c: 1, w: 1000, k: 2, n_init: 1, softmax_gating: false };
        let small = s.estimate().unwrap();
        let big = FitShape { w: 10_000, ..s }.estimate().unwrap();
        assert!(big > 90 * small, "{big} against {small}");
        assert_eq!(FitShape { w: usize::MAX / 2, ..s }.estimate(), None);
    }

    #[test]
    fn human_sizes_read_well() {
        assert_eq!(human(512), "512 B");
        assert_eq!(human(3 << 29), "1.5 GiB");
    }
}
