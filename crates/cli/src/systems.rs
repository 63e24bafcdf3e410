//! Where a SYSTEM argument comes from: an embedded name or a path to a TOML file.
//!
//! The config crate (`airloop_config::load`, `embedded`) is being written alongside this
//! one; until it lands, the only system is the lab's MODEL.md §14 reference, under the name
//! `double_bellows`. Switching to the config crate is the body of [`load`] and [`embedded`].

use airloop_config::System;

/// The system `airloop` with no arguments works on.
pub const DEFAULT_SYSTEM: &str = "double_bellows";

/// An embedded system: its name and a one-line description.
pub struct Embedded {
    pub name: String,
    pub description: String,
}

/// The systems shipped inside the binary.
pub fn embedded() -> Vec<Embedded> {
    let s = airloop_lab::reference_system();
    vec![Embedded {
        name: DEFAULT_SYSTEM.into(),
        description: s.description,
    }]
}

/// Loads SYSTEM: an embedded name, else a path to a system file.
pub fn load(name_or_path: &str) -> Result<System, String> {
    if name_or_path == DEFAULT_SYSTEM {
        let mut s = airloop_lab::reference_system();
        s.name = DEFAULT_SYSTEM.into();
        return Ok(s);
    }
    let names: Vec<String> = embedded().into_iter().map(|e| e.name).collect();
    if std::path::Path::new(name_or_path).exists() {
        return Err(format!(
            "system file '{name_or_path}': reading system files needs the config crate's loader, \
             which this build does not have yet; use an embedded system ({})",
            names.join(", ")
        ));
    }
    Err(format!(
        "unknown system '{name_or_path}': not an embedded system ({}) and no such file",
        names.join(", ")
    ))
}
