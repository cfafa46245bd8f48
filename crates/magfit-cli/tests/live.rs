//! `magfit live`: lines in as a board would print them, a line out per refit, the stop
//! when it is good enough, and nothing lost.

use serde_json::Value;
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Duration;

fn magfit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_magfit"))
}

/// A simulated sensor turned by hand (a walk), as rows of x, y, z in µT.
fn walk(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let out = magfit()
        .args(["simulate", "--coverage", "walk", "-n", &n.to_string(), "--random-distortion", "--seed"])
        .arg(seed.to_string())
        .output()
        .unwrap();
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// MotionCal's Raw: lines (accelerometer, gyroscope, then the magnetometer in counts of
/// 0.1 µT), with two lines that are not readings among them.
fn raw_lines(rows: &[[f64; 3]]) -> String {
    let mut s = String::new();
    for (i, r) in rows.iter().enumerate() {
        let c = r.map(|x| (x * 10.0).round() as i64);
        s += &format!("Raw:120,-40,8190,3,-1,0,{},{},{}\n", c[0], c[1], c[2]);
        if i == 30 {
            s += "hello from the sketch\n";
        }
        if i == 40 {
            s += "Raw:1,2,3\n";
        }
    }
    s
}

/// A simulated board's MotionCal `Raw:` lines (the field in µT, counts of 0.1 µT) of a
/// random distortion, as fast as they can be written, and its truth in `truth`.
fn raw_stream(coverage: &str, n: usize, seed: u64, more: &[&str], truth: &std::path::Path) -> String {
    let out = magfit()
        .args(["simulate", "--coverage", coverage, "-n", &n.to_string(), "--random-distortion", "--seed"])
        .arg(seed.to_string())
        .args(more)
        .args(["--stream", "--rate", "0", "--line-format", "raw", "--truth"])
        .arg(truth)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn run_with_stdin(args: &[&str], input: &str) -> std::process::Output {
    let mut child = magfit()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // A board stops listening when the tool is done: a closed pipe is not an error here.
    let _ = stdin.write_all(input.as_bytes());
    drop(stdin);
    child.wait_with_output().unwrap()
}

fn updates(out: &std::process::Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn motioncal_raw_lines_until_good_enough_then_stop_and_save() {
    let dir = tempfile::tempdir().unwrap();
    let (cal, record) = (dir.path().join("cal.json"), dir.path().join("raw.txt"));
    let input = raw_lines(&walk(8000, 21));
    let out = run_with_stdin(
        &["live", "-", "--auto-stop", "-o", cal.to_str().unwrap(), "--record", record.to_str().unwrap()],
        &input,
    );
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let u = updates(&out);
    assert!(u.len() >= 2);
    let last = u.last().unwrap();
    assert_eq!(last["verdict"], "accept");
    assert_eq!(last["next"], "good enough: stop");
    assert_eq!(last["progress"], 1.0);
    // Stopped once two refits in a row accepted with a margin, long before the input
    // ended; the refit before the last accepted too.
    assert!(last["samples"].as_u64().unwrap() < 8000);
    assert_eq!(u[u.len() - 2]["verdict"], "accept");
    assert!(u.iter().any(|x| x["verdict"] == "reject"));
    // On a computer every sample is kept (up to 30 000): each refit is the batch fit.
    let count = |x: &Value, k: &str| x[k].as_u64().unwrap();
    assert!(u.iter().all(|x| count(x, "kept") <= count(x, "samples").min(30_000)));
    assert!(count(last, "samples") <= 600 || count(last, "kept") > 600, "{last}");
    assert_eq!(last["bad_lines"], 2);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("2 lines were not readings (first: line 32"), "{err}");
    // MotionCal's counts are 0.1 µT: the field is the simulated 50 µT's size, not 500.
    let field = last["field"].as_f64().unwrap();
    assert!(field > 25.0 && field < 80.0, "{field}");
    // The saved calibration is the last one printed; the record holds every line read.
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    assert_eq!(saved["offset"], last["offset"]);
    assert_eq!(saved["verdict"], "accept");
    let recorded = std::fs::read_to_string(&record).unwrap();
    assert!(input.starts_with(&recorded) && recorded.lines().count() > 100);
}

#[test]
fn csv_under_a_header_and_uni_lines() {
    let dir = tempfile::tempdir().unwrap();
    let rows = walk(3000, 22);
    let csv = dir.path().join("log.csv");
    let mut text = String::from("t_s,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n");
    for (i, r) in rows.iter().enumerate() {
        text += &format!("{},0,0,9.8,{},{},{}\n", i as f64 * 0.02, r[0], r[1], r[2]);
    }
    std::fs::write(&csv, &text).unwrap();
    let out = magfit().args(["live", csv.to_str().unwrap(), "--refit-every", "100"]).output().unwrap();
    let u = updates(&out);
    assert_eq!(u.len(), 30, "a refit per 100 samples of 3000");
    assert_eq!(u.last().unwrap()["samples"], 3000);
    assert_eq!(u.last().unwrap()["bad_lines"], 0);
    let code = out.status.code().unwrap();
    assert_eq!(code, if u.last().unwrap()["verdict"] == "accept" { 0 } else { 1 });

    let uni: String =
        rows.iter().map(|r| format!("Uni:0.1,0.2,9.8,0,0,0,{},{},{}\n", r[0], r[1], r[2])).collect();
    let u = updates(&run_with_stdin(&["live", "-", "--format", "json-lines"], &uni));
    let f = u.last().unwrap()["field"].as_f64().unwrap();
    assert!(f > 25.0 && f < 80.0, "{f}");
}

#[test]
fn follow_a_file_another_program_appends_to() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("growing.txt");
    std::fs::write(&log, "").unwrap();
    let mut child = magfit()
        .args(["live", "--follow", "--auto-stop", log.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rows = walk(8000, 23);
    let mut file = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    // The logger writes in bursts; magfit waits at the end of the file for more.
    for chunk in rows.chunks(1000) {
        for r in chunk {
            writeln!(file, "{},{},{}", r[0], r[1], r[2]).unwrap();
        }
        file.flush().unwrap();
        std::thread::sleep(Duration::from_millis(250));
        if child.try_wait().unwrap().is_some() {
            break;
        }
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(updates(&out).last().unwrap()["verdict"], "accept");
}

#[test]
fn bad_arguments_and_too_little_data_are_one_line() {
    let out = run_with_stdin(&["live", "-", "--capacity", "50"], "1,2,3\n");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("magfit: error: --capacity"));
    let out = run_with_stdin(&["live", "-"], "1,2,3\n4,5,6\n");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("too few to calibrate") && err.lines().count() == 1, "{err}");
}

/// A board on a serial port: a pseudo-terminal pair, magfit on one end, the simulated
/// board writing MotionCal's lines on the other.
#[cfg(unix)]
#[test]
fn a_board_on_a_serial_port_until_settled_and_one_that_goes_away() {
    use serialport::{SerialPort, TTYPort};
    let dir = tempfile::tempdir().unwrap();
    let input = raw_lines(&walk(8000, 24));
    let board = |lines: &str, chunks: usize, close_after: Option<usize>, send: bool| {
        let (first, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
        // The board's end, duplicated close-on-exec: magfit must not inherit it, or the
        // board's going away would never reach it.
        let mut master = first.try_clone_native().unwrap();
        drop(first);
        let name = slave.name().unwrap();
        let cal = dir.path().join(format!("cal{chunks}.json"));
        let record = dir.path().join(format!("rec{chunks}.txt"));
        let mut child = magfit()
            .args(["live", "--port", &name, "--baud", "115200", "--auto-stop", "--format", "json-lines"])
            .args(["-o", cal.to_str().unwrap(), "--record", record.to_str().unwrap()])
            .args(if send { &["--send", "motioncal"][..] } else { &[][..] })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let all: Vec<&str> = lines.lines().collect();
        for (k, chunk) in all.chunks(all.len().div_ceil(chunks)).enumerate() {
            if close_after == Some(k) {
                break;
            }
            let _ = master.write_all((chunk.join("\n") + "\n").as_bytes());
            let _ = master.flush();
            std::thread::sleep(Duration::from_millis(100));
            if child.try_wait().unwrap().is_some() {
                break;
            }
        }
        let mut sent = Vec::new();
        if send {
            let out = child.wait_with_output().unwrap();
            master.set_timeout(Duration::from_millis(500)).unwrap();
            let mut buf = [0u8; 256];
            while let Ok(n) = std::io::Read::read(&mut master, &mut buf) {
                if n == 0 {
                    break;
                }
                sent.extend_from_slice(&buf[..n]);
            }
            return (out, cal, record, sent);
        }
        drop(master);
        drop(slave);
        (child.wait_with_output().unwrap(), cal, record, sent)
    };
    // Streams a hand-held walk: settled, saved, every line recorded.
    let (out, cal, record, sent) = board(&input, 40, None, true);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(updates(&out).last().unwrap()["next"], "good enough: stop");
    assert!(cal.exists() && std::fs::read_to_string(&record).unwrap().lines().count() > 100);
    // And the calibration went back to the board as MotionCal's packet, decoded here from
    // its published layout: 117, 84, sixteen little-endian f32, a CRC-16 of the rest.
    let packet = &sent[sent.len() - 68..];
    assert_eq!(&packet[..2], &[117, 84]);
    let crc = packet[..66].iter().fold(0xFFFFu16, |mut c, &b| {
        c ^= b as u16;
        for _ in 0..8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0xA001 } else { c >> 1 };
        }
        c
    });
    assert_eq!(u16::from_le_bytes([packet[66], packet[67]]), crc);
    let f = |k: usize| f32::from_le_bytes(packet[2 + 4 * k..6 + 4 * k].try_into().unwrap()) as f64;
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let num = |v: &Value| v.as_f64().unwrap();
    assert!((0..6).all(|k| f(k) == 0.0), "no accelerometer or gyroscope offsets");
    for i in 0..3 {
        assert!((f(6 + i) - num(&saved["offset"][i])).abs() < 1e-4, "offset {i}");
    }
    assert!((f(9) - num(&saved["field"])).abs() < 1e-4);
    let m = |r: usize, c: usize| num(&saved["matrix"][r][c]);
    for (k, (r, c)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
        assert!((f(10 + k) - m(r, c)).abs() < 1e-6, "matrix {r}{c}");
    }
    // Pulled out after a few hundred lines: one line saying so, the recording and the last
    // calibration kept, exit 2.
    let (out, cal, record, _) = board(&input[..input.len() / 20], 4, Some(3), false);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("the port went away") && err.contains("the recording and the last calibration are kept"),
        "{err}"
    );
    assert!(cal.exists() && record.exists());
}

#[test]
fn a_simulated_board_piped_into_live() {
    let mut board = magfit()
        .args(["simulate", "--coverage", "walk", "-n", "20000", "--random-distortion", "--seed", "25"])
        .args(["--stream", "--rate", "4000", "--line-format", "uni"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let live = magfit()
        .args(["live", "-", "--auto-stop"])
        .stdin(board.stdout.take().unwrap())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    // The board stops quietly once live has what it needs and closes the pipe.
    assert!(board.wait().unwrap().success());
    assert_eq!(live.status.code(), Some(0), "{}", String::from_utf8_lossy(&live.stderr));
    let last = updates(&live).pop().unwrap();
    assert_eq!(last["next"], "good enough: stop");
    assert!(last["samples"].as_u64().unwrap() < 20_000);
    assert!(last["rate_hz"].as_f64().unwrap() < 8000.0, "paced by --rate");
}

/// A board on a serial port turned about its vertical only, then tipped as the instruction
/// says — a 40° cone about the axis it named, a noisy sensor (σ 2 % of the field): never
/// accepted; the instruction names an axis the yaw leaves out, and another once that axis
/// is covered.
#[test]
fn yaw_only_then_the_named_axis_never_accepted_and_the_instruction_moves_on() {
    use serialport::{SerialPort, TTYPort};
    use std::io::BufRead;
    use std::sync::{Arc, Mutex};
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.json");
    let yaw = raw_stream("plane", 600, 5, &["--noise", "1"], &truth);
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let d = &t["distortion"];
    let num = |v: &Value| v.as_f64().unwrap();
    let w = |r: usize, c: usize| num(&d["w"][r][c]);
    let (field, offset) = (num(&d["field"]), [0, 1, 2].map(|i| num(&d["offset"][i])));

    let (first, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let master = first.try_clone_native().unwrap();
    drop(first);
    let name = slave.name().unwrap();
    let mut child = magfit()
        .args(["live", "--port", &name, "--format", "json-lines"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let updates = Arc::new(Mutex::new(Vec::<Value>::new()));
    let reader = {
        let updates = Arc::clone(&updates);
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                updates.lock().unwrap().push(serde_json::from_str(&line.unwrap()).unwrap());
            }
        })
    };
    let wait_for = |samples: u64| {
        for _ in 0..300 {
            if let Some(u) =
                updates.lock().unwrap().iter().rev().find(|u| u["samples"].as_u64() >= Some(samples))
            {
                return u.clone();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("no update at {samples} samples");
    };
    std::thread::sleep(Duration::from_millis(300));
    let send = |master: &mut Box<dyn SerialPort>, text: &str| {
        let all: Vec<&str> = text.lines().collect();
        for chunk in all.chunks(50) {
            master.write_all((chunk.join("\n") + "\n").as_bytes()).unwrap();
            master.flush().unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let mut master: Box<dyn SerialPort> = Box::new(master);
    send(&mut master, &yaw);
    let after_yaw = wait_for(600);
    let next = after_yaw["next"].as_str().unwrap().to_string();
    // The axis it named, e.g. "point the -x-z axis along …" → (−1, 0, −1)/√2.
    let label = next.strip_prefix("point the ").and_then(|r| r.split(' ').next()).expect(&next);
    let mut axis = [0.0f64; 3];
    for (k, c) in label.char_indices().filter(|(_, c)| "xyz".contains(*c)) {
        axis["xyz".find(c).unwrap()] = if &label[k - 1..k] == "-" { -1.0 } else { 1.0 };
    }
    let norm = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
    let axis = axis.map(|a| a / norm);
    // The board tipped that way: field directions within 40° of the axis, as raw counts of
    // 0.1 µT through the true distortion, with the same noise.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let helper = if axis[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let e1 = {
        let c = cross(axis, helper);
        let n = c.iter().map(|a| a * a).sum::<f64>().sqrt();
        c.map(|a| a / n)
    };
    let e2 = cross(axis, e1);
    let mut cap = String::new();
    for _ in 0..900 {
        let cos_t = 1.0 - uniform() * (1.0 - 40f64.to_radians().cos());
        let sin_t = (1.0 - cos_t * cos_t).sqrt();
        let phi = uniform() * std::f64::consts::TAU;
        let u: [f64; 3] =
            std::array::from_fn(|i| cos_t * axis[i] + sin_t * (phi.cos() * e1[i] + phi.sin() * e2[i]));
        let h: [f64; 3] = std::array::from_fn(|r| {
            let gauss = (-2.0 * (1.0 - uniform()).ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
            field * (0..3).map(|c| w(r, c) * u[c]).sum::<f64>() + offset[r] + gauss
        });
        let c = h.map(|x| (x * 10.0).round() as i64);
        cap += &format!("Raw:0,0,8192,0,0,0,{},{},{}\n", c[0], c[1], c[2]);
    }
    send(&mut master, &cap);
    wait_for(1500);
    drop(master);
    drop(slave);
    let status = child.wait().unwrap();
    reader.join().unwrap();
    let updates = updates.lock().unwrap().clone();
    assert!(updates.len() > 100, "{} updates", updates.len());
    assert!(updates.iter().all(|u| u["verdict"] == "reject"), "accepted somewhere");
    let named = |from: u64, to: u64, axis: &str| {
        let these: Vec<&Value> =
            updates.iter().filter(|u| (from..to).contains(&u["samples"].as_u64().unwrap())).collect();
        let hits = these
            .iter()
            .filter(|u| u["next"].as_str().unwrap().starts_with(&format!("point the {axis} axis")))
            .count();
        hits as f64 / these.len() as f64
    };
    // The yaw named one axis steadily, and the tipped board covered it: another is named.
    assert!(named(300, 601, label) >= 0.8, "yaw: {label} named in {:.2}", named(300, 601, label));
    assert!(
        named(1100, 1501, label) <= 0.1,
        "after the cap {label} named in {:.2}",
        named(1100, 1501, label)
    );
    // The board went away at the end: one line, exit 2.
    assert_eq!(status.code(), Some(2));
}

/// The terminal UI, driven as a person would under tmux: a walk is accepted and says so,
/// q saves; a yaw-only recording is rejected with the instruction on screen, and s, p, r
/// answer. Needs tmux; CI installs it and sets MAGFIT_TMUX_TEST so that it cannot skip.
#[test]
fn the_screen_shows_the_verdict_and_the_instruction_and_q_saves() {
    let Some(tmux) = Tmux::start("magfit-test") else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("walk.txt"), raw_lines(&walk(3000, 8))).unwrap();
    let yaw = raw_stream("plane", 600, 5, &[], &dir.path().join("yaw-truth.json"));
    std::fs::write(dir.path().join("yaw.txt"), yaw).unwrap();
    let screen_until = |session: &str, what: &str| {
        for _ in 0..200 {
            let screen = tmux.run(&["capture-pane", "-p", "-t", session]);
            if screen.contains(what) {
                return screen;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("never showed {what:?}:\n{}", tmux.run(&["capture-pane", "-p", "-t", session]));
    };
    let start = |session: &str, file: &str| {
        let command = format!(
            "cd {} && {} live {file} -o {session}.json; echo EXIT=$?; sleep 60",
            dir.path().display(),
            env!("CARGO_BIN_EXE_magfit")
        );
        tmux.run(&["new-session", "-d", "-s", session, "-x", "120", "-y", "40", &command]);
    };
    start("walk", "walk.txt");
    start("yaw", "yaw.txt");
    // The walk: accepted, said plainly, the discs drawn.
    let screen = screen_until("walk", "the input ended");
    for shown in ["ACCEPT — good enough, stop", "▶ good enough: stop", "+z hemisphere", "█", "predicted"]
    {
        assert!(screen.contains(shown), "no {shown:?} on\n{screen}");
    }
    tmux.run(&["send-keys", "-t", "walk", "s"]);
    screen_until("walk", "saved to walk.json");
    tmux.run(&["send-keys", "-t", "walk", "q"]);
    let screen = screen_until("walk", "EXIT=");
    assert!(screen.contains("saved the calibration to walk.json") && screen.contains("EXIT=0"), "{screen}");
    let saved: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("walk.json")).unwrap()).unwrap();
    assert!(saved["field"].as_f64().unwrap() > 0.0);
    // Yaw only: rejected, the instruction names an axis and how much is missing.
    let screen = screen_until("yaw", "the input ended");
    assert!(screen.contains("REJECT") && screen.contains("▶ point the"), "{screen}");
    assert!(screen.contains("% of the sphere still missing"), "{screen}");
    // Yaw only has no calibration at all (the samples lie on one plane): nothing to save.
    assert!(screen.contains("single plane"), "{screen}");
    tmux.run(&["send-keys", "-t", "yaw", "s"]);
    screen_until("yaw", "no calibration to save yet");
    tmux.run(&["send-keys", "-t", "yaw", "p"]);
    screen_until("yaw", "paused: p to go on");
    tmux.run(&["send-keys", "-t", "yaw", "r"]);
    screen_until("yaw", "started again");
    tmux.run(&["send-keys", "-t", "yaw", "q"]);
    let screen = screen_until("yaw", "EXIT=");
    assert!(screen.contains("too few to calibrate") && screen.contains("EXIT=2"), "{screen}");
}

/// The screen fits the terminal it has: at 80 × 24 one disc (h shows the other), from
/// 100 × 30 both, larger at 160 × 48; nothing overlaps or is cut, every line inside the border.
#[test]
fn the_screen_is_laid_out_for_80_by_24_and_up() {
    let Some(tmux) = Tmux::start("magfit-sizes") else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("walk.txt"), raw_lines(&walk(3000, 8))).unwrap();
    for (width, height, both) in [(80usize, 24usize, false), (100, 30, true), (160, 48, true)] {
        let session = format!("s{width}");
        let command = format!(
            "cd {} && {} live walk.txt; sleep 60",
            dir.path().display(),
            env!("CARGO_BIN_EXE_magfit")
        );
        tmux.run(&[
            "new-session",
            "-d",
            "-s",
            &session,
            "-x",
            &width.to_string(),
            "-y",
            &height.to_string(),
            &command,
        ]);
        let until = |what: &str| {
            for _ in 0..200 {
                let screen = tmux.run(&["capture-pane", "-p", "-t", &session]);
                if screen.contains(what) {
                    return screen;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            panic!(
                "{width}×{height}: never showed {what:?}:\n{}",
                tmux.run(&["capture-pane", "-p", "-t", &session])
            );
        };
        let screen = until("the input ended");
        let lines: Vec<&str> = screen.lines().collect();
        assert_eq!(lines.len(), height, "{width}×{height}:\n{screen}");
        for line in &lines {
            assert_eq!(line.chars().count(), width, "{width}×{height}: {line:?}");
            let (first, last) = (line.chars().next().unwrap(), line.chars().last().unwrap());
            assert!("│┌└".contains(first) && "│┐┘".contains(last), "{width}×{height}: {line:?}");
        }
        for whole in [
            "+z hemisphere (from above)",
            "samples   3000",
            "% of the sphere",
            "predicted 0.",
            "ACCEPT — good enough, stop",
            "▶ good enough: stop",
            "q quit and save",
        ] {
            assert!(screen.contains(whole), "{width}×{height}: no {whole:?} on\n{screen}");
        }
        assert_eq!(screen.contains("−z hemisphere (from below)"), both, "{width}×{height}:\n{screen}");
        if !both {
            tmux.run(&["send-keys", "-t", &session, "h"]);
            let held = until("holding the −z hemisphere");
            assert!(held.contains("−z hemisphere (from below)") && !held.contains("+z hemisphere"), "{held}");
        }
    }
}

/// A tmux server of the test's own, ended when the test ends, passed or not.
struct Tmux(String);

impl Tmux {
    /// A server on a socket of its own; `None` (the test skipped) without tmux, unless CI
    /// says it must be there (it installs tmux and sets MAGFIT_TMUX_TEST).
    fn start(name: &str) -> Option<Tmux> {
        let here = Command::new("tmux").arg("-V").output().is_ok_and(|o| o.status.success());
        if !here {
            assert!(
                std::env::var_os("MAGFIT_TMUX_TEST").is_none(),
                "MAGFIT_TMUX_TEST is set but tmux is missing"
            );
            eprintln!("tmux is not installed: the terminal UI test is skipped");
            return None;
        }
        Some(Tmux(format!("{name}-{}", std::process::id())))
    }

    /// `tmux ARGS` on this server: its standard output.
    fn run(&self, args: &[&str]) -> String {
        let out = Command::new("tmux").args(["-L", &self.0]).args(args).output().unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux").args(["-L", &self.0, "kill-server"]).output();
    }
}

/// A board on a serial port whose line is not clean: bursts of a wrong baud rate's noise
/// (bytes that are not UTF-8), CRLF line ends, and lines cut in two by a pause longer than
/// the port's timeout. The noise is counted, never fatal; the cut lines are read whole;
/// the walk is accepted within 1 % of the truth; the recording holds every byte.
#[test]
fn noise_crlf_and_cut_lines_on_a_port_are_counted_and_the_walk_still_calibrates() {
    use serialport::{SerialPort, TTYPort};
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.json");
    let lines: Vec<String> = raw_stream("walk", 6000, 31, &[], &truth).lines().map(String::from).collect();
    let (first, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let mut master = first.try_clone_native().unwrap();
    drop(first);
    let (cal, record) = (dir.path().join("cal.json"), dir.path().join("rec.txt"));
    let mut child = magfit()
        .args(["live", "--port", &slave.name().unwrap(), "--auto-stop", "--format", "json-lines"])
        .arg("-o")
        .arg(&cal)
        .arg("--record")
        .arg(&record)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let (mut sent, mut noise) = (Vec::new(), 0);
    for (k, line) in lines.iter().enumerate() {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        let mut bytes = line.clone().into_bytes();
        bytes.extend_from_slice(if k % 3 == 0 { b"\r\n" } else { b"\n" });
        if k % 50 == 10 {
            // A wrong baud rate's noise: high bytes, one line of it.
            let burst: Vec<u8> =
                (0..40).map(|i| 0x80 + ((k * 7 + i * 13) % 0x7f) as u8).chain([b'\n']).collect();
            master.write_all(&burst).unwrap();
            sent.extend_from_slice(&burst);
            noise += 1;
        }
        if k % 200 == 5 {
            // Cut in two by a pause longer than the port's 200 ms timeout.
            let (a, b) = bytes.split_at(bytes.len() / 2);
            master.write_all(a).unwrap();
            master.flush().unwrap();
            std::thread::sleep(Duration::from_millis(300));
            master.write_all(b).unwrap();
        } else {
            master.write_all(&bytes).unwrap();
        }
        sent.extend_from_slice(&bytes);
        if k % 25 == 0 {
            master.flush().unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let out = child.wait_with_output().unwrap();
    drop(master);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let last = updates(&out).pop().unwrap();
    assert_eq!(last["next"], "good enough: stop");
    // The recording is what came, byte for byte (the reader runs ahead of the fits, so it
    // may hold more than was used). Of the lines used, every noise burst is one bad line
    // and nothing else is: the cut lines were read whole, the CRLF ones as readings.
    let read = std::fs::read(&record).unwrap();
    assert!(sent.starts_with(&read), "the recording is what came, byte for byte");
    let (samples, bad) =
        (last["samples"].as_u64().unwrap() as usize, last["bad_lines"].as_u64().unwrap() as usize);
    let used = read.split(|&b| b == b'\n').take(samples + bad);
    let bursts = used.filter(|l| l.first().is_some_and(|&b| b >= 0x80)).count();
    assert!(bursts >= 3 && bursts <= noise, "{bursts} bursts");
    assert_eq!(bad, bursts);
    // The calibration against the truth: within 1 %.
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let truth: magfit::Distortion = serde_json::from_value(t["distortion"].clone()).unwrap();
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let num = |v: &Value| v.as_f64().unwrap();
    let calibration = magfit::Calibration::new(
        magfit::nalgebra::Vector3::from_fn(|i, _| num(&saved["offset"][i])),
        magfit::nalgebra::Matrix3::from_fn(|r, c| num(&saved["matrix"][r][c])),
        num(&saved["field"]),
    )
    .unwrap();
    // The simulator's units are µT, its Raw: lines counts of 0.1 µT, read back as µT.
    let e = magfit::vector_error(&calibration, &truth);
    assert!(e <= 0.01, "ε {e}");
}
