//! Results kept between runs. With the baselines a comparison takes hours, so every finished
//! part (a seed, a method at a seed) is kept in a file of its own and a rerun resumes where it
//! stopped. A file is reused only by the same program (the checksum of its executable) asking
//! for the same part (its key: the sizes, the seed, the method); otherwise the part runs again
//! and the file is replaced.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// A folder of kept parts.
#[derive(Debug, Clone)]
pub struct Kept {
    dir: PathBuf,
    program: String,
}

/// One part's file.
#[derive(Debug, Serialize, Deserialize)]
struct KeptFile<T> {
    /// What produced it: the program's checksum and the part's key.
    key: String,
    value: T,
}

impl Kept {
    /// The parts kept in `dir` (created when the first is saved).
    ///
    /// # Errors
    ///
    /// When the running executable cannot be read (its checksum keys the files).
    pub fn new(dir: &Path) -> anyhow::Result<Kept> {
        let exe = std::env::current_exe().context("locating the running program")?;
        let bytes = std::fs::read(&exe)
            .with_context(|| format!("reading {} for its checksum", exe.display()))?;
        let program = format!("{:08x}", mlcur_core::format::checksum(&bytes));
        Ok(Kept { dir: dir.to_path_buf(), program })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.json"))
    }

    fn full_key(&self, key: &str) -> String {
        format!("program {} {key}", self.program)
    }

    /// The part kept as `name` if this program saved it under `key`.
    pub fn load<T: DeserializeOwned>(&self, name: &str, key: &str) -> Option<T> {
        let text = std::fs::read_to_string(self.path(name)).ok()?;
        let file: KeptFile<T> = serde_json::from_str(&text).ok()?;
        (file.key == self.full_key(key)).then_some(file.value)
    }

    /// Keeps `value` as `name` under `key`; written whole or not at all.
    ///
    /// # Errors
    ///
    /// When the folder or the file cannot be written.
    pub fn save<T: Serialize>(&self, name: &str, key: &str, value: &T) -> anyhow::Result<()> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let file = KeptFile { key: self.full_key(key), value };
        let path = self.path(name);
        let part = path.with_extension("json.part");
        std::fs::write(&part, serde_json::to_string_pretty(&file)?)
            .with_context(|| format!("writing {}", part.display()))?;
        std::fs::rename(&part, &path).with_context(|| format!("writing {}", path.display()))
    }
}

/// A file name for `label` (a method's name): letters and digits kept, every other run of
/// characters one `-`.
pub fn file_name(label: &str) -> String {
    let mut out = String::with_capacity(label.len());
    for c in label.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_is_reused_only_by_the_same_program_under_the_same_key() {
        let dir = tempfile::tempdir().unwrap();
        let kept = Kept::new(dir.path()).unwrap();
        let rows = vec![0.25, 0.5];
        assert_eq!(kept.load::<Vec<f64>>("seed-7", "seed 7"), None);
        kept.save("seed-7", "seed 7", &rows).unwrap();
        assert_eq!(kept.load("seed-7", "seed 7"), Some(rows.clone()));
        assert!(!dir.path().join("seed-7.json.part").exists());
        // Another key for the same name, or another program, runs it again.
        assert_eq!(kept.load::<Vec<f64>>("seed-7", "seed 7 baselines"), None);
        let other = Kept { program: "00000000".into(), ..kept.clone() };
        assert_eq!(other.load::<Vec<f64>>("seed-7", "seed 7"), None);
        // A damaged file counts as not kept.
        std::fs::write(dir.path().join("seed-7.json"), b"{ not json").unwrap();
        assert_eq!(kept.load::<Vec<f64>>("seed-7", "seed 7"), None);
    }

    #[test]
    fn method_labels_become_plain_file_names() {
        assert_eq!(file_name("EIM K=6"), "eim-k-6");
        assert_eq!(file_name("ML-Cur K=20 (no data weights)"), "ml-cur-k-20-no-data-weights");
        assert_eq!(file_name("NFlow"), "nflow");
    }
}
