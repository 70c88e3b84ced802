//! Builds and runs the firmware checks and prints the figures BENCHMARKS.md reports: instructions
//! per control step and per new context, peak stack, and the flash the core costs.

use anyhow::Result;
use mlcur_tests::qemu;

/// The firmware's generated Panda module, for the size of its vertex table.
#[allow(dead_code)]
#[path = "../firmware/src/panda.rs"]
#[rustfmt::skip]
mod panda;

fn main() -> Result<()> {
    qemu::build()?;
    let r = qemu::parse(&qemu::run("mlcur-firmware-check")?)?;
    let probe = qemu::section_sizes("size")?;
    let baseline = qemu::section_sizes("baseline")?;
    let model = qemu::file_len(&qemu::model_file())?;
    let code = qemu::flash(&probe) - model - qemu::flash(&baseline);
    let guarded =
        qemu::flash(&qemu::section_sizes("size_guarded")?) - model - qemu::flash(&baseline);
    let ram = probe.get(".bss").copied().unwrap_or(0) + probe.get(".data").copied().unwrap_or(0);
    println!(
        "Panda-sized model K=12 C=4 D=7 B=20, f32, no expert covariance; Cortex-M4F (QEMU mps2-an386, -icount shift=0)"
    );
    println!();
    println!("| figure | measured | target |");
    println!("|---|---|---|");
    println!(
        "| instructions per control step (positions + velocities, 7 joints) | {} | <= 2,000 |",
        r.instructions_per_step
    );
    println!(
        "| instructions per new context (gating + expert mean) | {} | <= 10,000 |",
        r.instructions_per_context
    );
    println!(
        "| instructions per new context, highest-peak rule (its choice + expert mean) | {} | <= 10,000 |",
        r.instructions_per_context_peak
    );
    println!(
        "| instructions to check one component's trajectory against joint limits (200 steps) | {} | |",
        r.instructions_per_check
    );
    println!(
        "| flash of mlcur-core code (no model, no formatting) | {} B ({:.1} KiB) | <= 16 KiB |",
        code,
        code as f64 / 1024.0
    );
    println!(
        "| flash of mlcur-core code, highest-peak rule behind the limits guard | {} B ({:.1} KiB) | |",
        guarded,
        guarded as f64 / 1024.0
    );
    println!("| peak stack, decode | {} B | <= 8 KiB |", r.stack_decode);
    println!("| peak stack, inference | {} B | <= 4 KiB |", r.stack_inference);
    println!("| model file (flash) / decoded model (RAM, static) | {model} B / {ram} B | |");

    // The collision check on the shipped Panda model (bin/clearance.rs).
    let c = qemu::parse_clearance(&qemu::run("clearance")?)?;
    let sizes = qemu::section_sizes("clearance")?;
    let shipped = qemu::file_len(&mlcur_tests::root().join("models/panda-obstacles.mlcur"))?;
    println!();
    println!(
        "Collision check (ProMpModel::weights_clear: joint limits, the Panda's 23 hulls against 3 cylinders at every state and along every step between, the goal) on models/panda-obstacles.mlcur, {} states per trajectory",
        c.steps
    );
    println!();
    println!("| figure | measured |");
    println!("|---|---|");
    println!(
        "| instructions per state, forward kinematics to the tool | {} |",
        c.instructions_tool
    );
    println!(
        "| instructions per state, whole test, obstacles far | {} |",
        c.instructions_state_far
    );
    println!(
        "| instructions per state, whole test, obstacles near | {} |",
        c.instructions_state_near
    );
    println!(
        "| instructions per step between states, one swept test, obstacles far | {} |",
        c.instructions_step_far
    );
    println!(
        "| instructions per step between states, one swept test, obstacles near | {} |",
        c.instructions_step_near
    );
    for (i, (o, n)) in &c.picks {
        let what = o.map_or("refused".to_string(), |o| format!("component {o}"));
        println!("| instructions per pick, task context {i} ({what}) | {n} |");
    }
    println!("| peak stack, one pick | {} B |", c.stack);
    let vertices = std::mem::size_of_val(&panda::VERTICES) as u64;
    let checked = qemu::flash(&qemu::section_sizes("size_clear")?) - model - qemu::flash(&baseline);
    println!(
        "| flash of mlcur-core code and the chain's poses and solids, the checked path (`bin/size_clear.rs`) | {} B ({:.1} KiB) |",
        checked - vertices,
        (checked - vertices) as f64 / 1024.0
    );
    println!("| flash of the hull vertices ({} of them) | {vertices} B |", vertices / 12);
    println!(
        "| flash of the whole check firmware (`bin/clearance.rs`, with printing and model file {shipped} B) | {} B |",
        qemu::flash(&sizes)
    );

    // The shipped table tennis models (bin/table_tennis.rs).
    let t = qemu::parse_table_tennis(&qemu::run("table_tennis")?)?;
    println!();
    println!(
        "Table tennis models C=4 D=7 B=25 (175 weights), f32, no expert covariance; Cortex-M4F (QEMU mps2-an386, -icount shift=0)"
    );
    println!();
    println!("| figure | measured |");
    println!("|---|---|");
    for (k, n) in &t.instructions_per_context {
        let file =
            qemu::file_len(&mlcur_tests::root().join(format!("models/table-tennis-k{k}.mlcur")))?;
        println!("| instructions per new context (gating + expert mean), K = {k} | {n} |");
        println!("| model file, K = {k} | {file} B |");
    }
    println!(
        "| instructions per control step (positions + velocities, 7 joints) | {} |",
        t.instructions_per_step
    );
    Ok(())
}
