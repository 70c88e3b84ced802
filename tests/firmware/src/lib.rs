//! Shared pieces of the firmware checks: the embedded model, the test contexts, and the
//! instruments (SysTick instruction counts under QEMU `-icount shift=0`, stack painting).
#![no_std]

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use mlcur_core::panda::JOINTS;
use mlcur_core::{Chain, Cylinder, GeometryError};

#[rustfmt::skip]
pub mod panda;

/// The Franka Panda model shape with f32 and no expert covariance, as a controller holds it.
pub type PandaModel = mlcur_core::panda::Model<f32, { mlcur_core::panda::COMPONENTS }>;

/// The Panda's chain over the generated parts.
pub fn chain() -> Result<Chain<'static, f32, JOINTS, { panda::SOLIDS }>, GeometryError> {
    Chain::new(
        panda::BASE,
        panda::JOINT_POSES,
        panda::SOLID_PARTS,
        &panda::VERTICES,
        JOINTS,
        panda::TOOL,
    )
}

/// The obstacles of `context` as the check sees them: grown by the task's safety distance.
pub fn obstacles(context: &[f32; 4]) -> Result<[Cylinder<f32>; 3], GeometryError> {
    mlcur_core::panda::obstacles(context, mlcur_core::panda::SAFETY)
}

const MODEL_LEN: usize = include_bytes!("../../../models/panda-synthetic-f32.mlcur").len();

/// The model file, in its own section so its size can be told apart from the code's.
#[unsafe(link_section = ".rodata.mlcur_model")]
pub static MODEL_FILE: [u8; MODEL_LEN] =
    *include_bytes!("../../../models/panda-synthetic-f32.mlcur");

const SHIPPED_LEN: usize = include_bytes!("../../../models/panda-obstacles.mlcur").len();

/// The shipped Panda model (trained on the MuJoCo demonstrations), for the collision check.
#[unsafe(link_section = ".rodata.mlcur_model")]
pub static SHIPPED_MODEL_FILE: [u8; SHIPPED_LEN] =
    *include_bytes!("../../../models/panda-obstacles.mlcur");

/// Contexts of the Panda task (test contexts of data seed 0) at which the collision check runs:
/// the first choice passes at 0 to 2, the check falls back at 10, 14, 22 and 39, and refuses at
/// 17 and 23.
pub const TASK_CONTEXTS: [[f32; 4]; 9] = [
    [0.09218428, -0.08883921, -0.013158798, 0.043799285],
    [0.1032968, -0.037676036, -0.016257076, -0.090801775],
    [0.071920276, -0.0107428245, 0.07820129, -0.08243255],
    [-0.040084433, 0.10934577, 0.095307596, 0.019749599],
    [0.02331924, 0.11580228, -0.0029194718, -0.023232017],
    [-0.11929915, 0.06434867, 0.10449986, 0.079998374],
    [0.11998096, -0.0696322, 0.09782198, -0.08760495],
    [0.11559447, -0.08843622, 0.015936855, 0.13243653],
    [0.10489058, -0.08756768, -0.00085107447, 0.02195717],
];

/// Control steps of a Panda movement at 50 Hz over the shipped model's duration (both ends).
pub fn task_steps(model: &PandaModel) -> usize {
    mlcur_core::promp::steps_at_rate(f64::from(model.promp().duration().unwrap_or(1.0)), 50.0)
}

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

const TABLE_TENNIS_K20_LEN: usize = include_bytes!("../../../models/table-tennis-k20.mlcur").len();

/// The shipped table tennis model with 20 components.
#[unsafe(link_section = ".rodata.mlcur_model")]
pub static TABLE_TENNIS_K20: [u8; TABLE_TENNIS_K20_LEN] =
    *include_bytes!("../../../models/table-tennis-k20.mlcur");

const TABLE_TENNIS_K60_LEN: usize = include_bytes!("../../../models/table-tennis-k60.mlcur").len();

/// The shipped table tennis model with 60 components.
#[unsafe(link_section = ".rodata.mlcur_model")]
pub static TABLE_TENNIS_K60: [u8; TABLE_TENNIS_K60_LEN] =
    *include_bytes!("../../../models/table-tennis-k60.mlcur");

/// Table tennis contexts (ball launch x, y; target x, y) the check evaluates: inside the
/// task's range, and the last one outside it.
pub const TABLE_TENNIS_CONTEXTS: [[f32; 4]; 4] = [
    [-0.6, 0.3, -0.6, 0.0],
    [-0.4, -0.2, -0.8, 0.4],
    [-0.9, 0.5, -0.3, -0.5],
    [-3.0, 2.0, 1.0, 0.0],
];

/// Control steps of a table tennis reference at the environment's 125 Hz control rate over
/// the model's duration (both ends).
pub fn table_tennis_steps<const K: usize>(
    model: &mlcur_core::table_tennis::Model<f32, K>,
) -> usize {
    mlcur_core::promp::steps_at_rate(f64::from(model.promp().duration().unwrap_or(0.0)), 125.0)
}
