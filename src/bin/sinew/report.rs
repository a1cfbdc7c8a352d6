//! What a command says once its files are written: text for stdout and warning lines for
//! stderr, and the one place each is written.

use std::io::Write as _;
use std::sync::Mutex;

/// Notes made while the inputs were read (e.g. actuators an OpenSim file switches off), shown
/// after the command's own warnings.
static NOTES: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Keep a note for the end of the command (stderr, after the warnings; not with `--quiet`).
pub fn note(line: String) {
    NOTES.lock().unwrap_or_else(|e| e.into_inner()).push(line);
}

/// The notes so far (taken).
pub fn take_notes() -> Vec<String> {
    std::mem::take(&mut *NOTES.lock().unwrap_or_else(|e| e.into_inner()))
}

/// What a command has to say once its files are written: text for stdout and warning lines
/// for stderr. Neither is shown with `--quiet`.
#[derive(Default)]
pub struct Report {
    /// The table or summary, printed on stdout.
    pub stdout: String,
    /// One line each, printed on stderr after the stdout text.
    pub warnings: Vec<String>,
}

impl Report {
    pub fn text(stdout: String) -> Self {
        Report { stdout, warnings: Vec::new() }
    }
}

/// Standard output could not be written (closed pipe, full disk).
#[derive(Debug)]
pub struct StdoutError(pub std::io::Error);

impl std::fmt::Display for StdoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write to standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutError {}

/// The one place where the binary writes to stdout: all of `text`, flushed, or the error.
pub fn write_stdout(text: &str) -> std::result::Result<(), StdoutError> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).and_then(|()| out.flush()).map_err(StdoutError)
}

/// A line on stderr; a closed or full stderr is ignored (there is nowhere left to report it).
pub fn write_stderr_line(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
    let _ = err.flush();
}

/// The error and its causes on one line, each cause once: a cause whose text the message
/// already contains (an OS error that a [`sinew::SinewError`] also displays) is not repeated.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !line.contains(&c) {
            line.push_str(": ");
            line.push_str(&c);
        }
    }
    bounded_line(line)
}

/// The most characters of one error line (the messages quote their input in bounded pieces,
/// [`sinew::error::quoted`]; this is the last guard).
const MAX_ERROR_LINE_CHARS: usize = 4000;

/// `line`, cut to [`MAX_ERROR_LINE_CHARS`] characters with a note of how much was left out.
fn bounded_line(line: String) -> String {
    match line.char_indices().nth(MAX_ERROR_LINE_CHARS) {
        None => line,
        Some((end, _)) => format!("{}… ({} more characters)", &line[..end], line[end..].chars().count()),
    }
}
