//! Diagnostics in the `FILE:LINE:COL: error: MESSAGE` form that editors and
//! people read, each with its source line and a caret under the span.
//!
//! The format is a contract (tests and editors parse it), which is why it is
//! rendered here rather than in one of codespan-reporting's box styles.

use std::fmt;
use std::ops::Range;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Error,
    Note,
}

/// One message about a span of the source (byte offsets).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub span: Range<usize>,
    pub message: String,
    /// Printed after the carets.
    pub label: Option<String>,
    /// Follow-up messages, each at its own span (a note "the 'if' opened here").
    pub notes: Vec<Diagnostic>,
}

impl Diagnostic {
    pub fn error(span: Range<usize>, message: impl Into<String>) -> Diagnostic {
        Diagnostic { severity: Severity::Error, span, message: message.into(), label: None, notes: Vec::new() }
    }

    pub fn with_label(mut self, label: impl Into<String>) -> Diagnostic {
        self.label = Some(label.into());
        self
    }

    pub fn with_note(mut self, span: Range<usize>, message: impl Into<String>) -> Diagnostic {
        self.notes.push(Diagnostic {
            severity: Severity::Note,
            span,
            message: message.into(),
            label: None,
            notes: Vec::new(),
        });
        self
    }
}

/// Every diagnostic of one source file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostics {
    pub file: String,
    pub source: String,
    pub list: Vec<Diagnostic>,
}

impl Diagnostics {
    pub fn error_count(&self) -> usize {
        self.list.iter().filter(|d| d.severity == Severity::Error).count()
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        self.line_col_in(&self.line_starts(), offset)
    }

    /// The byte offset where each line starts (line 1 at 0).
    fn line_starts(&self) -> Vec<usize> {
        std::iter::once(0).chain(self.source.match_indices('\n').map(|(i, _)| i + 1)).collect()
    }

    /// [`Diagnostics::line_col`] with the line starts computed once: rendering
    /// every diagnostic stays linear in the source (counting the newlines
    /// before each one was quadratic on a long file with an error on every
    /// line; found by fuzzing).
    fn line_col_in(&self, starts: &[usize], offset: usize) -> (usize, usize) {
        let offset = floor_char_boundary(&self.source, offset.min(self.source.len()));
        let line = starts.partition_point(|&s| s <= offset);
        let col = self.source[starts[line - 1]..offset].chars().count() + 1;
        (line, col)
    }

    fn render_one(&self, d: &Diagnostic, starts: &[usize], f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (line, col) = self.line_col_in(starts, d.span.start);
        let severity = match d.severity {
            Severity::Error => "error",
            Severity::Note => "note",
        };
        writeln!(f, "{}:{line}:{col}: {severity}: {}", self.file, d.message)?;
        let start = floor_char_boundary(&self.source, d.span.start.min(self.source.len()));
        let line_start = self.source[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = self.source[start..].find('\n').map_or(self.source.len(), |i| start + i);
        let text = self.source[line_start..line_end].trim_end_matches('\r');
        let gutter = line.to_string().len();
        writeln!(f, " {line} | {text}")?;
        // Pad with the line's own tabs so the caret lines up in any terminal.
        let pad: String = self.source[line_start..start].chars().map(|c| if c == '\t' { '\t' } else { ' ' }).collect();
        let end = floor_char_boundary(&self.source, d.span.end.clamp(start, line_end));
        let width = self.source[start..end].chars().count().max(1);
        write!(f, " {:gutter$} | {pad}{}", "", "^".repeat(width))?;
        if let Some(label) = &d.label {
            write!(f, " {label}")?;
        }
        writeln!(f)?;
        for note in &d.notes {
            self.render_one(note, starts, f)?;
        }
        Ok(())
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let starts = self.line_starts();
        for d in &self.list {
            self.render_one(d, &starts, f)?;
        }
        let n = self.error_count();
        write!(f, "{n} error{} in {}", if n == 1 { "" } else { "s" }, self.file)
    }
}

impl std::error::Error for Diagnostics {}

#[cfg(test)]
mod tests {
    use super::*;

    /// line_col against counting the newlines before the offset, at every offset.
    #[test]
    fn line_col_at_every_offset() {
        let source = "mov r0, v0\n\n\té\u{1F600} add\r\nx\n".to_string();
        let d = Diagnostics { file: "t.sasm".into(), source: source.clone(), list: Vec::new() };
        for offset in 0..=source.len() + 2 {
            let o = floor_char_boundary(&source, offset.min(source.len()));
            let before = &source[..o];
            let line = before.matches('\n').count() + 1;
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            let col = source[start..o].chars().count() + 1;
            assert_eq!(d.line_col(offset), (line, col), "offset {offset}");
        }
    }
}
