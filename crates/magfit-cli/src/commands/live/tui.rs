//! The terminal UI of `magfit live`: the sphere's coverage on two discs, the numbers, the
//! verdict and the one instruction that helps most, redrawn as the board turns.
//!
//! Each disc is a hemisphere in Lambert's equal-area projection, seen from outside the
//! sphere, so that equal areas of the disc are equal areas of the sphere, as the coverage
//! cells are: a character is filled when its direction's cell holds a kept sample. The
//! marker is where the field points now in the sensor's frame.
//!
//! The screen is laid out for the space it has ([`Fit::of`]): both discs beside the
//! numbers when they fit at a readable size (a 100-column terminal), else the hemisphere the
//! field points into now, larger (80 × 24), h to hold the other.
//!
//! Keys: q quit (saves), s save now, r reset, p pause, h the other hemisphere.

use super::source::{Ending, Event, Stop};
use crate::args::LiveArgs;
use crate::error::CliError;
use crate::output::{pct, sig};
use magfit::judge::coverage::{coverage_grid, COVERAGE_CELLS};
use magfit::judge::Verdict;
use magfit::nalgebra::Vector3;
use magfit_io::live::{Session, Update};
use ratatui::crossterm::event::{self, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Gauge, Paragraph, Wrap};
use ratatui::Frame;
use std::path::Path;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// The largest disc radius in rows; a disc is twice as wide in columns, as characters are tall.
const MAX_RADIUS: i32 = 10;

/// Both discs are shown only from this radius on: smaller, one larger disc reads better.
const MIN_RADIUS_OF_TWO: i32 = 5;

/// The columns the numbers beside the discs take (the longest of their lines).
const NUMBERS_WIDTH: u16 = 33;

/// The screen's layout for the space inside its border.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Fit {
    /// Disc radius in rows.
    radius: i32,
    /// Both hemispheres (else the one [`Screen::shown`] says).
    both: bool,
}

impl Fit {
    /// The largest layout that fits `width` × `height`: two discs from
    /// [`MIN_RADIUS_OF_TWO`], else one.
    fn of(width: u16, height: u16) -> Fit {
        // The discs' block, the instruction (3), the gauge (1), a line of reasons.
        let rows = |r: i32| top_rows(r) + 5;
        let fits = |r: i32, both| discs_width(r, both) + NUMBERS_WIDTH <= width && rows(r) <= height;
        let best = |both, from| (from..=MAX_RADIUS).rev().find(|&r| fits(r, both));
        match best(true, MIN_RADIUS_OF_TWO) {
            Some(radius) => Fit { radius, both: true },
            None => Fit { radius: best(false, 2).unwrap_or(2), both: false },
        }
    }
}

/// Rows of the discs' block: the title, the +y label, the disc; at least the numbers' 11.
fn top_rows(r: i32) -> u16 {
    (2 * r as u16 + 4).max(12)
}

/// Columns of the discs' block: per disc a margin, the ±x labels and 4r + 1 cells.
fn discs_width(r: i32, both: bool) -> u16 {
    let one = 4 * r as u16 + 7;
    if both {
        2 * one + 1
    } else {
        one + 1
    }
}

/// What the screen shows besides the session's numbers.
struct Screen<'a> {
    name: &'a str,
    output: Option<&'a Path>,
    /// A passing message: saved, reset, the input ended.
    message: Option<String>,
    ended: Option<Ending>,
    update: Update,
    /// Per coverage cell, whether a kept sample lies in it.
    filled: Vec<bool>,
    here: Option<Vector3<f64>>,
    /// The hemisphere held with h (0: +z, 1: −z); `None` follows the field.
    held: Option<usize>,
}

impl Screen<'_> {
    /// The hemisphere a single disc shows: the one held, else the one the field points into.
    fn shown(&self) -> usize {
        self.held.unwrap_or(match self.here {
            Some(d) if d.z < 0.0 => 1,
            _ => 0,
        })
    }
}

/// The screen until the user quits or the input ends; `epoch` is the session's clock.
pub(super) fn run(
    session: &mut Session,
    epoch: Instant,
    events: &Receiver<Event>,
    args: &LiveArgs,
    name: &str,
    output: Option<&Path>,
) -> Result<Stop, CliError> {
    let mut terminal = ratatui::try_init()
        .map_err(|e| CliError::input("<terminal>", None, format!("cannot start the screen: {e}")))?;
    let result = show(&mut terminal, session, epoch, events, args, name, output);
    ratatui::restore();
    result
}

fn show(
    terminal: &mut ratatui::DefaultTerminal,
    session: &mut Session,
    epoch: Instant,
    events: &Receiver<Event>,
    args: &LiveArgs,
    name: &str,
    output: Option<&Path>,
) -> Result<Stop, CliError> {
    let now = || epoch.elapsed().as_secs_f64();
    let mut screen = Screen {
        name,
        output,
        message: None,
        ended: None,
        update: session.update(now()),
        filled: filled(session),
        here: None,
        held: None,
    };
    let mut drawn = Instant::now() - Duration::from_secs(1);
    loop {
        let mut changed = false;
        // Everything that arrived, then the keys.
        loop {
            match events.try_recv() {
                Ok(Event::Line(line)) => {
                    if session.line(&line) {
                        screen.update = session.update(now());
                        screen.filled = filled(session);
                        changed = true;
                        if args.auto_stop && screen.update.settled {
                            return Ok(Stop::Quit);
                        }
                    }
                }
                Ok(Event::End(ending)) => {
                    let why = match &ending {
                        Ending::Finished => "the input ended".to_string(),
                        Ending::Gone(why) => why.clone(),
                        Ending::Failed { line, why } => format!("line {line}: {why}"),
                    };
                    screen.message = Some(format!("{why}: q to save and quit"));
                    if matches!(ending, Ending::Failed { .. }) {
                        return Ok(Stop::Input(ending));
                    }
                    screen.ended = Some(ending);
                    changed = true;
                    break;
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        screen.here = session.direction();
        if changed || drawn.elapsed() > Duration::from_millis(250) {
            screen.update.rate_hz = session.rate(now());
            terminal
                .draw(|f| draw(f, &screen))
                .map_err(|e| CliError::input("<terminal>", None, e.to_string()))?;
            drawn = Instant::now();
        }
        if !event::poll(Duration::from_millis(30)).unwrap_or(false) {
            continue;
        }
        let Ok(event::Event::Key(key)) = event::read() else { continue };
        if key.kind != KeyEventKind::Press {
            continue;
        }
        match key.code {
            KeyCode::Char('q') | KeyCode::Esc => break,
            KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => break,
            KeyCode::Char('s') => {
                // What the screen shows is what is saved: the latest refit's calibration.
                screen.message = Some(match (output, session.stream().status()) {
                    (Some(path), Some(j)) => match super::save::save(path, args.save_format, name, j) {
                        Ok(()) => format!("saved to {}", path.display()),
                        Err(e) => e.to_string(),
                    },
                    (None, _) => "nowhere to save: give -o FILE".into(),
                    (_, None) => "nothing to save yet: too few samples".into(),
                });
            }
            KeyCode::Char('r') => {
                session.reset(now());
                screen.update = session.update(now());
                screen.filled = filled(session);
                screen.message = Some("started again".into());
            }
            KeyCode::Char('h') => {
                screen.held = Some(1 - screen.shown());
                let name = ["+z", "−z"][screen.shown()];
                screen.message = Some(format!("holding the {name} hemisphere: h for the other"));
            }
            KeyCode::Char('p') => {
                session.set_paused(!session.paused());
                screen.update = session.update(now());
                screen.message = Some(if session.paused() { "paused" } else { "going on" }.into());
            }
            _ => {}
        }
        drawn = Instant::now() - Duration::from_secs(1);
    }
    Ok(match screen.ended {
        Some(ending) => Stop::Input(ending),
        None => Stop::Quit,
    })
}

/// Which coverage cells hold a kept sample, by the latest calibration.
fn filled(session: &Session) -> Vec<bool> {
    let mut filled = vec![false; COVERAGE_CELLS];
    if let Some(cal) = session.stream().calibration() {
        let grid = coverage_grid();
        for h in session.stream().kept() {
            let c = cal.apply(h);
            if c.norm() > 0.0 {
                filled[grid.cell(&c.normalize())] = true;
            }
        }
    }
    filled
}

fn draw(f: &mut Frame, s: &Screen) {
    let area = f.area();
    let inner = Block::bordered().inner(area);
    let fit = Fit::of(inner.width, inner.height);
    let keys = match fit.both {
        true => " q quit and save · s save · r reset · p pause ",
        false => " q quit and save · s save · r reset · p pause · h other half ",
    };
    let outer = Block::bordered().title(format!(" magfit live — {} ", s.name)).title_bottom(keys);
    f.render_widget(outer, area);
    let [top, instruction, gauge, reasons] = Layout::vertical([
        Constraint::Length(top_rows(fit.radius)),
        Constraint::Length(3),
        Constraint::Length(1),
        Constraint::Min(1),
    ])
    .areas(inner);
    let [discs, numbers] = Layout::horizontal([
        Constraint::Length(discs_width(fit.radius, fit.both)),
        Constraint::Min(NUMBERS_WIDTH),
    ])
    .areas(top);
    let shown: &[usize] = match (fit.both, s.shown()) {
        (true, _) => &[0, 1],
        (false, 0) => &[0],
        (false, _) => &[1],
    };
    f.render_widget(Paragraph::new(discs_text(s, fit.radius, shown)), discs);
    f.render_widget(Paragraph::new(numbers_text(s)).wrap(Wrap { trim: false }), numbers);
    let u = &s.update;
    let style = if u.settled {
        Style::new().fg(Color::Green).add_modifier(Modifier::BOLD)
    } else {
        Style::new().add_modifier(Modifier::BOLD)
    };
    f.render_widget(
        Paragraph::new(Line::from(vec![Span::raw("▶ "), Span::styled(u.next.clone(), style)]))
            .wrap(Wrap { trim: true }),
        instruction,
    );
    let label = if u.settled {
        "good enough".to_string()
    } else {
        format!("towards stopping {:.0} %", u.progress * 100.0)
    };
    f.render_widget(
        Gauge::default()
            .gauge_style(Style::new().fg(if u.settled { Color::Green } else { Color::Cyan }))
            .ratio(u.progress.clamp(0.0, 1.0))
            .label(label),
        gauge,
    );
    let mut text: Vec<Line> = u.reasons.iter().map(|r| Line::from(format!("· {r}"))).collect();
    if let Some(m) = &s.message {
        text.insert(0, Line::styled(m.clone(), Style::new().fg(Color::Yellow)));
    }
    f.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), reasons);
}

fn numbers_text(s: &Screen) -> Vec<Line<'static>> {
    let u = &s.update;
    let verdict = match (u.verdict, u.settled) {
        (Verdict::Accept, true) => {
            Span::styled("ACCEPT — good enough, stop", Style::new().fg(Color::Green).bold())
        }
        (Verdict::Accept, false) => Span::styled("ACCEPT (not yet settled)", Style::new().fg(Color::Green)),
        (Verdict::Reject, _) => Span::styled("REJECT", Style::new().fg(Color::Red).bold()),
    };
    let dash = || "-".to_string();
    vec![
        Line::from(""),
        Line::from(format!("samples   {} ({:.0} Hz), {} kept", u.samples, u.rate_hz, u.kept)),
        Line::from(format!("bad lines {}", u.bad_lines)),
        Line::from(format!("coverage  {:.0} % of the sphere", u.coverage * 100.0)),
        Line::from(format!("field     {}", u.field.map_or_else(dash, sig))),
        Line::from(format!("residual  {}", u.residual_rms.map_or_else(dash, pct))),
        Line::from(format!("predicted {}", u.predicted_error.map_or_else(dash, pct))),
        Line::from(""),
        Line::from(verdict),
        Line::from(""),
        Line::from(match s.output {
            Some(p) => format!("saves to  {}", p.display()),
            None => String::new(),
        }),
    ]
}

/// The hemispheres `shown` (0: +z, 1: −z) side by side at radius `r`, their axes named.
fn discs_text(s: &Screen, r: i32, shown: &[usize]) -> Vec<Line<'static>> {
    let grid = coverage_grid();
    let w = 2 * r;
    // Each disc's block: a margin of 2, the labels (2 each) and 2w + 1 cells.
    let width = (2 * w + 1) as usize + 6;
    let titles = ["+z hemisphere (from above)", "−z hemisphere (from below)"];
    let short = ["+z, from above", "−z, from below"];
    let title = |d: usize| if titles[d].chars().count() + 2 <= width { titles[d] } else { short[d] };
    let mut lines = vec![Line::from(
        shown.iter().map(|&d| format!("  {:^width$}", title(d), width = width - 2)).collect::<String>(),
    )];
    let up = Span::styled(format!("{:^width$}", "+y", width = width - 2), Style::new().fg(Color::DarkGray));
    lines.push(Line::from(shown.iter().flat_map(|_| [Span::raw("  "), up.clone()]).collect::<Vec<_>>()));
    // Where the marker falls: the disc, row and column of `here`.
    let marker = s.here.map(|d| {
        let (disc, sign) = if d.z >= 0.0 { (0, 1.0) } else { (1, -1.0) };
        // Inverse of the projection below: ρ = √2 sin(θ/2), θ from the disc's pole.
        let theta = (sign * d.z).clamp(-1.0, 1.0).acos();
        let rho = std::f64::consts::SQRT_2 * (theta / 2.0).sin();
        let phi = d.y.atan2(sign * d.x);
        let col = (rho * phi.cos() * w as f64).round() as i32;
        let row = (-rho * phi.sin() * r as f64).round() as i32;
        (disc, row, col)
    });
    for row in -r..=r {
        let mut spans = Vec::new();
        for &disc in shown {
            spans.push(Span::raw("  "));
            let label = |text: &'static str| Span::styled(text, Style::new().fg(Color::DarkGray));
            spans.push(if row == 0 { label(if disc == 0 { "-x" } else { "+x" }) } else { Span::raw("  ") });
            for col in -w..=w {
                let (x, y) = (col as f64 / w as f64, -(row as f64) / r as f64);
                let rho = (x * x + y * y).sqrt();
                if rho > 1.0 {
                    spans.push(Span::raw(" "));
                    continue;
                }
                if marker == Some((disc, row, col)) {
                    spans.push(Span::styled("◉", Style::new().fg(Color::Yellow).bold()));
                    continue;
                }
                let theta = 2.0 * (rho / std::f64::consts::SQRT_2).asin();
                let phi = y.atan2(x);
                let sign = if disc == 0 { 1.0 } else { -1.0 };
                // Seen from outside: the −z disc is mirrored in x.
                let u =
                    Vector3::new(sign * theta.sin() * phi.cos(), theta.sin() * phi.sin(), sign * theta.cos());
                spans.push(if s.filled[grid.cell(&u)] {
                    Span::styled("█", Style::new().fg(Color::Green))
                } else {
                    Span::styled("·", Style::new().fg(Color::Red))
                });
            }
            spans.push(if row == 0 { label(if disc == 0 { "+x" } else { "-x" }) } else { Span::raw("  ") });
        }
        lines.push(Line::from(spans));
    }
    lines
}
