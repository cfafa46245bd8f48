//! The flight-log readers on arbitrary bytes: a log as it comes, or any bytes after each
//! kind's opening bytes. A table or one error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use magfit_io::logs::{self, Kind};

const OPENINGS: [(Kind, &[u8]); 5] = [
    (Kind::Ulog, b"ULog\x01\x12\x35\x01"),
    (Kind::DataFlash, b"\xa3\x95\x80"),
    (Kind::DataFlashText, b"FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns\nFMT, 130, 19, MAG, Qhhh, TimeUS,MagX,MagY,MagZ\n"),
    (Kind::RosBag, b"#ROSBAG V2.0\n"),
    (Kind::Mcap, b"\x89MCAP0\r\n"),
];

fuzz_target!(|data: &[u8]| {
    if let Some(kind) = logs::kind(data) {
        if let Ok(t) = logs::table(data, kind, "fuzz") {
            assert!(t.text.lines().count() >= 2);
        }
        return;
    }
    for (kind, opening) in OPENINGS {
        let _ = logs::table(&[opening, data].concat(), kind, "fuzz");
    }
});
