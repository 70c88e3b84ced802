//! Size probe of the recommended path: what `bin/size.rs` links, with the component chosen by the
//! highest-peak rule behind the joint-limits guard instead of the most likely one. Its flash, less
//! the embedded model and the empty runtime, is the code that path costs a firmware.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use mlcur_core::{JointLimits, Rule};
use mlcur_firmware_check::{CONTEXTS, GUARD_STEPS, MODEL_FILE, PandaModel};
use static_cell::ConstStaticCell;

/// The model's RAM, handed out once (no `static mut`).
static MODEL: ConstStaticCell<PandaModel> = ConstStaticCell::new(PandaModel::zeroed());

#[entry]
fn main() -> ! {
    let model: &mut PandaModel = MODEL.take();
    let mut ok = model.decode_into(black_box(&MODEL_FILE)).is_ok();
    let mut w = [0.0f32; 140];
    let mut acc = 0.0f32;
    match JointLimits::new(black_box([-2.8; 7]), black_box([2.8; 7]), black_box([2.1; 7])) {
        Ok(limits) => {
            let ctx = black_box(&CONTEXTS[0]);
            let rule = Rule::HighestPeak;
            ok &=
                model.weights_within_limits(ctx, rule, None, GUARD_STEPS, &limits, &mut w).is_ok();
        }
        Err(_) => ok = false,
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
