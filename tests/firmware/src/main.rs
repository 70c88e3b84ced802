//! Firmware check: decodes the embedded model into a static (no heap: this binary links no
//! global allocator), evaluates the contexts and their trajectories, and prints every result as
//! the hex bits of the f32 values, so the host can compare them bit for bit. Then it measures
//! instruction counts and peak stack.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint, hprintln};
use mlcur_core::Rule;
use mlcur_firmware_check::*;
use panic_semihosting as _;
use static_cell::ConstStaticCell;

/// The model's RAM, handed out once (no `static mut`).
static MODEL: ConstStaticCell<PandaModel> = ConstStaticCell::new(PandaModel::zeroed());

fn hex(values: &[f32]) {
    for v in values {
        hprint!(" {:08x}", v.to_bits());
    }
}

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap();
    let model: &mut PandaModel = MODEL.take();

    let sp = paint_stack();
    let decoded = decode(model);
    let decode_stack = stack_used(sp);
    if let Err(e) = decoded {
        hprintln!("DECODE error {}", e);
        debug::exit(debug::EXIT_FAILURE);
    }
    hprintln!("DECODE ok {}", MODEL_FILE.len());

    // The guard's limits, so the host checks with the same ones.
    let limits = guard_limits();
    hprint!("LIMITS");
    hex(limits.lower());
    hex(limits.upper());
    hex(limits.speed());
    hprintln!();
    for (i, ctx) in CONTEXTS.iter().enumerate() {
        hprint!("C {}", i);
        hex(ctx);
        hprintln!();
        let mut gating = [0.0f32; 12];
        let best = model.mixture().gating(ctx, &mut gating).unwrap();
        hprint!("G {} {}", i, best);
        hex(&gating);
        hprintln!();
        let peak = model.mixture().choose(ctx, Rule::HighestPeak).unwrap();
        hprintln!("P {} {}", i, peak);
        let mut w = [0.0f32; 140];
        match model.weights_within_limits(
            ctx,
            Rule::HighestPeak,
            None,
            GUARD_STEPS,
            &limits,
            &mut w,
        ) {
            Ok(o) => hprintln!("L {} {}", i, o),
            Err(_) => hprintln!("L {} none", i),
        }
        model.weights(ctx, &mut w).unwrap();
        hprint!("W {}", i);
        hex(&w);
        hprintln!();
        for (t, s) in model.promp().steps(&w, None, STEPS).unwrap().enumerate() {
            hprint!("T {} {}", i, t);
            hex(&s.position);
            hex(&s.velocity);
            hprintln!();
        }
    }

    // Instruction counts: averages over many calls, so the 40-instruction tick does not matter.
    start_counter(&mut cp.SYST);
    const ROUNDS: u32 = 16;
    let mut w = [0.0f32; 140];
    let t0 = systick_now();
    for r in 0..ROUNDS {
        let ctx = &CONTEXTS[(r % 3) as usize];
        black_box(model.mixture().predict(black_box(ctx), &mut w).unwrap());
    }
    let context_ticks = ticks_since(t0);
    let t0 = systick_now();
    for r in 0..ROUNDS {
        let ctx = &CONTEXTS[(r % 3) as usize];
        black_box(model.mixture().predict_by(black_box(ctx), Rule::HighestPeak, &mut w).unwrap());
    }
    let peak_ticks = ticks_since(t0);
    const STEP_COUNT: u32 = 200;
    let mut steps = model.promp().steps(&w, None, STEP_COUNT as usize).unwrap();
    let t0 = systick_now();
    for _ in 0..STEP_COUNT {
        black_box(steps.next());
    }
    let step_ticks = ticks_since(t0);
    // One component's trajectory checked against limits it keeps (every step is evaluated).
    let wide = mlcur_core::JointLimits::new([-1e3; 7], [1e3; 7], [1e3; 7]).unwrap();
    let t0 = systick_now();
    for _ in 0..4 {
        black_box(model.promp().first_violation(black_box(&w), None, GUARD_STEPS, &wide).unwrap());
    }
    let check_ticks = ticks_since(t0);
    hprintln!("ICOUNT context {}", context_ticks * INSTRUCTIONS_PER_TICK / ROUNDS);
    hprintln!("ICOUNT peak {}", peak_ticks * INSTRUCTIONS_PER_TICK / ROUNDS);
    hprintln!("ICOUNT step {}", step_ticks * INSTRUCTIONS_PER_TICK / STEP_COUNT);
    hprintln!("ICOUNT check {}", check_ticks * INSTRUCTIONS_PER_TICK / 4);

    // Peak stack of one inference: gating + expert mean + a whole trajectory.
    let sp = paint_stack();
    infer(model, &mut w);
    let inference_stack = stack_used(sp);
    hprintln!("STACK decode {}", decode_stack);
    hprintln!("STACK inference {}", inference_stack);
    hprintln!("DONE");
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

fn systick_now() -> u32 {
    cortex_m::peripheral::SYST::get_current()
}

/// Own frames (never inlined into `main`), so the painted stack sees what they use.
#[inline(never)]
fn decode(model: &mut PandaModel) -> Result<(), mlcur_core::DecodeError> {
    model.decode_into(black_box(&MODEL_FILE))
}

#[inline(never)]
fn infer(model: &PandaModel, w: &mut [f32; 140]) {
    black_box(model.mixture().predict(black_box(&CONTEXTS[0]), w).unwrap());
    for s in model.promp().steps(w, None, 10).unwrap() {
        black_box(s);
    }
}
