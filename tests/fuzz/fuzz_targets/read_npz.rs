//! numpy `.npz` archives, read as the trainer reads its inputs: every array, then a sample set
//! (`contexts`, `samples`) and demonstrations (`trajectories`, `lengths`, `contexts`,
//! `timestamps`), projected onto a small ProMP basis; tiny ones are fitted.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_train::SampleSet;
use mlcur_train::data::{self, npy::Npz};
use mlcur_train::promp_fit::{self, BasisSpec, ProjectionParams};

fuzz_target!(|data: &[u8]| {
    mlcur_fuzz::limit_memory();
    let path: &std::path::Path = "fuzz.npz".as_ref();
    let Ok(mut npz) = Npz::from_bytes(data.to_vec(), path) else { return };
    for name in npz.names() {
        if let Ok(a) = npz.array(&name) {
            let _ = a.into_matrix(path, &name);
        }
    }
    if let Ok(set) = SampleSet::from_archive(&mut npz, path, "contexts", "samples") {
        mlcur_fuzz::fit_tiny(&set);
    }
    if let Ok(demos) = data::demos_from_archive(&mut npz, path, "contexts") {
        let params = ProjectionParams {
            basis: BasisSpec { count: 3, ..BasisSpec::default() },
            ..ProjectionParams::default()
        };
        if let Ok(p) = promp_fit::project(&demos, &params) {
            mlcur_fuzz::fit_tiny(&p.samples);
        }
    }
});
