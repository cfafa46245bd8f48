//! The sample reader on arbitrary bytes, every shape it tells (tables, MotionCal's lines,
//! label–value and JSON lines, time stamps) and one instance's rows: a value or one
//! error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = magfit_io::input::parse(data, "fuzz.csv".into(), None) {
        assert!(!s.points.is_empty());
        assert!(s.points.iter().all(|p| p.iter().all(|v| v.is_finite() && v.abs() <= 1e15)));
    }
    let _ = magfit_io::input::parse(
        data,
        "fuzz.csv".into(),
        Some(&magfit_io::input::parse_columns("2,3,4").unwrap()),
    );
    let _ = magfit_io::input::parse_selected(data, "fuzz.csv".into(), None, false, Some((1, 0)));
});
