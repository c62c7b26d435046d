//! The firmware's inference path (files -> graphs -> embeddings -> neighbours -> poses), linked
//! for `riscv32imac-unknown-none-elf`. It is built, not run: the inputs pass through
//! `black_box` and every fix is written to a volatile sink, so the compiler can neither fold
//! the work away nor drop it, and the ELF holds the whole path (see README: the check).
#![no_std]
#![no_main]

use core::fmt::{self, Write};
use core::hint::black_box;
use core::panic::PanicInfo;
use core::ptr::addr_of_mut;

use floor_embedded_app::{Inputs, Work, write_fix};

static WEIGHTS: &[u8] = include_bytes!("../../data/weights.fgcn");
static MAP: &[u8] = include_bytes!("../../data/map.fmap");
static FRAMES: &[u8] = include_bytes!("../../data/frames.fqry");

static mut WORK: Work = Work::new();
static mut SINK: u8 = 0;

/// Every byte written goes to one volatile location: a console stand-in the optimiser must
/// keep.
struct Sink;

impl Write for Sink {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for &b in s.as_bytes() {
            // SAFETY: a byte-sized static that only this single-threaded program writes.
            unsafe { core::ptr::write_volatile(addr_of_mut!(SINK), b) };
        }
        Ok(())
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    // SAFETY: `_start` runs once and is the only code that names `WORK`.
    let work: &mut Work = unsafe { &mut *addr_of_mut!(WORK) };
    let inputs = Inputs::new(black_box(WEIGHTS), black_box(MAP), black_box(FRAMES));
    if let Ok(inputs) = inputs {
        for i in 0..inputs.frames.len() {
            let fix = inputs.locate(i, work);
            let _ = write_fix(&mut Sink, i, &fix);
        }
    }
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
