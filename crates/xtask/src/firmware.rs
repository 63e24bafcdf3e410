//! The firmware suite's checks of the linked boards (issue 11, docs/hardware.md): each
//! image against its memory.x and its part, the flash image for drag-and-drop, the pin table
//! of the docs against the board source, and the Nucleo build under qemu's STM32F405.

use std::path::Path;
use std::process::Command;

use super::{root, target_dir};

/// Every board's linked image checked and its sizes printed (and a .bin written for the
/// flashed ones), then the docs' pin table against the Nucleo source. `out`: the firmware's
/// release directory.
pub(super) fn check_boards(out: &Path) -> Result<(), String> {
    for board in &FIRMWARE_BOARDS {
        let elf = out.join(board.bin);
        let image = Elf::read(&elf)?;
        let memory = Memory::read(&root().join(board.memory))?;
        let sizes = check_image(board, &image, &memory).map_err(|e| format!("{}: {e}", elf.display()))?;
        if let Some(llvm) = llvm_size(&elf) {
            // The section attribution is `size`'s (Berkeley); where llvm-size is at hand it
            // must agree, so the numbers printed here mean what `size` would print.
            if llvm != sizes {
                return Err(format!(
                    "{}: text/data/bss {sizes:?} from the section headers, {llvm:?} from llvm-size",
                    elf.display()
                ));
            }
        }
        let (text, data, bss) = sizes;
        println!(
            "firmware {:<34} text {text:>6} B  data {data:>4} B  bss {bss:>6} B  ({:.1} KiB of {} KiB flash, {:.1} KiB of {} KiB RAM)",
            board.bin,
            (text + data) as f64 / 1024.0,
            memory.flash.1 / 1024,
            (data + bss) as f64 / 1024.0,
            memory.ram.1 / 1024
        );
        if board.flashed {
            let bin = elf.with_extension("bin");
            let bytes = image.flash_image(&memory)?;
            std::fs::write(&bin, &bytes).map_err(|e| format!("{}: {e}", bin.display()))?;
            if let Some(theirs) = objcopy_binary(&elf) {
                // Where llvm-objcopy is at hand it must write the same file.
                if theirs != bytes {
                    return Err(format!(
                        "{}: differs from `llvm-objcopy -O binary` ({} B against {} B)",
                        bin.display(),
                        bytes.len(),
                        theirs.len()
                    ));
                }
            }
            println!("  → {} ({} B, for ST-LINK drag-and-drop)", bin.display(), bytes.len());
        }
    }
    check_pin_table()?;
    Ok(())
}

/// The bin that qemu's MPS2 runs (crates/cli/tests/hil.rs), and the Nucleo-F446RE's.
pub(super) const QEMU_BIN: &str = FIRMWARE_BOARDS[0].bin;
pub(super) const NUCLEO_BIN: &str = FIRMWARE_BOARDS[1].bin;

/// A firmware bin and the memory its part has (from the part's datasheet, independent of
/// the memory.x under test).
struct FirmwareBoard {
    bin: &'static str,
    memory: &'static str,
    /// (origin, length) of the part's code memory and SRAM.
    part_flash: (u64, u64),
    part_ram: (u64, u64),
    /// Flashed onto a real part (a .bin is written for it).
    flashed: bool,
}

const FIRMWARE_BOARDS: [FirmwareBoard; 2] = [
    // qemu's MPS2-AN386: 4 MiB SSRAM1 at 0 holds the code, 4 MiB SSRAM2/3 at 0x2000_0000.
    FirmwareBoard {
        bin: "airloop-firmware",
        memory: "firmware/memory/mps2.x",
        part_flash: (0, 4 << 20),
        part_ram: (0x2000_0000, 4 << 20),
        flashed: false,
    },
    // STM32F446RE (datasheet DS10693 §5, memory map): 512 KiB flash at 0x0800_0000, 128 KiB
    // SRAM at 0x2000_0000.
    FirmwareBoard {
        bin: "airloop-firmware-nucleo-f446re",
        memory: "firmware/memory/nucleo-f446re.x",
        part_flash: (0x0800_0000, 512 << 10),
        part_ram: (0x2000_0000, 128 << 10),
        flashed: true,
    },
];

/// RAM left for the stack beyond .data and .bss. Not a measured peak: a floor for what the
/// main loop holds at once (the decoder's and the encoder's 260-byte frames, the controller's
/// `update`, the exception frames), which is a few KiB.
const STACK_FLOOR: u64 = 8 << 10;

/// FLASH and RAM (origin, length) of a cortex-m-rt memory.x.
struct Memory {
    flash: (u64, u64),
    ram: (u64, u64),
}

impl Memory {
    fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    fn parse(text: &str) -> Result<Self, String> {
        let region = |name: &str| -> Result<(u64, u64), String> {
            let line = text
                .lines()
                .find(|l| l.split(':').next().is_some_and(|n| n.trim() == name))
                .ok_or_else(|| format!("no {name} region"))?;
            let field = |key: &str| -> Result<u64, String> {
                let v = line
                    .split(key)
                    .nth(1)
                    .and_then(|r| r.trim_start().strip_prefix('='))
                    .map(|r| r.split(',').next().unwrap_or("").trim())
                    .ok_or_else(|| format!("{name} has no {key}"))?;
                parse_ld_number(v).ok_or_else(|| format!("{name} {key} = '{v}' is not a number"))
            };
            Ok((field("ORIGIN")?, field("LENGTH")?))
        };
        Ok(Memory {
            flash: region("FLASH")?,
            ram: region("RAM")?,
        })
    }
}

/// A linker-script number: decimal or 0x hex, with an optional K or M suffix.
fn parse_ld_number(v: &str) -> Option<u64> {
    let (digits, scale) = match v.as_bytes().last()? {
        b'K' => (&v[..v.len() - 1], 1 << 10),
        b'M' => (&v[..v.len() - 1], 1 << 20),
        _ => (v, 1),
    };
    let n = match digits.strip_prefix("0x").or_else(|| digits.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(&hex.replace('_', ""), 16).ok()?,
        None => digits.parse().ok()?,
    };
    n.checked_mul(scale)
}

fn within(range: (u64, u64), outer: (u64, u64)) -> bool {
    range.0 >= outer.0 && range.0.saturating_add(range.1) <= outer.0.saturating_add(outer.1)
}

/// The sections and segments of a 32-bit little-endian ELF, as far as the checks need them.
struct Elf {
    bytes: Vec<u8>,
    entry: u64,
    sections: Vec<Section>,
    /// PT_LOAD segments.
    loads: Vec<Segment>,
}

struct Section {
    name: String,
    kind: u32,
    flags: u64,
    addr: u64,
    offset: u64,
    size: u64,
}

struct Segment {
    offset: u64,
    vaddr: u64,
    paddr: u64,
    filesz: u64,
    memsz: u64,
}

const SHT_NOBITS: u32 = 8;
const SHF_WRITE: u64 = 1;
const SHF_ALLOC: u64 = 2;

impl Elf {
    fn read(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(bytes).map_err(|e| format!("{}: {e}", path.display()))
    }

    fn parse(bytes: Vec<u8>) -> Result<Self, String> {
        let u16_at = |o: usize| bytes.get(o..o + 2).map(|b| u16::from_le_bytes([b[0], b[1]]) as u64);
        let u32_at = |o: usize| {
            bytes
                .get(o..o + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
        };
        let short = || "truncated ELF".to_string();
        // ELFCLASS32, ELFDATA2LSB, EM_ARM (40).
        if bytes.get(..6) != Some(b"\x7fELF\x01\x01") || u16_at(18) != Some(40) {
            return Err("not a 32-bit little-endian ARM ELF".into());
        }
        let entry = u32_at(24).ok_or_else(short)?;
        let (phoff, shoff) = (u32_at(28).ok_or_else(short)?, u32_at(32).ok_or_else(short)?);
        let (phentsize, phnum) = (u16_at(42).ok_or_else(short)?, u16_at(44).ok_or_else(short)?);
        let (shentsize, shnum) = (u16_at(46).ok_or_else(short)?, u16_at(48).ok_or_else(short)?);
        let shstrndx = u16_at(50).ok_or_else(short)?;
        let mut loads = Vec::new();
        for i in 0..phnum {
            let o = (phoff + i * phentsize) as usize;
            if u32_at(o) == Some(1) {
                loads.push(Segment {
                    offset: u32_at(o + 4).ok_or_else(short)?,
                    vaddr: u32_at(o + 8).ok_or_else(short)?,
                    paddr: u32_at(o + 12).ok_or_else(short)?,
                    filesz: u32_at(o + 16).ok_or_else(short)?,
                    memsz: u32_at(o + 20).ok_or_else(short)?,
                });
            }
        }
        let header = |i: u64| -> Result<[u64; 6], String> {
            let o = (shoff + i * shentsize) as usize;
            let f = |k: usize| u32_at(o + 4 * k).ok_or_else(short);
            Ok([f(0)?, f(1)?, f(2)?, f(3)?, f(4)?, f(5)?])
        };
        let strtab = header(shstrndx)?[4] as usize;
        let mut sections = Vec::new();
        for i in 0..shnum {
            let [name, kind, flags, addr, offset, size] = header(i)?;
            let start = strtab + name as usize;
            let name_bytes = bytes.get(start..).ok_or_else(short)?;
            let end = name_bytes.iter().position(|&b| b == 0).ok_or_else(short)?;
            sections.push(Section {
                name: String::from_utf8_lossy(&name_bytes[..end]).into_owned(),
                kind: kind as u32,
                flags,
                addr,
                offset,
                size,
            });
        }
        Ok(Elf {
            bytes,
            entry,
            sections,
            loads,
        })
    }

    /// `size`'s (Berkeley) text, data, bss: allocated read-only, allocated writable with
    /// contents, allocated without contents.
    fn sizes(&self) -> (u64, u64, u64) {
        let mut s = (0, 0, 0);
        for sec in self.sections.iter().filter(|s| s.flags & SHF_ALLOC != 0) {
            if sec.kind == SHT_NOBITS {
                s.2 += sec.size;
            } else if sec.flags & SHF_WRITE != 0 {
                s.1 += sec.size;
            } else {
                s.0 += sec.size;
            }
        }
        s
    }

    fn section(&self, name: &str) -> Option<&Section> {
        self.sections.iter().find(|s| s.name == name)
    }

    fn word(&self, offset: u64) -> Option<u64> {
        let o = offset as usize;
        self.bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
    }

    /// What goes into flash, from its origin: every loaded segment's contents at its load
    /// address, gaps zero, as `objcopy -O binary` writes it (a gap's contents are never read).
    fn flash_image(&self, memory: &Memory) -> Result<Vec<u8>, String> {
        let mut image = Vec::new();
        for seg in self.loads.iter().filter(|s| s.filesz > 0) {
            let at = (seg.paddr - memory.flash.0) as usize;
            let end = at + seg.filesz as usize;
            if image.len() < end {
                image.resize(end, 0);
            }
            let src = self
                .bytes
                .get(seg.offset as usize..(seg.offset + seg.filesz) as usize)
                .ok_or("a segment lies outside the file")?;
            image[at..end].copy_from_slice(src);
        }
        Ok(image)
    }
}

/// A board's linked image against its memory.x and its part: the vector table at the start
/// of flash (where the core fetches it at reset), a stack pointer inside RAM, the reset
/// vector and the entry point in flash, every loaded byte inside the part's memory, and
/// room for the stack. Returns (text, data, bss).
fn check_image(board: &FirmwareBoard, elf: &Elf, memory: &Memory) -> Result<(u64, u64, u64), String> {
    let hex = |r: (u64, u64)| format!("0x{:08x}..0x{:08x}", r.0, r.0 + r.1);
    if !within(memory.flash, board.part_flash) || !within(memory.ram, board.part_ram) {
        return Err(format!(
            "{}: FLASH {} / RAM {} is not inside the part's flash {} / RAM {}",
            board.memory,
            hex(memory.flash),
            hex(memory.ram),
            hex(board.part_flash),
            hex(board.part_ram)
        ));
    }
    let vt = elf.section(".vector_table").ok_or("no .vector_table section")?;
    if vt.addr != memory.flash.0 {
        return Err(format!(
            ".vector_table at 0x{:08x}, not at the start of flash 0x{:08x}",
            vt.addr, memory.flash.0
        ));
    }
    let sp = elf.word(vt.offset).ok_or("truncated vector table")?;
    let reset = elf.word(vt.offset + 4).ok_or("truncated vector table")?;
    if !(sp > memory.ram.0 && sp <= memory.ram.0 + memory.ram.1) {
        return Err(format!(
            "initial stack pointer 0x{sp:08x} is not in RAM {}",
            hex(memory.ram)
        ));
    }
    for (what, addr) in [("reset vector", reset), ("entry point", elf.entry)] {
        if addr & 1 == 0 || !within((addr & !1, 2), memory.flash) {
            return Err(format!(
                "{what} 0x{addr:08x} is not a Thumb address in flash {}",
                hex(memory.flash)
            ));
        }
    }
    for seg in &elf.loads {
        if seg.filesz > 0 && !within((seg.paddr, seg.filesz), memory.flash) {
            return Err(format!(
                "a segment loads at 0x{:08x} ({} B), outside flash {}",
                seg.paddr,
                seg.filesz,
                hex(memory.flash)
            ));
        }
        let runs = (seg.vaddr, seg.memsz);
        if seg.memsz > 0 && !within(runs, memory.flash) && !within(runs, memory.ram) {
            return Err(format!(
                "a segment runs at 0x{:08x} ({} B), in neither flash nor RAM",
                seg.vaddr, seg.memsz
            ));
        }
    }
    let (text, data, bss) = elf.sizes();
    if text + data > memory.flash.1 {
        return Err(format!(
            "text + data = {} B do not fit {} B of flash",
            text + data,
            memory.flash.1
        ));
    }
    if data + bss + STACK_FLOOR > memory.ram.1 {
        return Err(format!(
            "data + bss = {} B leave less than {STACK_FLOOR} B of the {} B of RAM for the stack",
            data + bss,
            memory.ram.1
        ));
    }
    Ok((text, data, bss))
}

/// `llvm-objcopy -O binary` of `elf`, when llvm-objcopy is on the PATH (Debian: llvm).
fn objcopy_binary(elf: &Path) -> Option<Vec<u8>> {
    let out = elf.with_extension("objcopy.bin");
    let ok = Command::new("llvm-objcopy")
        .args(["-O", "binary"])
        .arg(elf)
        .arg(&out)
        .status()
        .ok()?
        .success();
    let bytes = ok.then(|| std::fs::read(&out).ok()).flatten();
    let _ = std::fs::remove_file(&out);
    bytes
}

/// `llvm-size -B` of `elf` as (text, data, bss), when llvm-size is on the PATH.
fn llvm_size(elf: &Path) -> Option<(u64, u64, u64)> {
    let out = Command::new("llvm-size").arg("-B").arg(elf).output().ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    let mut n = text.lines().nth(1)?.split_whitespace().map(|w| w.parse::<u64>().ok());
    Some((n.next()??, n.next()??, n.next()??))
}

/// The Nucleo-F446RE's outputs as the firmware drives them, from its source: (output,
/// Arduino pin, MCU pin), e.g. ("valve 0", "D2", "PA10").
fn nucleo_pins(src: &str) -> Result<Vec<(String, String, String)>, String> {
    let pin = |line: &str| -> Option<(String, String)> {
        let args = line.split("Pin::new(").nth(1)?;
        let (port, rest) = args.split_once(',')?;
        let n = rest.split(')').next()?.trim();
        let label = line.split("//").nth(1)?.trim();
        Some((label.to_string(), format!("P{}{n}", port.trim().trim_matches('\''))))
    };
    let mut out = Vec::new();
    let mut lines = src.lines().skip_while(|l| !l.starts_with("const VALVE_PINS"));
    lines.next().ok_or("no `const VALVE_PINS` in the board source")?;
    for line in lines.by_ref().take_while(|l| !l.starts_with("];")) {
        let (label, mcu) = pin(line).ok_or_else(|| format!("unreadable pin line '{line}'"))?;
        out.push((format!("valve {}", out.len()), label, mcu));
    }
    let pump = src
        .lines()
        .find(|l| l.starts_with("const PUMP_PIN"))
        .and_then(pin)
        .ok_or("no readable `const PUMP_PIN` in the board source")?;
    out.push(("pump".into(), pump.0, pump.1));
    Ok(out)
}

/// docs/hardware.md's pin table (rows `| valve 0 | D2 | PA10 | …`) is the one the firmware
/// drives, row for row.
fn check_pin_table() -> Result<(), String> {
    let src_path = "firmware/src/board/nucleo_f446.rs";
    let read = |p: &str| std::fs::read_to_string(root().join(p)).map_err(|e| format!("{p}: {e}"));
    let firmware = nucleo_pins(&read(src_path)?).map_err(|e| format!("{src_path}: {e}"))?;
    let docs = docs_pins(&read("docs/hardware.md")?);
    if docs != firmware {
        return Err(format!(
            "docs/hardware.md's pin table {docs:?} is not the pin map of {src_path} {firmware:?}"
        ));
    }
    println!(
        "pin table of docs/hardware.md = {src_path} ({} outputs)",
        firmware.len()
    );
    Ok(())
}

/// The rows `| valve i | Dk | Pxn |` and `| pump | … |` of a markdown page, in order.
fn docs_pins(md: &str) -> Vec<(String, String, String)> {
    md.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().strip_prefix('|')?.split('|').map(str::trim).collect();
            let first = *cells.first()?;
            if first != "pump" && !first.starts_with("valve ") {
                return None;
            }
            Some((first.to_string(), cells.get(1)?.to_string(), cells.get(2)?.to_string()))
        })
        .collect()
}

/// A JSON number field of `airloop --json` output, by key (the first occurrence).
fn json_number(json: &str, key: &str) -> Option<f64> {
    let rest = json.split(&format!("\"{key}\":")).nth(1)?;
    let end = rest.find([',', '\n', '}']).unwrap_or(rest.len());
    rest[..end].trim().parse().ok()
}

/// The Nucleo build, the ELF that is flashed, run under qemu's netduinoplus2 (an STM32F405:
/// the same USART2 and memory map; its RCC is not emulated, so the clock setup takes the
/// HSI fallback, and GPIO writes go nowhere), its USART2 on a pseudo-terminal, against
/// `airloop hil --port` for 3 s: the same cycles as `airloop run`, no bad frame.
pub(super) fn nucleo_under_qemu(elf: &Path) -> Result<(), String> {
    use std::io::BufRead;
    let airloop = target_dir().join("release/airloop");
    let mut qemu = Command::new("qemu-system-arm")
        .args(["-M", "netduinoplus2", "-nographic", "-monitor", "none"])
        // serial0 is USART1, serial1 USART2.
        .args(["-serial", "null", "-serial", "pty", "-kernel"])
        .arg(elf)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("qemu-system-arm: {e}"))?;
    let (tx, rx) = std::sync::mpsc::channel();
    for out in [
        Box::new(qemu.stdout.take().expect("piped")) as Box<dyn std::io::Read + Send>,
        Box::new(qemu.stderr.take().expect("piped")),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                // "char device redirected to /dev/pts/3 (label serial1)"
                if let Some(p) = line.split_whitespace().find(|w| w.starts_with("/dev/")) {
                    let _ = tx.send(p.to_string());
                }
            }
        });
    }
    let result = (|| {
        let pty = rx
            .recv_timeout(std::time::Duration::from_secs(10))
            .map_err(|_| "qemu netduinoplus2 named no pseudo-terminal within 10 s".to_string())?;
        let airloop = |args: &[&str]| -> Result<std::process::Output, String> {
            Command::new(&airloop)
                .arg("--json")
                .args(args)
                .output()
                .map_err(|e| format!("{}: {e}", airloop.display()))
        };
        let airloop_json = |args: &[&str]| -> Result<String, String> {
            let o = airloop(args)?;
            if !o.status.success() {
                return Err(format!(
                    "airloop {args:?}: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
            }
            Ok(String::from_utf8_lossy(&o.stdout).into_owned())
        };
        let common = ["double_bellows", "--mechanism", "iear", "--duration", "3s"];
        // A generous wait for one answer: an emulated board on a loaded machine can hold a
        // frame for seconds (crates/cli/tests/hil.rs), which the check does not depend on.
        let hil = airloop_json(&[&["hil"], &common[..], &["--port", &pty, "--timeout", "120s"]].concat())?;
        let run = airloop_json(&[&["run"], &common[..]].concat())?;
        let get = |json: &str, k: &str| json_number(json, k).ok_or_else(|| format!("no '{k}' in {json}"));
        let (cycles, samples, bad) = (
            get(&hil, "cycles")?,
            get(&hil, "samples")?,
            get(&hil, "board_bad_frames")?,
        );
        if cycles != get(&run, "cycles")? || samples != 3001.0 || bad != 0.0 || cycles == 0.0 {
            return Err(format!(
                "Nucleo-F446RE firmware under qemu: hil {hil} against run {run}"
            ));
        }
        println!(
            "Nucleo-F446RE firmware under qemu netduinoplus2, hil --port 3 s: {cycles} cycles as run, no bad frame, {} fail-safes, sample period p50 {:.2} ms",
            get(&hil, "failsafes")?,
            get(&hil, "p50")?
        );
        // The Triple Bellows has 12 valves, the board 8 outputs: refused, not run with four
        // valves that never move (the MPS2 build, with 16, takes it).
        let o = airloop(&[
            "hil",
            "triple_bellows",
            "--duration",
            "0.1s",
            "--timeout",
            "5s",
            "--port",
            &pty,
        ])?;
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.success() || !err.contains("refused the configuration") {
            return Err(format!(
                "Nucleo-F446RE firmware under qemu: 12 valves on 8 outputs were not refused ({}): {}",
                o.status,
                err.trim()
            ));
        }
        println!("  and refuses the Triple Bellows' 12 valves on its 8 outputs");
        Ok(())
    })();
    let _ = qemu.kill();
    let _ = qemu.wait();
    result
}

#[cfg(test)]
mod tests;
