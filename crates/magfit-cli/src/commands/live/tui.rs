//! The terminal UI of `magfit live`: the sphere's coverage on two discs, the numbers, the
//! verdict and the one instruction that helps most, redrawn as the board turns.
//!
//! Each disc is a hemisphere in Lambert's equal-area projection, seen from outside the
//! sphere, so that equal areas of the disc are equal areas of the sphere, as the coverage
//! cells are: a character is filled when its direction's cell holds a kept sample. The
//! marker is where the field points now in the sensor's frame.
//!
//! Keys: q quit (saves), s save now, r reset, p pause.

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

/// Disc radius in rows; a disc is twice as wide in columns, as characters are tall.
const RADIUS: i32 = 7;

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
    let outer = Block::bordered()
        .title(format!(" magfit live — {} ", s.name))
        .title_bottom(" q quit and save · s save · r reset · p pause ");
    let inner = outer.inner(area);
    f.render_widget(outer, area);
    let [top, instruction, gauge, reasons] = Layout::vertical([
        Constraint::Length(2 * RADIUS as u16 + 4),
        Constraint::Length(3),
        Constraint::Length(1),
        Constraint::Min(1),
    ])
    .areas(inner);
    let [discs, numbers] =
        Layout::horizontal([Constraint::Length(8 * RADIUS as u16 + 18), Constraint::Min(20)]).areas(top);
    f.render_widget(Paragraph::new(discs_text(s)), discs);
    f.render_widget(Paragraph::new(numbers_text(s)), numbers);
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

/// The two hemispheres side by side, with their axes named.
fn discs_text(s: &Screen) -> Vec<Line<'static>> {
    let grid = coverage_grid();
    let r = RADIUS;
    let w = 2 * r;
    let mut lines = vec![Line::from(format!(
        "{:^width$}  {:^width$}",
        "+z hemisphere (from above)",
        "−z hemisphere (from below)",
        width = (2 * w + 1) as usize + 2
    ))];
    let up = Span::styled(
        format!("{:^width$}", "+y", width = (2 * w + 1) as usize + 4),
        Style::new().fg(Color::DarkGray),
    );
    lines.push(Line::from(vec![Span::raw("  "), up.clone(), Span::raw("  "), up]));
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
        for disc in 0..2 {
            spans.push(Span::raw(if disc == 0 { "  " } else { "    " }));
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
