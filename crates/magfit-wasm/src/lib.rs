//! # magfit-wasm — the page's engine
//!
//! The same analysis the command line runs ([`magfit_analysis::fit()`], the live
//! [`magfit_io::live::Session`]), compiled to `wasm32-unknown-unknown` and bound with
//! wasm-bindgen. Conversion only: bytes and options (JSON, under the command line's
//! names in snake_case) in; the library's own documents, texts and errors out, plus the
//! readings as typed arrays for the page's plots. Nothing here decides a path, fits or
//! judges.
//!
//! * [`mod@file`] — a recording held in memory, filled in pieces, and its answer;
//! * [`live`] — a live session fed line by line from a serial port.
//!
//! The page's worker owns one module instance; see `web/src/worker.ts`.

pub mod file;
pub mod live;

use std::cell::RefCell;
use wasm_bindgen::prelude::*;

thread_local! {
    /// The message of the last panic, for the page to show: a panic in WebAssembly ends
    /// as a bare "unreachable" trap.
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Keep each panic's message (and print it to the console) before the trap.
#[wasm_bindgen(start)]
pub fn start() {
    std::panic::set_hook(Box::new(|info| {
        let message = info.to_string();
        LAST_PANIC.with(|p| *p.borrow_mut() = Some(message));
    }));
}

/// The message of the last panic, if there was one (then the instance must be replaced).
#[wasm_bindgen(js_name = lastPanic)]
pub fn last_panic() -> Option<String> {
    LAST_PANIC.with(|p| p.borrow().clone())
}

/// magfit's version, shown on the page.
#[wasm_bindgen]
pub fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

/// The models `model` takes, with what each is, as JSON `[[name, description], …]`.
#[wasm_bindgen]
pub fn models() -> String {
    let all: Vec<[&str; 2]> = magfit::Model::ALL.iter().map(|m| [m.name(), m.description()]).collect();
    serde_json::to_string(&all).expect("plain data serialises")
}

/// An error as the page shows it: the library's own one-line message.
pub(crate) fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}
