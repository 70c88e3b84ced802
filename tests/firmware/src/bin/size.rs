//! Size probe: everything an application needs from mlcur-core (decode in place, gating, expert
//! mean, trajectory steps) and nothing else: no formatting, no panic messages. Its flash size,
//! less the embedded model and less the empty runtime (`bin/baseline.rs`), is the code size the
//! core costs a firmware.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use mlcur_firmware_check::{CONTEXTS, MODEL_FILE, PandaModel};
use static_cell::ConstStaticCell;

/// The model's RAM, handed out once (no `static mut`).
static MODEL: ConstStaticCell<PandaModel> = ConstStaticCell::new(PandaModel::zeroed());

#[entry]
fn main() -> ! {
    let model: &mut PandaModel = MODEL.take();
    let mut ok = model.decode_into(black_box(&MODEL_FILE)).is_ok();
    let mut w = [0.0f32; 140];
    let mut acc = 0.0f32;
    ok &= model.mixture().predict(black_box(&CONTEXTS[0]), &mut w).is_ok();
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
