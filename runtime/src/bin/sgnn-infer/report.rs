//! What the commands print: progress bars, summaries, peak memory, output-path checks.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar on standard error, hidden when `quiet` or when standard error is not a terminal.
pub fn progress(quiet: bool, message: impl Into<std::borrow::Cow<'static, str>>) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} frames, {per_sec}, eta {eta}")
        .map(|s| s.progress_chars("=> "))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(message);
    bar
}

/// A spinner for a step without a frame count.
pub fn spinner(quiet: bool, message: &'static str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner();
    bar.set_message(message);
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

/// Peak resident memory of this process in bytes (Linux `VmHWM`), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// `bytes` as MiB text.
pub fn mib(bytes: Option<u64>) -> String {
    bytes.map_or_else(|| "unknown".into(), |b| format!("{:.0} MiB", b as f64 / (1024.0 * 1024.0)))
}

/// Fails early unless `path` ends in one of `extensions` and its folder exists.
pub fn check_output(path: &Path, extensions: &[&str]) -> anyhow::Result<String> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if !extensions.contains(&ext.as_str()) {
        let list: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
        bail!("{}: output must end in {}", path.display(), list.join(" or "));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!("{}: output folder {} does not exist", path.display(), parent.display());
    }
    Ok(ext)
}

/// Writes a JSON summary atomically.
pub fn write_summary(path: &Path, summary: &serde_json::Value) -> anyhow::Result<()> {
    let text = format!("{summary:#}\n");
    sgnn_runtime::atomic_write_bytes(path, text.as_bytes()).with_context(|| format!("{}: cannot write summary", path.display()))
}

/// Prints `rows` as aligned `key: value` lines on standard output unless `quiet`.
pub fn print_rows(quiet: bool, title: &str, rows: &[(&str, String)]) {
    if quiet {
        return;
    }
    println!("{title}");
    let w = rows.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
}
