//! airloop controller board firmware (issue 11, docs/hardware.md).
//!
//! The phase machine of `airloop-control` behind the `airloop-wire` protocol on UART0 of an
//! MPS2-AN386 (Cortex-M4F, as `qemu-system-arm -M mps2-an386` emulates it):
//! - a [`Configure`](wire::Configure) builds the controller (the board's reply is a Status);
//! - each [`Sample`](wire::Sample) runs one `update` and is answered by a Commands frame and
//!   a Status frame (phase, cycles, stall, bad frames, fail-safes, flags, `update` cost);
//! - bad frames are dropped and counted, never acted on;
//! - when no valid host frame arrives for the configured heartbeat timeout (board time,
//!   SysTick), every valve is closed and the pump stopped (fail-safe) until the host is back,
//!   and a Commands frame with everything off and a Status with `FAILSAFE` say so.
//!
//! Board time: SysTick at the 25 MHz system clock, one interrupt per ms. The `update` cost in
//! Status is in those ticks; under `qemu -icount shift=0` (1 ns per instruction) one tick is
//! 40 instructions.
#![no_std]
#![no_main]

extern crate alloc;

use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicU32, Ordering};

use airloop_control::{Commands, Controller, PhaseController};
use airloop_wire::{self as wire, Message, flags};
use cortex_m::peripheral::{NVIC, SYST, syst::SystClkSource};
use cortex_m_rt::{entry, exception};
use embedded_alloc::LlffHeap as Heap;

/// MPS2 FPGA system clock, Hz (the SysTick's processor clock source).
const SYSCLK_HZ: u32 = 25_000_000;
const TICKS_PER_MS: u32 = SYSCLK_HZ / 1000;
/// Heap for the controller's phase list and command vector (built once, at configure).
const HEAP_BYTES: usize = 16 * 1024;

#[global_allocator]
static HEAP: Heap = Heap::empty();

static MILLIS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    MILLIS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks from the counter value `start` to `end`, for a span shorter than one
/// reload period (1 ms, 25 000 ticks: an `update` is a few thousand instructions). The down
/// counter alone is used, not the millisecond count: qemu reloads the counter before its
/// interrupt has run, so the two can disagree for a moment.
fn ticks_between(start: u32, end: u32) -> u32 {
    if end <= start {
        start - end
    } else {
        start + TICKS_PER_MS - end
    }
}

/// Interrupt 0 of the MPS2: UART0 receive.
#[derive(Clone, Copy)]
struct Uart0Rx;

// SAFETY: 0 is the UART0 RX line of the MPS2-AN385/AN386 NVIC.
unsafe impl cortex_m::interrupt::InterruptNumber for Uart0Rx {
    fn number(self) -> u16 {
        0
    }
}

/// UART0 RX (the only interrupt enabled): it only wakes the main loop from `wfi`.
#[exception]
unsafe fn DefaultHandler(_irqn: i16) {
    Uart::clear_rx_interrupt();
}

/// The CMSDK APB UART0 of the MPS2 at 0x4000_4000.
struct Uart;

impl Uart {
    const BASE: usize = 0x4000_4000;
    const DATA: *mut u32 = Self::BASE as *mut u32;
    const STATE: *mut u32 = (Self::BASE + 0x04) as *mut u32;
    const CTRL: *mut u32 = (Self::BASE + 0x08) as *mut u32;
    const INTCLEAR: *mut u32 = (Self::BASE + 0x0C) as *mut u32;
    const BAUDDIV: *mut u32 = (Self::BASE + 0x10) as *mut u32;
    const TX_FULL: u32 = 1;
    const RX_FULL: u32 = 2;

    fn init() -> Self {
        // SAFETY: the UART's registers, used by this one owner.
        unsafe {
            // 25 MHz / 217 ≈ 115 200 baud on a real MPS2 (qemu ignores the rate, not a divider < 16).
            Self::BAUDDIV.write_volatile(217);
            // TX and RX enabled (bits 0, 1), RX interrupt (bit 3) to wake from `wfi`.
            Self::CTRL.write_volatile(0b1011);
        }
        Uart
    }

    fn clear_rx_interrupt() {
        // SAFETY: a write-one-to-clear register, harmless from any context.
        unsafe { Self::INTCLEAR.write_volatile(2) }
    }

    fn rx_ready(&self) -> bool {
        // SAFETY: as in `init`.
        unsafe { Self::STATE.read_volatile() & Self::RX_FULL != 0 }
    }

    fn read(&mut self) -> Option<u8> {
        // SAFETY: as in `init`.
        unsafe { (Self::STATE.read_volatile() & Self::RX_FULL != 0).then(|| Self::DATA.read_volatile() as u8) }
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            // SAFETY: as in `init`.
            unsafe {
                while Self::STATE.read_volatile() & Self::TX_FULL != 0 {}
                Self::DATA.write_volatile(b as u32);
            }
        }
    }
}

/// The valve and pump outputs. On a real board these are the GPIO lines of the valve
/// drivers; here they are kept for the frames that report them.
fn drive(_valves: u16, _pump: bool) {}

struct Board {
    uart: Uart,
    dec: wire::Decoder,
    ctl: Option<PhaseController>,
    cmd: Commands,
    n_sensors: usize,
    timeout_ms: u32,
    last_rx_ms: u32,
    last_seq: u32,
    failsafe: bool,
    failsafes: u32,
    /// Frames that decoded but are not for a board (a Commands or Status from the host).
    misdirected: u32,
    flags: u8,
    update_max_ticks: u32,
}

impl Board {
    fn send(&mut self, msg: &Message) {
        let mut out = [0u8; wire::MAX_FRAME];
        if let Some(n) = wire::encode(msg, &mut out) {
            self.uart.write(&out[..n]);
        }
    }

    fn send_commands(&mut self) {
        let valves = wire::valve_mask(&self.cmd.valves);
        drive(valves, self.cmd.pump);
        let c = wire::Commands {
            seq: self.last_seq,
            valves,
            pump: self.cmd.pump,
        };
        self.send(&Message::Commands(c));
    }

    fn send_status(&mut self) {
        let (phase, cycles, cycle_start_s, stall) = match &self.ctl {
            Some(c) => {
                let s = c.status();
                let stall = s.stall.map(|st| (st.phase as u16, st.t_s));
                (s.phase as u16, s.cycles as u32, s.cycle_start_s, stall)
            }
            None => (0, 0, 0.0, None),
        };
        let st = wire::Status {
            seq: self.last_seq,
            phase,
            cycles,
            cycle_start_s,
            stall,
            bad_frames: self.dec.bad_frames().saturating_add(self.misdirected),
            failsafes: self.failsafes,
            flags: self.flags,
            update_max_ticks: self.update_max_ticks,
        };
        self.send(&Message::Status(st));
    }

    fn close_all(&mut self) {
        self.cmd.valves.iter_mut().for_each(|v| *v = false);
        self.cmd.pump = false;
    }

    /// A valid host frame: the host is alive.
    fn feed(&mut self) {
        self.last_rx_ms = MILLIS.load(Ordering::Relaxed);
        self.failsafe = false;
        self.flags &= !flags::FAILSAFE;
    }

    fn on_message(&mut self, msg: Message) {
        match msg {
            Message::Configure(cfg) => {
                self.feed();
                match cfg.controller() {
                    Ok(ctl) => {
                        self.cmd = ctl.commands();
                        self.n_sensors = cfg.n_sensors as usize;
                        self.timeout_ms = cfg.heartbeat_timeout_ms;
                        self.ctl = Some(ctl);
                        self.flags = 0;
                        self.update_max_ticks = 0;
                    }
                    Err(_) => {
                        self.ctl = None;
                        self.cmd = Commands::new(wire::MAX_VALVES);
                        self.flags = flags::UNCONFIGURED | flags::CONFIG_REFUSED;
                    }
                }
                self.send_status();
            }
            Message::Sample(s) => {
                self.feed();
                self.last_seq = s.seq;
                let Some(ctl) = self.ctl.as_mut() else {
                    self.close_all();
                    self.send_commands();
                    self.send_status();
                    return;
                };
                if s.n as usize != self.n_sensors || !s.in_range() {
                    self.flags |= flags::BAD_SAMPLE;
                    self.close_all();
                } else {
                    self.flags &= !flags::BAD_SAMPLE;
                    let t0 = SYST::get_current();
                    ctl.update(s.t_s, s.pressures(), &mut self.cmd);
                    let dt = ticks_between(t0, SYST::get_current());
                    self.update_max_ticks = self.update_max_ticks.max(dt);
                }
                self.send_commands();
                self.send_status();
            }
            Message::Heartbeat { seq } => {
                self.feed();
                self.last_seq = seq;
                self.send_status();
            }
            Message::Commands(_) | Message::Status(_) => {
                self.misdirected = self.misdirected.saturating_add(1);
            }
        }
    }

    fn watchdog(&mut self) {
        let idle = MILLIS.load(Ordering::Relaxed).wrapping_sub(self.last_rx_ms);
        if self.ctl.is_some() && !self.failsafe && idle > self.timeout_ms {
            self.failsafe = true;
            self.failsafes = self.failsafes.saturating_add(1);
            self.flags |= flags::FAILSAFE;
            self.close_all();
            self.send_commands();
            self.send_status();
        }
    }
}

#[entry]
fn main() -> ! {
    {
        static mut HEAP_MEM: [MaybeUninit<u8>; HEAP_BYTES] = [MaybeUninit::uninit(); HEAP_BYTES];
        // SAFETY: called once, before any allocation; the region is used by the heap only.
        unsafe { HEAP.init(&raw mut HEAP_MEM as usize, HEAP_BYTES) }
    }
    let mut cp = cortex_m::Peripherals::take().unwrap();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(TICKS_PER_MS - 1);
    cp.SYST.clear_current();
    cp.SYST.enable_interrupt();
    cp.SYST.enable_counter();

    let mut board = Board {
        uart: Uart::init(),
        dec: wire::Decoder::new(),
        ctl: None,
        cmd: Commands::new(wire::MAX_VALVES),
        n_sensors: 0,
        timeout_ms: u32::MAX,
        last_rx_ms: 0,
        last_seq: 0,
        failsafe: false,
        failsafes: 0,
        misdirected: 0,
        flags: flags::UNCONFIGURED,
        update_max_ticks: 0,
    };
    drive(0, false);
    // SAFETY: the handler only clears the UART's interrupt; no critical section depends on
    // it being masked.
    unsafe { NVIC::unmask(Uart0Rx) };
    loop {
        // Sleep until a byte or the next millisecond; with interrupts masked around the check,
        // a byte arriving just before `wfi` still wakes it (the pending interrupt does).
        cortex_m::interrupt::disable();
        if !board.uart.rx_ready() {
            cortex_m::asm::wfi();
        }
        // SAFETY: re-enables what was disabled above.
        unsafe { cortex_m::interrupt::enable() };
        while let Some(b) = board.uart.read() {
            if let Some(Ok(msg)) = board.dec.push(b) {
                board.on_message(msg);
            }
        }
        board.watchdog();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    // Whatever went wrong, the valves close and the pump stops.
    drive(0, false);
    loop {
        cortex_m::asm::wfi();
    }
}
