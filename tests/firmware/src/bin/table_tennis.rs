//! Table tennis firmware check: decodes the shipped models with 20 and 60 components (the one
//! with 60 in external RAM, since it is larger than the internal RAM), and prints, per model and
//! context, the most likely component, the ProMP weights and every control step of the
//! reference as hex bits of the f32 values, so the host compares them bit for bit. Then the
//! instruction counts per new context (both models) and per control step.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::mem::MaybeUninit;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint, hprintln};
use mlcur_core::table_tennis::{Model, WEIGHTS};
use mlcur_firmware_check::*;
use panic_semihosting as _;
use static_cell::ConstStaticCell;

type Small = Model<f32, 20>;
type Large = Model<f32, 60>;

/// Internal RAM, handed out once (no `static mut`).
static SMALL: ConstStaticCell<Small> = ConstStaticCell::new(Small::zeroed());

#[unsafe(link_section = ".extram")]
static mut LARGE: MaybeUninit<Large> = MaybeUninit::uninit();

fn hex(values: &[f32]) {
    for v in values {
        hprint!(" {:08x}", v.to_bits());
    }
}

/// Prints the reference of `model` at every table tennis context, tagged with `k`.
fn print_references<const K: usize>(k: usize, model: &Model<f32, K>) {
    let steps = table_tennis_steps(model);
    let mut w = [0.0f32; WEIGHTS];
    for (i, ctx) in TABLE_TENNIS_CONTEXTS.iter().enumerate() {
        match model.mixture().predict(ctx, &mut w) {
            Ok(o) => hprint!("W {k} {i} {o}"),
            Err(_) => {
                hprintln!("W {k} {i} none");
                continue;
            }
        }
        hex(&w);
        hprintln!();
        let Ok(reference) = model.promp().steps(&w, None, steps) else {
            hprintln!("S {k} {i} none");
            continue;
        };
        for (t, s) in reference.enumerate() {
            hprint!("S {k} {i} {t}");
            hex(&s.position);
            hex(&s.velocity);
            hprintln!();
        }
    }
}

/// Instructions per new context (gating and expert mean), averaged over rounds.
fn context_instructions<const K: usize>(model: &Model<f32, K>) -> u32 {
    const ROUNDS: u32 = 8;
    let mut w = [0.0f32; WEIGHTS];
    let t0 = cortex_m::peripheral::SYST::get_current();
    for r in 0..ROUNDS {
        let ctx = &TABLE_TENNIS_CONTEXTS[r as usize % TABLE_TENNIS_CONTEXTS.len()];
        let _ = black_box(model.mixture().predict(black_box(ctx), &mut w));
    }
    ticks_since(t0) * INSTRUCTIONS_PER_TICK / ROUNDS
}

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap();
    let small: &mut Small = SMALL.take();
    // SAFETY: the only reference to LARGE, taken once before anything else runs, and written
    // whole (a zeroed model) before it is read. External RAM is not initialised at start, so a
    // cell with an "already taken" flag cannot live there; this is the one `static mut` left.
    #[allow(clippy::deref_addrof)]
    let large: &mut Large = unsafe {
        let large = &raw mut LARGE;
        (*large).write(Large::zeroed());
        (*large).assume_init_mut()
    };
    for (k, decoded) in [
        (20, small.decode_into(black_box(&TABLE_TENNIS_K20))),
        (60, large.decode_into(black_box(&TABLE_TENNIS_K60))),
    ] {
        if let Err(e) = decoded {
            hprintln!("DECODE {} error {}", k, e);
            debug::exit(debug::EXIT_FAILURE);
        }
        hprintln!("DECODE {} ok", k);
    }
    for (i, ctx) in TABLE_TENNIS_CONTEXTS.iter().enumerate() {
        hprint!("C {i}");
        hex(ctx);
        hprintln!();
    }
    print_references(20, small);
    print_references(60, large);

    start_counter(&mut cp.SYST);
    let k20 = context_instructions(small);
    let k60 = context_instructions(large);
    let mut w = [0.0f32; WEIGHTS];
    let _ = small.mixture().predict(&TABLE_TENNIS_CONTEXTS[0], &mut w);
    const STEP_COUNT: u32 = 150;
    let mut steps = small.promp().steps(&w, None, STEP_COUNT as usize).unwrap();
    let t0 = cortex_m::peripheral::SYST::get_current();
    for _ in 0..STEP_COUNT {
        black_box(steps.next());
    }
    let step = ticks_since(t0) * INSTRUCTIONS_PER_TICK / STEP_COUNT;
    hprintln!("ICOUNT context20 {}", k20);
    hprintln!("ICOUNT context60 {}", k60);
    hprintln!("ICOUNT step {}", step);
    hprintln!("DONE");
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}
