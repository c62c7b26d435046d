//! Localizes the embedded query frames against the embedded map on a Cortex-M7 and prints
//! the fixes over semihosting, then exits QEMU with status 0 if every frame was placed.
//!
//! Also printed: instructions per fix, from SysTick under `qemu -icount shift=0` (one
//! instruction = 1 ns of virtual time, SysTick runs at the an500's 25 MHz system clock), with a
//! calibration loop of a known instruction count; and the peak stack use, from the pattern
//! that cortex-m-rt's `paint-stack` leaves in unused stack.
#![no_std]
#![no_main]

use core::fmt::Write;
use core::panic::PanicInfo;
use core::ptr::addr_of_mut;
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::{debug, hio};
use floor_embedded_app::Status;
use floor_embedded_app::print::{field, hex32, uint};
use floor_embedded_app::{Inputs, Work, memory_sizes, write_fix, write_truth};

static WEIGHTS: &[u8] = include_bytes!("../../data/weights.fgcn");
static MAP: &[u8] = include_bytes!("../../data/map.fmap");
static FRAMES: &[u8] = include_bytes!("../../data/frames.fqry");

/// The inference path's working memory, in `.bss` (`Work::new` is `const` and all zero
/// bytes): the linker refuses a layout it does not fit, where a stack overflow would go
/// unnoticed (the M7 has no stack limit register).
static mut WORK: Work = Work::new();

const RELOAD: u32 = 0x00ff_ffff;
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks since it was started, wraps included.
fn ticks() -> u64 {
    loop {
        let before = WRAPS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        if WRAPS.load(Ordering::Relaxed) == before {
            return u64::from(before) * (u64::from(RELOAD) + 1) + u64::from(RELOAD - current);
        }
    }
}

/// Runs `2 * n` instructions (`subs`, `bne`) and returns the ticks they took.
fn calibrate(n: u32) -> u64 {
    let start = ticks();
    // SAFETY: a countdown loop on a scratch register; no memory, stack or flags outlive it.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
    ticks() - start
}

const PAINT: u32 = 0xcccc_cccc;

unsafe extern "C" {
    static _stack_end: u32;
    static _stack_start: u32;
}

/// The lowest and one past the highest address of the stack (it grows down from the top).
fn stack_bounds() -> (usize, usize) {
    (
        &raw const _stack_end as usize,
        &raw const _stack_start as usize,
    )
}

/// Paints the unused stack below the current frame again, so that [`peak_stack`] measures
/// from here on.
#[inline(never)]
fn repaint() {
    let (end, _) = stack_bounds();
    let below = cortex_m::register::msp::read() as usize - 256;
    let mut at = end;
    while at < below {
        // SAFETY: `at` is word-aligned and between the linker's `_stack_end` and 256 bytes
        // below the live stack pointer: stack memory no live frame uses.
        unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
        at += 4;
    }
}

/// Bytes of stack that were written since the last paint (cortex-m-rt's, or [`repaint`]).
fn peak_stack() -> usize {
    let (end, start) = stack_bounds();
    let mut at = end;
    while at < start {
        // SAFETY: `at` is word-aligned and between the linker's `_stack_end` and
        // `_stack_start`, RAM that this program owns; reading it has no side effects.
        let word = unsafe { core::ptr::read_volatile(at as *const u32) };
        if word != PAINT {
            break;
        }
        at += 4;
    }
    start - at
}

#[entry]
fn main() -> ! {
    let mut out = hio::hstdout().unwrap_or_else(|()| halt());
    let Some(mut core) = cortex_m::Peripherals::take() else {
        halt()
    };
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(RELOAD);
    core.SYST.clear_current();
    core.SYST.enable_interrupt();
    core.SYST.enable_counter();

    // SAFETY: `main` runs once and is the only code that names `WORK`; no interrupt touches
    // it, so this is the one and only reference.
    let work: &mut Work = unsafe { &mut *addr_of_mut!(WORK) };

    // Everything before the frames (the reset handler) is one peak; the frames are measured
    // apart from it.
    let init_peak = peak_stack();
    repaint();

    let inputs = match Inputs::new(WEIGHTS, MAP, FRAMES) {
        Ok(inputs) => inputs,
        Err(e) => {
            let _ = out.write_str("refused: ");
            let _ = out.write_str(e.name());
            let _ = out.write_str("\n");
            exit(false)
        }
    };
    const CALIBRATION: u32 = 1_000_000;
    let calibration = calibrate(CALIBRATION);
    let _ = out.write_str("calibration");
    let _ = field(&mut out, "insns", 2 * u64::from(CALIBRATION));
    let _ = field(&mut out, "ticks", calibration);
    let _ = out.write_str("\n");
    let mut all_ok = true;
    for i in 0..inputs.frames.len() {
        let _ = write_truth(&mut out, &inputs.frames, i);
        let start = ticks();
        let fix = inputs.locate(i, work);
        let spent = ticks() - start;
        all_ok &= matches!(&fix, Ok(f) if f.status == Status::Ok);
        let _ = write_fix(&mut out, i, &fix);
        let _ = out.write_str("cost ");
        let _ = uint(&mut out, i as u64);
        let _ = field(&mut out, "ticks", spent);
        let _ = out.write_str("\n");
    }
    let _ = out.write_str("stack");
    let _ = field(&mut out, "localize_peak", peak_stack() as u64);
    let _ = out.write_str("\nmemory");
    for (name, bytes) in memory_sizes() {
        let _ = field(&mut out, name, bytes as u64);
    }
    let _ = field(&mut out, "init_peak_stack", init_peak as u64);
    let _ = out.write_str("\n");
    exit(all_ok)
}

fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    halt()
}

fn halt() -> ! {
    loop {
        cortex_m::asm::bkpt();
    }
}

/// A fault (a stack that ran out of RAM, a bad access) ends the run with a message and a
/// failure status, not with a silent loop that only the timeout would end.
#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    if let Ok(mut out) = hio::hstderr() {
        let _ = out.write_str("hard fault at pc=");
        let _ = hex32(&mut out, frame.pc());
        let _ = out.write_str("\n");
    }
    exit(false)
}

/// A panic prints where it happened, not its message: formatting the message would link
/// `core::fmt`'s machinery, the largest part of the firmware's code besides the path itself.
#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    if let Ok(mut out) = hio::hstderr() {
        let _ = out.write_str("panic at ");
        if let Some(at) = info.location() {
            let _ = out.write_str(at.file());
            let _ = out.write_str(":");
            let _ = uint(&mut out, u64::from(at.line()));
        }
        let _ = out.write_str("\n");
    }
    exit(false)
}
