//! Shared pieces of the firmware checks: the embedded model, the test contexts, and the
//! instruments (SysTick instruction counts under QEMU `-icount shift=0`, stack painting).
#![no_std]

use cortex_m::peripheral::{SYST, syst::SystClkSource};

/// The Franka Panda model shape with f32 and no expert covariance, as a controller holds it.
pub type PandaModel = mlcur_core::ProMpModel<f32, 12, 4, 5, 7, 20, 140, 0>;

const MODEL_LEN: usize = include_bytes!("../../../models/panda-synthetic-f32.mlcur").len();

/// The model file, in its own section so its size can be told apart from the code's.
#[unsafe(link_section = ".rodata.mlcur_model")]
pub static MODEL_FILE: [u8; MODEL_LEN] =
    *include_bytes!("../../../models/panda-synthetic-f32.mlcur");

/// Contexts the check evaluates (printed, so the host test evaluates the same ones). The last
/// is far outside the training range.
pub const CONTEXTS: [[f32; 4]; 4] =
    [[0.3, 0.6, 0.5, 0.4], [0.9, 0.1, 0.2, 0.7], [0.5, 0.5, 0.5, 0.5], [3.0, -2.0, 7.5, 0.0]];

/// Trajectory steps printed per context.
pub const STEPS: usize = 25;

/// Steps of the trajectory the limits guard checks per component.
pub const GUARD_STEPS: usize = 200;

/// Joint limits for the guard check: tight enough that the synthetic model's highest-peak
/// component breaks them at the first three contexts (so the guard falls back) and every
/// component does at the far context (so it refuses).
pub fn guard_limits() -> mlcur_core::JointLimits<f32, 7> {
    mlcur_core::JointLimits::new([-1.2; 7], [1.2; 7], [0.42; 7]).expect("valid limits")
}

/// Instructions per SysTick tick under `-icount shift=0` on mps2-an386 (1 insn/ns, 25 MHz tick).
pub const INSTRUCTIONS_PER_TICK: u32 = 40;

/// Starts SysTick free-running from the core clock.
pub fn start_counter(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

/// SysTick ticks elapsed since `start` (it counts down, 24 bits).
pub fn ticks_since(start: u32) -> u32 {
    start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
}

unsafe extern "C" {
    static _stack_end: u32;
}

const PAINT: u32 = 0xDEAD_C0DE;

/// Fills the free stack below the caller (minus a margin for this function) with a pattern.
/// Returns the stack pointer of the caller's frame, the reference for [`stack_used`].
#[inline(never)]
pub fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = (&raw const _stack_end) as usize;
    let mut p = bottom;
    while p + 4 <= sp - 64 {
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    sp
}

/// Peak stack used below `sp` since [`paint_stack`] returned `sp`.
#[inline(never)]
pub fn stack_used(sp: usize) -> usize {
    let bottom = (&raw const _stack_end) as usize;
    let mut p = bottom;
    while p < sp && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    sp - p
}
