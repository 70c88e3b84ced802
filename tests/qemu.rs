//! Builds the firmware check for thumbv7em-none-eabihf, runs it under QEMU (mps2-an386,
//! semihosting) and parses what it prints.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

/// Folder of the firmware crate.
pub fn crate_dir() -> PathBuf {
    crate::root().join("tests/firmware")
}

fn elf(name: &str) -> PathBuf {
    crate_dir().join("target/thumbv7em-none-eabihf/release").join(name)
}

/// Builds every firmware binary (release). The firmware has its own `.cargo/config.toml`, which
/// cargo only reads when run from inside that folder; the outer cargo's variables are dropped so
/// they cannot leak host settings into it.
pub fn build() -> Result<()> {
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cmd.current_dir(crate_dir()).args(["build", "--release", "--bins", "--quiet"]);
    for (key, _) in std::env::vars() {
        if key.starts_with("CARGO_") || key == "RUSTFLAGS" || key == "RUSTC_WRAPPER" {
            cmd.env_remove(key);
        }
    }
    let status = cmd.status().context("running cargo for the firmware")?;
    if !status.success() {
        bail!(
            "building the firmware failed ({status}); is the target installed? \
             run tests/scripts/setup.sh"
        );
    }
    Ok(())
}

/// Runs a firmware binary under QEMU with `-icount shift=0` (one instruction per virtual ns, so
/// SysTick deltas count instructions) and returns what it printed.
pub fn run(name: &str) -> Result<String> {
    let out = Command::new("timeout")
        .arg("120")
        .arg("qemu-system-arm")
        .args(["-cpu", "cortex-m4", "-machine", "mps2-an386", "-nographic"])
        .args(["-semihosting-config", "enable=on,target=native", "-icount", "shift=0"])
        .arg("-kernel")
        .arg(elf(name))
        .output()
        .context("running qemu-system-arm (install it with tests/scripts/setup.sh)")?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        bail!(
            "firmware {name} exited with {}:\n{text}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(text)
}

/// What the firmware check printed, parsed.
#[derive(Debug, Default)]
pub struct Report {
    /// Contexts, by index.
    pub contexts: BTreeMap<usize, Vec<f32>>,
    /// (most likely component, gating) per context.
    pub gating: BTreeMap<usize, (usize, Vec<f32>)>,
    /// Highest-peak component per context.
    pub peak: BTreeMap<usize, usize>,
    /// The guard's joint limits: lower, upper and speed bounds, 7 each.
    pub limits: Vec<f32>,
    /// Component the limits guard takes per context (highest-peak order), `None` if it refuses.
    pub guarded: BTreeMap<usize, Option<usize>>,
    /// Predicted weights per context.
    pub weights: BTreeMap<usize, Vec<f32>>,
    /// (position, velocity) per context and step.
    pub steps: BTreeMap<(usize, usize), (Vec<f32>, Vec<f32>)>,
    /// Instructions per new context (gating + expert mean).
    pub instructions_per_context: u64,
    /// Instructions per new context with the highest-peak rule (its choice + expert mean).
    pub instructions_per_context_peak: u64,
    /// Instructions per control step (positions and velocities of all joints).
    pub instructions_per_step: u64,
    /// Instructions to check one component's trajectory of `GUARD_STEPS` steps against limits.
    pub instructions_per_check: u64,
    /// Peak stack of decoding, bytes.
    pub stack_decode: u64,
    /// Peak stack of inference, bytes.
    pub stack_inference: u64,
}

fn floats(words: &[&str]) -> Result<Vec<f32>> {
    words
        .iter()
        .map(|w| {
            u32::from_str_radix(w, 16).map(f32::from_bits).with_context(|| format!("bad hex {w}"))
        })
        .collect()
}

/// Parses the firmware check's output.
pub fn parse(text: &str) -> Result<Report> {
    let mut r = Report::default();
    let mut done = false;
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let idx = |i: usize| -> Result<usize> { Ok(w.get(i).context("short line")?.parse()?) };
        let num = |i: usize| -> Result<u64> { Ok(w.get(i).context("short line")?.parse()?) };
        match w.first().copied() {
            Some("C") => {
                r.contexts.insert(idx(1)?, floats(&w[2..])?);
            }
            Some("G") => {
                r.gating.insert(idx(1)?, (idx(2)?, floats(&w[3..])?));
            }
            Some("P") => {
                r.peak.insert(idx(1)?, idx(2)?);
            }
            Some("LIMITS") => r.limits = floats(&w[1..])?,
            Some("L") => {
                let o = if w.get(2) == Some(&"none") { None } else { Some(idx(2)?) };
                r.guarded.insert(idx(1)?, o);
            }
            Some("W") => {
                r.weights.insert(idx(1)?, floats(&w[2..])?);
            }
            Some("T") => {
                let v = floats(&w[3..])?;
                let (p, q) = v.split_at(v.len() / 2);
                r.steps.insert((idx(1)?, idx(2)?), (p.to_vec(), q.to_vec()));
            }
            Some("ICOUNT") if w.get(1) == Some(&"context") => r.instructions_per_context = num(2)?,
            Some("ICOUNT") if w.get(1) == Some(&"peak") => {
                r.instructions_per_context_peak = num(2)?
            }
            Some("ICOUNT") if w.get(1) == Some(&"check") => r.instructions_per_check = num(2)?,
            Some("ICOUNT") => r.instructions_per_step = num(2)?,
            Some("STACK") if w.get(1) == Some(&"decode") => r.stack_decode = num(2)?,
            Some("STACK") => r.stack_inference = num(2)?,
            Some("DONE") => done = true,
            _ => {}
        }
    }
    if !done {
        bail!("firmware output ended early:\n{text}");
    }
    Ok(r)
}

/// What the collision-check firmware (`bin/clearance.rs`) printed, parsed.
#[derive(Debug, Default)]
pub struct ClearanceReport {
    /// Control steps of each checked movement.
    pub steps: usize,
    /// Contexts, by index.
    pub contexts: BTreeMap<usize, [f32; 4]>,
    /// The component each context's check took (`None`: it refused), and the instructions the
    /// whole pick took.
    pub picks: BTreeMap<usize, (Option<usize>, u64)>,
    /// Peak stack of one pick, bytes.
    pub stack: u64,
    /// Instructions per state: the forward kinematics to the tool point alone, the whole
    /// collision test with the obstacles far away, and with them where they are.
    pub instructions_tool: u64,
    /// See `instructions_tool`.
    pub instructions_state_far: u64,
    /// See `instructions_tool`.
    pub instructions_state_near: u64,
    /// Instructions per step between two states: one swept test (obstacles grown by the
    /// step's sweep margins), far and near.
    pub instructions_step_far: u64,
    /// See `instructions_step_far`.
    pub instructions_step_near: u64,
}

/// Parses the collision-check firmware's output.
pub fn parse_clearance(text: &str) -> Result<ClearanceReport> {
    let mut r = ClearanceReport::default();
    let mut done = false;
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let num = |i: usize| -> Result<u64> { Ok(w.get(i).context("short line")?.parse()?) };
        match w.first().copied() {
            Some("STEPS") => r.steps = num(1)? as usize,
            Some("X") => {
                let c = floats(&w[2..])?;
                let c: [f32; 4] = c.try_into().map_err(|_| anyhow::anyhow!("context: {line}"))?;
                r.contexts.insert(num(1)? as usize, c);
            }
            Some("K") => {
                let o = if w.get(2) == Some(&"none") { None } else { Some(num(2)? as usize) };
                r.picks.insert(num(1)? as usize, (o, num(3)?));
            }
            Some("STACK") => r.stack = num(2)?,
            Some("ICOUNT") => match w.get(1).copied() {
                Some("tool") => r.instructions_tool = num(2)?,
                Some("state-far") => r.instructions_state_far = num(2)?,
                Some("state-near") => r.instructions_state_near = num(2)?,
                Some("step-far") => r.instructions_step_far = num(2)?,
                Some("step-near") => r.instructions_step_near = num(2)?,
                _ => bail!("unknown count: {line}"),
            },
            Some("DONE") => done = true,
            _ => {}
        }
    }
    if !done {
        bail!("firmware output ended early:\n{text}");
    }
    Ok(r)
}

/// The most likely component and the weights, or `None` where the core refused the context.
pub type Prediction = Option<(usize, Vec<f32>)>;

/// Positions and velocities of one control step.
pub type Step = (Vec<f32>, Vec<f32>);

/// What the table tennis firmware check printed, parsed.
#[derive(Debug, Default)]
pub struct TableTennisReport {
    /// Contexts, by index.
    pub contexts: BTreeMap<usize, Vec<f32>>,
    /// The prediction per (components, context).
    pub weights: BTreeMap<(usize, usize), Prediction>,
    /// The reference per (components, context, step).
    pub steps: BTreeMap<(usize, usize, usize), Step>,
    /// Instructions per new context, per component count.
    pub instructions_per_context: BTreeMap<usize, u64>,
    /// Instructions per control step.
    pub instructions_per_step: u64,
}

/// Parses the table tennis check's output (it must end in `DONE`).
pub fn parse_table_tennis(text: &str) -> Result<TableTennisReport> {
    let mut r = TableTennisReport::default();
    let mut done = false;
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let n = |i: usize| -> Result<usize> {
            w.get(i).context("short line")?.parse().with_context(|| format!("in {line:?}"))
        };
        match w.first() {
            Some(&"C") => {
                r.contexts.insert(n(1)?, floats(&w[2..])?);
            }
            Some(&"W") if w.get(3) == Some(&"none") => {
                r.weights.insert((n(1)?, n(2)?), None);
            }
            Some(&"W") => {
                r.weights.insert((n(1)?, n(2)?), Some((n(3)?, floats(&w[4..])?)));
            }
            Some(&"S") => {
                let v = floats(&w[4..])?;
                let half = v.len() / 2;
                r.steps.insert((n(1)?, n(2)?, n(3)?), (v[..half].to_vec(), v[half..].to_vec()));
            }
            Some(&"ICOUNT") => {
                let count: u64 = w.get(2).context("short ICOUNT")?.parse()?;
                match w.get(1).copied() {
                    Some("step") => r.instructions_per_step = count,
                    Some(name) => {
                        let k = name.trim_start_matches("context").parse()?;
                        r.instructions_per_context.insert(k, count);
                    }
                    None => bail!("short ICOUNT line"),
                }
            }
            Some(&"DONE") => done = true,
            _ => {}
        }
    }
    if !done {
        bail!("the table tennis check did not finish:\n{text}");
    }
    Ok(r)
}

/// Section sizes of a firmware ELF, from `llvm-size -A` (rustup's llvm-tools).
pub fn section_sizes(name: &str) -> Result<BTreeMap<String, u64>> {
    let tool = llvm_tool("llvm-size")?;
    let out = Command::new(tool).arg("-A").arg(elf(name)).output()?;
    let mut sizes = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() == 3
            && w[0].starts_with('.')
            && let Ok(n) = w[1].parse()
        {
            sizes.insert(w[0].to_string(), n);
        }
    }
    Ok(sizes)
}

/// Finds a tool of rustup's `llvm-tools` component.
fn llvm_tool(name: &str) -> Result<PathBuf> {
    let sysroot = Command::new("rustc").args(["--print", "sysroot"]).output()?;
    let sysroot = PathBuf::from(String::from_utf8_lossy(&sysroot.stdout).trim());
    let lib = sysroot.join("lib/rustlib");
    for entry in std::fs::read_dir(&lib)? {
        let p = entry?.path().join("bin").join(name);
        if p.exists() {
            return Ok(p);
        }
    }
    bail!("{name} not found under {}; run `rustup component add llvm-tools`", lib.display())
}

/// Flash bytes a section set occupies (code, read-only data and initialised data).
pub fn flash(sizes: &BTreeMap<String, u64>) -> u64 {
    [".vector_table", ".text", ".rodata", ".data"].iter().filter_map(|s| sizes.get(*s)).sum()
}

/// The embedded model file's path.
pub fn model_file() -> PathBuf {
    crate::root().join("models/panda-synthetic-f32.mlcur")
}

/// Length of a file in bytes.
pub fn file_len(p: &Path) -> Result<u64> {
    Ok(std::fs::metadata(p).with_context(|| p.display().to_string())?.len())
}
