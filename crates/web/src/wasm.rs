//! The WebAssembly exports: each is the [`crate::api`] function of the same name, JSON text
//! in and out (docs/web-api.md), so the page's two engines share one implementation.

use wasm_bindgen::prelude::wasm_bindgen;

use crate::api;

/// `[{"name", "description"}, …]`: the embedded systems.
#[wasm_bindgen]
pub fn systems() -> String {
    api::systems()
}

/// `{"ok": true, "toml", "label"}` of an embedded system, or an error object.
#[wasm_bindgen]
pub fn system_toml(name: &str) -> String {
    api::system_toml(name)
}

/// Runs the request's mechanisms; rows, traces and the change against DIDO.
#[wasm_bindgen]
pub fn simulate(req_json: &str) -> String {
    api::simulate(req_json)
}

/// `{"ok": true, "runs": N}` of a sweep request.
#[wasm_bindgen]
pub fn sweep_size(req_json: &str) -> String {
    api::sweep_size(req_json)
}

/// Run `i` of a sweep request: `{"ok": true, "row"}`.
#[wasm_bindgen]
pub fn sweep_point(req_json: &str, i: u32) -> String {
    api::sweep_point(req_json, i as usize)
}
