//! Where a SYSTEM argument comes from: a path to a TOML system file, or the name of a system
//! embedded in the config crate (`airloop systems` lists them).

use airloop_config::System;

/// The system `airloop` with no arguments works on.
pub const DEFAULT_SYSTEM: &str = "double_bellows";

/// An embedded system: its name and a one-line description.
pub struct Embedded {
    pub name: String,
    pub description: String,
}

/// The systems shipped inside the binary, the default first.
pub fn embedded() -> Vec<Embedded> {
    airloop_config::embedded()
        .iter()
        .map(|(name, text)| Embedded {
            name: name.to_string(),
            description: airloop_config::parse(text, name)
                .map(|s| s.description)
                .unwrap_or_else(|e| format!("(does not load: {e})")),
        })
        .collect()
}

/// Loads SYSTEM: a file if one exists at that path, else an embedded name.
pub fn load(name_or_path: &str) -> Result<System, String> {
    airloop_config::load(name_or_path).map_err(|e| e.to_string())
}
