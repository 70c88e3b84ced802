//! Size probe of the checked path: what `bin/size_guarded.rs` links, with the whole collision
//! check (`weights_clear`: limits, the Panda's chain against the context's obstacles, the goal)
//! in place of the limits guard. Its flash, less the embedded model, the hull vertices and the
//! empty runtime, is the code and the chain description that path costs a firmware.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use mlcur_core::{Clearance, Rule};
use mlcur_firmware_check::{MODEL_FILE, PandaModel, TASK_CONTEXTS, chain, obstacles};
use static_cell::ConstStaticCell;

/// The model's RAM, handed out once (no `static mut`).
static MODEL: ConstStaticCell<PandaModel> = ConstStaticCell::new(PandaModel::zeroed());

#[entry]
fn main() -> ! {
    let model: &mut PandaModel = MODEL.take();
    let mut ok = model.decode_into(black_box(&MODEL_FILE)).is_ok();
    let mut w = [0.0f32; 140];
    let mut acc = 0.0f32;
    let ctx = black_box(&TASK_CONTEXTS[0]);
    match (chain(), mlcur_core::panda::limits(), obstacles(ctx)) {
        (Ok(chain), Ok(limits), Ok(obstacles)) => {
            let goal = Some(mlcur_core::panda::goal(ctx));
            let clearance =
                Clearance { limits: &limits, chain: &chain, obstacles: &obstacles, goal };
            let rule = Rule::HighestPeak;
            ok &= model.weights_clear(ctx, rule, None, 137, &clearance, &mut w).is_ok();
        }
        _ => ok = false,
    }
    if let Ok(steps) = model.promp().steps(&w, None, 100) {
        for s in steps {
            acc += s.position[0] + s.velocity[6];
        }
    }
    black_box(acc);
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
