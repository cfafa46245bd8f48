//! A recording from bytes, as a page or a Python buffer hands it over: everything it
//! holds, and the whole analysis `magfit fit` and `magfit judge` make of it. An answer or
//! one error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit_analysis::{Input, Options};
use magfit_io::Source;

fuzz_target!(|data: &[u8]| {
    for name in ["fuzz.csv", "fuzz.ulg"] {
        let input = Input::new(Source::bytes(name, data.to_vec()), Default::default());
        if let Ok(r) = magfit_analysis::recording::read(&input) {
            assert!(!r.magnetometers.is_empty());
        }
        if let Ok(answer) = magfit_analysis::fit(&input, &Options::default()) {
            let _ = answer.json();
        }
        let _ = magfit_analysis::judge(&input, &Options { window: Some(50), ..Options::default() });
    }
});
