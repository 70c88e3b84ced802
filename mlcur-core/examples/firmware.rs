//! A controller's loop around `mlcur-core`, for any Cortex-M4F board and for the host.
//!
//! - The model file sits in flash (`include_bytes!`) and is decoded once into RAM that a
//!   [`ConstStaticCell`] hands out: no `static mut`, no `unsafe`, no heap.
//! - Each new task (a context: three obstacle positions and the goal, in metres) picks the
//!   component whose whole movement keeps the joint limits, before the robot moves.
//! - Each control tick plays one state of that movement to the joints.
//! - Every error is handled: a file that does not decode stops the controller, a context the
//!   model cannot serve keeps the robot still, an actuator fault aborts the movement.
//!
//! The board plugs in through [`Board`]: its timer ([`Board::wait_tick`]), its actuators
//! ([`Board::command`], [`Board::hold`]) and its source of tasks ([`Board::next_task`]).
//!
//! Firmware: `cargo build -p mlcur-core --example firmware --target thumbv7em-none-eabihf
//! --release` with `-C link-arg=-Tlink.x` and this folder's `memory.x` on the linker's search
//! path (see the test command). Host: `cargo run -p mlcur-core --example firmware` plays the
//! same loop against a simulated board and checks every command it receives.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

use mlcur_core::panda::{self, CONTEXT, JOINTS, WEIGHTS};
use mlcur_core::promp::steps_at_rate;
use mlcur_core::{DecodeError, InputError, JointLimits, LimitsError, Rule, State};
use static_cell::ConstStaticCell;

/// The Panda model as the controller holds it: f32, 12 components, no expert covariances.
type Model = panda::Model<f32, { panda::COMPONENTS }>;

/// The model file, linked into flash.
static MODEL_FILE: &[u8] = include_bytes!("panda.mlcur");

/// RAM for the decoded model, taken once at start: `zeroed` is `const`, so the cell is in
/// `.bss`-like storage from the start and nothing of the model's size passes through the stack.
static MODEL: ConstStaticCell<Model> = ConstStaticCell::new(Model::zeroed());

/// Control rate of the joint controllers (Hz).
const RATE_HZ: f64 = 50.0;

/// What a board provides; a HAL's timer and motor drivers implement it.
pub trait Board {
    /// The actuators' error.
    type Error;
    /// The next task's context (from the task planner or vision), or `None` to stop.
    fn next_task(&mut self) -> Option<[f32; CONTEXT]>;
    /// Blocks until the next control tick: a HAL timer's periodic wait or its interrupt.
    fn wait_tick(&mut self);
    /// Sends one state (positions in rad, velocities in rad/s) to the joint controllers.
    fn command(&mut self, state: &State<f32, JOINTS>) -> Result<(), Self::Error>;
    /// Keeps the joints where they are: nothing safe to play.
    fn hold(&mut self);
    /// What happened, for the board's log (a UART, RTT, defmt).
    fn report(&mut self, event: Event);
}

/// What the controller tells the board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The task outside the contexts the model was trained on: refused, not extrapolated.
    OutOfRange,
    /// No component's movement keeps the limits (or the context was not finite).
    Refused(InputError),
    /// A movement started: the component, and the control steps it takes.
    Moving {
        /// The component played.
        component: usize,
        /// Control steps of the movement.
        steps: usize,
    },
    /// The movement ended at its last step.
    Done,
}

/// Why the controller stopped.
#[derive(Debug)]
pub enum Fault<E> {
    /// The controller was started twice: the model's RAM is already in use.
    AlreadyRunning,
    /// The model file does not decode into this model type.
    Model(DecodeError),
    /// The joint limits are not valid.
    Limits(LimitsError),
    /// The model holds no movement duration, and the controller needs one.
    NoDuration,
    /// An actuator refused a command.
    Actuator(E),
}

/// Decodes the model, then serves tasks until the board has none.
pub fn run<B: Board>(board: &mut B) -> Result<(), Fault<B::Error>> {
    let model = MODEL.try_take().ok_or(Fault::AlreadyRunning)?;
    model.decode_into(MODEL_FILE).map_err(Fault::Model)?;
    let limits: JointLimits<f32, JOINTS> = panda::limits().map_err(Fault::Limits)?;
    let duration = model.promp().duration().ok_or(Fault::NoDuration)?;
    let steps = steps_at_rate(f64::from(duration), RATE_HZ);

    let mut weights = [0.0f32; WEIGHTS];
    while let Some(context) = board.next_task() {
        // New task: the whole movement is checked before the first tick.
        if !model.mixture().in_training_range(&context) {
            board.hold();
            board.report(Event::OutOfRange);
            continue;
        }
        let chosen = model.weights_within_limits(
            &context,
            Rule::HighestPeak,
            None,
            steps,
            &limits,
            &mut weights,
        );
        let component = match chosen {
            Ok(component) => component,
            Err(e) => {
                board.hold();
                board.report(Event::Refused(e));
                continue;
            }
        };
        // The same weights and duration passed the check, so playback cannot fail here; the
        // error is still handled rather than unwrapped.
        let movement = match model.promp().steps(&weights, None, steps) {
            Ok(movement) => movement,
            Err(e) => {
                board.hold();
                board.report(Event::Refused(e));
                continue;
            }
        };
        board.report(Event::Moving { component, steps });
        // Control ticks: one state per tick, fixed work per step.
        for state in movement {
            board.wait_tick();
            if let Err(e) = board.command(&state) {
                board.hold();
                return Err(Fault::Actuator(e));
            }
        }
        board.report(Event::Done);
    }
    Ok(())
}

/// A Cortex-M board. Replace the marked parts with your HAL's.
#[cfg(target_os = "none")]
mod board {
    use cortex_m::delay::Delay;
    use cortex_m_rt::entry;
    use panic_halt as _;

    use super::*;

    /// Core clock of the board (Hz): the HAL's clock configuration gives it.
    const CORE_HZ: u32 = 168_000_000;

    struct Controller {
        delay: Delay,
    }

    impl Board for Controller {
        type Error = ();

        fn next_task(&mut self) -> Option<[f32; CONTEXT]> {
            // HAL: read the next context from the planner's link (UART, CAN, shared memory).
            Some([0.09, -0.09, -0.01, 0.04])
        }

        fn wait_tick(&mut self) {
            // HAL: a periodic timer at RATE_HZ; SysTick stands in here, as every Cortex-M has it.
            self.delay.delay_us(1_000_000 / RATE_HZ as u32);
        }

        fn command(&mut self, state: &State<f32, JOINTS>) -> Result<(), ()> {
            // HAL: send the set points to the joint drivers (EtherCAT, CAN, PWM) here.
            core::hint::black_box(state);
            Ok(())
        }

        fn hold(&mut self) {
            // HAL: command the current positions with zero velocity.
        }

        fn report(&mut self, event: Event) {
            // HAL: log it (with the `defmt` feature, `defmt::info!` formats the core's errors).
            core::hint::black_box(event);
        }
    }

    #[entry]
    fn main() -> ! {
        let Some(cp) = cortex_m::Peripherals::take() else {
            loop {
                cortex_m::asm::wfi();
            }
        };
        let mut board = Controller { delay: Delay::new(cp.SYST, CORE_HZ) };
        // A fault leaves the robot held; the firmware then waits for a reset.
        if run(&mut board).is_err() {
            board.hold();
        }
        loop {
            cortex_m::asm::wfi();
        }
    }
}

/// The host: a simulated board that checks every command against the limits and the model's
/// timing, for a few tasks inside the trained range and one outside it.
#[cfg(not(target_os = "none"))]
fn main() -> std::process::ExitCode {
    use std::process::ExitCode;

    struct Simulated {
        tasks: std::vec::IntoIter<[f32; CONTEXT]>,
        limits: JointLimits<f32, JOINTS>,
        ticks: usize,
        commands: usize,
        broken: usize,
        events: Vec<Event>,
    }

    impl Board for Simulated {
        type Error = core::convert::Infallible;
        fn next_task(&mut self) -> Option<[f32; CONTEXT]> {
            self.tasks.next()
        }
        fn wait_tick(&mut self) {
            self.ticks += 1;
        }
        fn command(&mut self, state: &State<f32, JOINTS>) -> Result<(), Self::Error> {
            self.commands += 1;
            self.broken += usize::from(self.limits.first_broken(state).is_some());
            Ok(())
        }
        fn hold(&mut self) {}
        fn report(&mut self, event: Event) {
            println!("{event:?}");
            self.events.push(event);
        }
    }

    let Ok(limits) = panda::limits() else {
        eprintln!("the Panda's limits are not valid");
        return ExitCode::FAILURE;
    };
    let tasks = vec![
        [0.092, -0.089, -0.013, 0.044],
        [0.103, -0.038, -0.016, -0.091],
        [0.072, -0.011, 0.078, -0.082],
        // Far outside the obstacles' range: refused, the robot holds.
        [0.5, 0.0, 0.0, 0.0],
    ];
    let mut board = Simulated {
        tasks: tasks.into_iter(),
        limits,
        ticks: 0,
        commands: 0,
        broken: 0,
        events: Vec::new(),
    };
    if let Err(fault) = run(&mut board) {
        eprintln!("controller stopped: {fault:?}");
        return ExitCode::FAILURE;
    }
    let moved = board.events.iter().filter(|e| matches!(e, Event::Moving { .. })).count();
    let planned: usize = board
        .events
        .iter()
        .map(|e| if let Event::Moving { steps, .. } = e { *steps } else { 0 })
        .sum();
    println!(
        "{moved} movements, {} commands over {} ticks, {} outside the limits",
        board.commands, board.ticks, board.broken
    );
    let refused_last = board.events.last() == Some(&Event::OutOfRange);
    if moved == 3
        && board.commands == planned
        && board.ticks == planned
        && board.broken == 0
        && refused_last
    {
        ExitCode::SUCCESS
    } else {
        eprintln!("unexpected: {:?}", board.events);
        ExitCode::FAILURE
    }
}
