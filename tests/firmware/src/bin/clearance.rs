//! Firmware check of the collision check: decodes the shipped Panda model, builds the Panda's
//! chain with its hull vertices in flash, and at each task context takes the first component in
//! the highest-peak order whose whole trajectory keeps the joint limits, stays clear of the
//! context's obstacles and ends on the goal (`ProMpModel::weights_clear`). Prints each choice
//! and its instruction count, so the host compares the choices and plays them in MuJoCo.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint, hprintln};
use mlcur_core::{Clearance, Rule};
use mlcur_firmware_check::*;
use panic_semihosting as _;
use static_cell::ConstStaticCell;

/// The model's RAM, handed out once (no `static mut`).
static MODEL: ConstStaticCell<PandaModel> = ConstStaticCell::new(PandaModel::zeroed());

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap();
    let model: &mut PandaModel = MODEL.take();
    if model.decode_into(black_box(&SHIPPED_MODEL_FILE)).is_err() {
        fail("DECODE error");
    }
    let (Ok(chain), Ok(limits)) = (chain(), mlcur_core::panda::limits()) else {
        fail("CHAIN invalid");
    };
    let steps = task_steps(model);
    hprintln!("STEPS {}", steps);
    start_counter(&mut cp.SYST);
    let mut w = [0.0f32; 140];
    let mut sp_peak = 0;
    for (i, ctx) in TASK_CONTEXTS.iter().enumerate() {
        hprint!("X {}", i);
        for v in ctx {
            hprint!(" {:08x}", v.to_bits());
        }
        hprintln!();
        let Ok(obstacles) = obstacles(ctx) else {
            fail("OBSTACLES invalid");
        };
        let clearance = Clearance {
            limits: &limits,
            chain: &chain,
            obstacles: &obstacles,
            goal: Some(mlcur_core::panda::goal(ctx)),
        };
        let sp = paint_stack();
        let t0 = cortex_m::peripheral::SYST::get_current();
        let picked = pick(model, ctx, steps, &clearance, &mut w);
        let ticks = ticks_since(t0);
        sp_peak = sp_peak.max(stack_used(sp));
        // Tens of millions of instructions per pick at most: the 24-bit SysTick (16.7 M ticks)
        // wraps only after 670 M instructions.
        match picked {
            Ok(o) => hprintln!("K {} {} {}", i, o, ticks * INSTRUCTIONS_PER_TICK),
            Err(_) => hprintln!("K {} none {}", i, ticks * INSTRUCTIONS_PER_TICK),
        }
    }
    // Per state, over the trajectory of the first context's component without obstacles: the
    // kinematics alone (the tool point), and the whole check with the obstacles far away and
    // where they are.
    let _ = pick(model, &TASK_CONTEXTS[0], steps, &clearance_of(&limits, &chain, &[]), &mut w);
    let mut states = [[0.0f32; 7]; 137];
    let n = steps.min(states.len());
    for (t, s) in model.promp().steps(&w, None, steps).unwrap().take(n).enumerate() {
        states[t] = s.position;
    }
    let far = obstacles(&[5.0, 5.0, 5.0, 0.0]).unwrap_or_else(|_| fail("OBSTACLES invalid"));
    let near = obstacles(&TASK_CONTEXTS[0]).unwrap_or_else(|_| fail("OBSTACLES invalid"));
    let t0 = cortex_m::peripheral::SYST::get_current();
    for q in &states[..n] {
        black_box(chain.tool(black_box(q)));
    }
    hprintln!("ICOUNT tool {}", ticks_since(t0) * INSTRUCTIONS_PER_TICK / n as u32);
    for (name, obstacles) in [("far", &far), ("near", &near)] {
        let t0 = cortex_m::peripheral::SYST::get_current();
        for q in &states[..n] {
            let _ = black_box(chain.first_contact(black_box(q), obstacles));
        }
        hprintln!("ICOUNT state-{} {}", name, ticks_since(t0) * INSTRUCTIONS_PER_TICK / n as u32);
    }
    // Per step between states: one swept test (the obstacles grown by the step's sweep margins),
    // what a step costs where it needs no halving.
    for (name, obstacles) in [("far", &far), ("near", &near)] {
        let t0 = cortex_m::peripheral::SYST::get_current();
        for pair in states[..n].windows(2) {
            let half: [f32; 7] = core::array::from_fn(|j| 0.5 * (pair[1][j] - pair[0][j]).abs());
            let _ = black_box(chain.first_contact_swept(black_box(&pair[0]), obstacles, &half));
        }
        let per = ticks_since(t0) * INSTRUCTIONS_PER_TICK / (n as u32 - 1);
        hprintln!("ICOUNT step-{} {}", name, per);
    }
    hprintln!("STACK clearance {}", sp_peak);
    hprintln!("DONE");
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

fn clearance_of<'a>(
    limits: &'a mlcur_core::JointLimits<f32, 7>,
    chain: &'a mlcur_core::Chain<'a, f32, 7, { panda::SOLIDS }>,
    obstacles: &'a [mlcur_core::Cylinder<f32>],
) -> Clearance<'a, f32, 7, { panda::SOLIDS }> {
    Clearance { limits, chain, obstacles, goal: None }
}

fn fail(message: &str) -> ! {
    hprintln!("{}", message);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Its own frame (never inlined into `main`), so the painted stack sees what it uses.
#[inline(never)]
fn pick(
    model: &PandaModel,
    ctx: &[f32; 4],
    steps: usize,
    clearance: &Clearance<'_, f32, 7, { panda::SOLIDS }>,
    w: &mut [f32; 140],
) -> Result<usize, mlcur_core::InputError> {
    model.weights_clear(black_box(ctx), Rule::HighestPeak, None, steps, clearance, w)
}
