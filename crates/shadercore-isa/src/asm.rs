//! The assembler: text to [`Program`], collecting every error in one pass.

use crate::check::{check_operand, describe_flow_error};
use crate::diag::{Diagnostic, Diagnostics};
use crate::flow::{self, FlowError};
use crate::op::{Opcode, OperandKind};
use crate::program::*;
use std::ops::Range;

/// Where each instruction came from, for listings and for errors found later.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SourceMap {
    /// The span of each instruction's text (mnemonic to last operand).
    pub instructions: Vec<Range<usize>>,
    /// The 1-based line of each instruction.
    pub lines: Vec<usize>,
}

/// A program with the source it came from.
#[derive(Clone, Debug)]
pub struct Assembled {
    pub program: Program,
    pub source_map: SourceMap,
    pub file: String,
    pub source: String,
}

/// Assembles `source`; `file` names it in diagnostics.
pub fn assemble(file: &str, source: &str) -> Result<Assembled, Diagnostics> {
    let mut asm = Assembler {
        program: Program::default(),
        map: SourceMap::default(),
        errors: Vec::new(),
        skeleton: Vec::new(),
        skeleton_spans: Vec::new(),
    };
    let mut offset = 0;
    for (lineno, raw_line) in source.split('\n').enumerate() {
        asm.line(raw_line, offset, lineno + 1);
        offset += raw_line.len() + 1;
    }
    if asm.program.instructions.len() > MAX_INSTRUCTIONS {
        asm.errors.push(Diagnostic::error(
            asm.map.instructions[MAX_INSTRUCTIONS].clone(),
            format!("the program has more than {MAX_INSTRUCTIONS} instructions"),
        ));
    }
    // Block structure is checked on every line with a known opcode, even one
    // whose operands failed, so one pass reports both kinds of mistakes.
    if asm.skeleton.len() <= MAX_INSTRUCTIONS {
        if let Err(flow_errors) = flow::analyze(&asm.skeleton) {
            for e in flow_errors {
                asm.errors.push(asm.flow_diagnostic(&e, source.len()));
            }
        }
    }
    if asm.errors.is_empty() {
        Ok(Assembled { program: asm.program, source_map: asm.map, file: file.to_string(), source: source.to_string() })
    } else {
        asm.errors.sort_by_key(|d| d.span.start);
        Err(Diagnostics { file: file.to_string(), source: source.to_string(), list: asm.errors })
    }
}

struct Assembler {
    program: Program,
    map: SourceMap,
    errors: Vec<Diagnostic>,
    /// Every line with a known opcode, operands dropped: the block structure.
    skeleton: Vec<Instruction>,
    skeleton_spans: Vec<Range<usize>>,
}

/// A register-like token before it is checked against an operand kind.
#[derive(Clone, Copy, Debug)]
enum Token {
    Reg(RegFile, u32),
    Tex(u32),
    Sampler(u32),
    Const(u32, u32),
    Imm(f32),
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Splits `text` (starting at byte `base` of the source) at top-level commas.
fn split_commas(text: &str, base: usize) -> Vec<(&str, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, c) in text.char_indices() {
        if c == ',' {
            out.push((&text[start..i], base + start));
            start = i + 1;
        }
    }
    out.push((&text[start..], base + start));
    out
}

/// Trims `text`, moving `base` to its new start.
fn trim_at(text: &str, base: usize) -> (&str, usize) {
    let lead = text.len() - text.trim_start().len();
    (text.trim(), base + lead)
}

fn strip_comment(line: &str) -> &str {
    let semi = line.find(';');
    let slashes = line.find("//");
    let cut = match (semi, slashes) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => line.len(),
    };
    &line[..cut]
}

fn parse_number(text: &str) -> Option<f32> {
    let t = text.trim();
    if t.is_empty() || t.starts_with('+') && t[1..].starts_with(['+', '-']) {
        return None;
    }
    let lower = t.to_ascii_lowercase();
    // Accept the forms the disassembler writes and what people type; reject Rust-only spellings.
    let body = lower.trim_start_matches(['+', '-']);
    if !(body.starts_with(|c: char| c.is_ascii_digit() || c == '.')
        || body == "inf"
        || body == "infinity"
        || body == "nan")
    {
        return None;
    }
    let value: f32 = lower.parse().ok()?;
    Some(if value.is_nan() { f32::NAN } else { value })
}

fn parse_index(text: &str) -> Option<u32> {
    if text.is_empty() || text.len() > 9 || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    text.parse().ok()
}

impl Assembler {
    fn err(&mut self, span: Range<usize>, message: impl Into<String>) {
        self.errors.push(Diagnostic::error(span, message));
    }

    fn line(&mut self, raw: &str, offset: usize, lineno: usize) {
        let raw = raw.strip_suffix('\r').unwrap_or(raw);
        let code = strip_comment(raw);
        let (text, start) = trim_at(code, offset);
        if text.is_empty() {
            return;
        }
        let span = start..start + text.len();
        if let Some(rest) = text.strip_prefix('<') {
            match rest.strip_suffix(">:") {
                Some(name) if !name.trim().is_empty() && !name.contains(['<', '>']) => {
                    if self.program.name.is_some()
                        || !self.program.instructions.is_empty()
                        || !self.program.bindings.is_empty()
                    {
                        self.err(
                            span,
                            "a program name header '<name>:' must come first, before any directive or instruction, and only once",
                        );
                    } else {
                        self.program.name = Some(name.trim().to_string());
                    }
                }
                _ => {
                    self.err(span, format!("expected a program name header such as '<diffuseShader>:', found '{text}'"))
                }
            }
            return;
        }
        if text.starts_with('.') {
            self.directive(text, start);
            return;
        }
        let mnemonic_len = text.find(|c: char| c.is_whitespace()).unwrap_or(text.len());
        let mnemonic = &text[..mnemonic_len];
        let mspan = start..start + mnemonic_len;
        if mnemonic.ends_with(':') {
            self.err(
                mspan,
                format!("labels such as '{mnemonic}' are not supported: use if/else/endif and loop/endloop"),
            );
            return;
        }
        let Some(opcode) = Opcode::from_mnemonic(mnemonic) else {
            let mut d = Diagnostic::error(mspan, format!("unknown opcode '{mnemonic}'"));
            if let Some(best) = suggest(mnemonic) {
                d = d.with_label(format!("did you mean '{best}'?"));
            } else {
                d = d.with_label("not an opcode of the ISA (see isa/README.md)");
            }
            self.errors.push(d);
            return;
        };
        self.skeleton.push(Instruction::new(opcode, Vec::new()));
        self.skeleton_spans.push(span.clone());
        let (rest, rest_start) = trim_at(&text[mnemonic_len..], start + mnemonic_len);
        let pieces: Vec<(&str, usize)> = if rest.is_empty() {
            Vec::new()
        } else {
            split_commas(rest, rest_start).into_iter().map(|(t, b)| trim_at(t, b)).collect()
        };
        let kinds = opcode.operands();
        if pieces.len() != kinds.len() {
            let usage = usage(opcode);
            let s = if pieces.len() > kinds.len() {
                let (t, b) = pieces[kinds.len()];
                b..b + t.len().max(1)
            } else {
                span.end..span.end + 1
            };
            let found = pieces.len();
            self.errors.push(
                Diagnostic::error(
                    s,
                    format!(
                        "'{opcode}' takes {} operand{}, found {found}",
                        kinds.len(),
                        if kinds.len() == 1 { "" } else { "s" }
                    ),
                )
                .with_label(format!("usage: {usage}")),
            );
            return;
        }
        let mut operands = Vec::with_capacity(kinds.len());
        let mut ok = true;
        for (&(piece, base), &kind) in pieces.iter().zip(kinds) {
            match self.operand(piece, base, kind) {
                Some(op) => operands.push(op),
                None => ok = false,
            }
        }
        if ok {
            self.program.instructions.push(Instruction::new(opcode, operands));
            self.map.instructions.push(span);
            self.map.lines.push(lineno);
        }
    }

    fn operand(&mut self, text: &str, base: usize, kind: OperandKind) -> Option<Operand> {
        let span = base..base + text.len().max(1);
        if text.is_empty() {
            self.err(span, format!("missing operand: expected {}", kind.describe()));
            return None;
        }
        let mut t = text;
        let mut negate = false;
        let mut abs = false;
        if let Some(rest) = t.strip_prefix('-') {
            negate = true;
            t = rest.trim_start();
        }
        if t.starts_with('|') {
            match t.strip_prefix('|').and_then(|x| x.strip_suffix('|')) {
                Some(inner) => {
                    abs = true;
                    t = inner.trim();
                }
                None => {
                    self.err(span, format!("unclosed '|' in '{text}': write |x| for the absolute value"));
                    return None;
                }
            }
        }
        let token = match self.token(t) {
            Ok(tok) => tok,
            Err(msg) => {
                self.err(span, format!("{msg}: expected {}", kind.describe()));
                return None;
            }
        };
        let operand = match token {
            Token::Imm(v) => {
                // Fold modifiers into the value, so an immediate has one spelling.
                let mut v = if abs { v.abs() } else { v };
                if negate {
                    v = -v;
                }
                if v.is_nan() {
                    v = f32::NAN;
                }
                Operand::Src(Src::imm(v))
            }
            Token::Const(buffer, index) => {
                if buffer != 0 {
                    self.err(span, format!("cb{buffer} does not exist: the constant buffer is cb0"));
                    return None;
                }
                if index >= CONSTANTS as u32 {
                    self.err(span, format!("cb0[{index}] does not exist: constants are cb0[0..255]"));
                    return None;
                }
                Operand::Src(Src { base: SrcBase::Const(index as u8), negate, abs })
            }
            Token::Reg(file, index) => {
                if index >= file.size() as u32 {
                    self.err(span, format!("{}{index} does not exist: {}", file.prefix(), file.describe()));
                    return None;
                }
                let reg = Reg::new(file, index as u8);
                if matches!(kind, OperandKind::Dst | OperandKind::Dst4) {
                    if negate || abs {
                        self.err(span, "a destination cannot have '-' or '|x|' modifiers");
                        return None;
                    }
                    Operand::Dst(reg)
                } else {
                    Operand::Src(Src { base: SrcBase::Reg(reg), negate, abs })
                }
            }
            Token::Tex(i) | Token::Sampler(i) => {
                let is_tex = matches!(token, Token::Tex(_));
                let (limit, name) =
                    if is_tex { (TEXTURES, "textures are t0..t7") } else { (SAMPLERS, "samplers are s0..s7") };
                if i >= limit as u32 {
                    self.err(span, format!("{}{i} does not exist: {name}", if is_tex { 't' } else { 's' }));
                    return None;
                }
                if negate || abs {
                    self.err(span, "a texture or sampler cannot have modifiers");
                    return None;
                }
                if is_tex {
                    Operand::Tex(i as u8)
                } else {
                    Operand::Sampler(i as u8)
                }
            }
        };
        match check_operand(kind, &operand) {
            Ok(()) => Some(operand),
            Err(message) => {
                self.err(span, message);
                None
            }
        }
    }

    fn token(&self, t: &str) -> Result<Token, String> {
        if let Some(inner) = t.strip_prefix("l(").or_else(|| t.strip_prefix("L(")) {
            return match inner.strip_suffix(')') {
                Some(num) => parse_number(num).map(Token::Imm).ok_or_else(|| format!("'{num}' is not a number")),
                None => Err(format!("unclosed immediate '{t}'")),
            };
        }
        if let Some(v) = parse_number(t) {
            return Ok(Token::Imm(v));
        }
        let lower = t.to_ascii_lowercase();
        if let Some(rest) = lower.strip_prefix("cb") {
            if let Some(open) = rest.find('[') {
                let buffer = parse_index(&rest[..open]);
                let index = rest[open + 1..].strip_suffix(']').map(str::trim).and_then(parse_index);
                if let (Some(b), Some(i)) = (buffer, index) {
                    return Ok(Token::Const(b, i));
                }
            }
            return Err(format!("'{t}' is not a constant: write cb0[INDEX]"));
        }
        let mut chars = lower.chars();
        let prefix = chars.next();
        let index = parse_index(chars.as_str());
        match (prefix, index) {
            (Some('v'), Some(i)) => Ok(Token::Reg(RegFile::Input, i)),
            (Some('r'), Some(i)) => Ok(Token::Reg(RegFile::Temp, i)),
            (Some('o'), Some(i)) => Ok(Token::Reg(RegFile::Output, i)),
            (Some('t'), Some(i)) => Ok(Token::Tex(i)),
            (Some('s'), Some(i)) => Ok(Token::Sampler(i)),
            _ => Err(format!("'{t}' is not an operand")),
        }
    }

    fn directive(&mut self, text: &str, start: usize) {
        let words: Vec<(&str, usize)> = {
            let mut v = Vec::new();
            let mut i = 0;
            let bytes = text.as_bytes();
            while i < bytes.len() {
                while i < bytes.len() && bytes[i].is_ascii_whitespace() {
                    i += 1;
                }
                let s = i;
                while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
                    i += 1;
                }
                if s < i {
                    v.push((&text[s..i], start + s));
                }
            }
            v
        };
        let (name, name_at) = words[0];
        let dspan = name_at..name_at + name.len();
        let Some(kind) = BindingKind::from_directive(name) else {
            let known = [".in", ".const", ".out", ".tex", ".sampler"];
            let best = known.iter().min_by_key(|k| strsim::levenshtein(k, name)).copied();
            let mut d = Diagnostic::error(dspan, format!("unknown directive '{name}'"));
            d = match best {
                Some(b) if strsim::levenshtein(b, name) <= 2 => d.with_label(format!("did you mean '{b}'?")),
                _ => d.with_label("directives are .in, .const, .out, .tex and .sampler"),
            };
            self.errors.push(d);
            return;
        };
        let example = match kind {
            BindingKind::In => ".in v0..v2 normal",
            BindingKind::Const => ".const cb0[0..2] light_dir",
            BindingKind::Out => ".out o0..o3 color",
            BindingKind::Tex => ".tex t0 albedo",
            BindingKind::Sampler => ".sampler s0 linear",
        };
        if words.len() != 3 {
            let end = start + text.len();
            self.errors.push(
                Diagnostic::error(
                    start..end,
                    format!(
                        "'{name}' takes a register range and a name, found {} word{}",
                        words.len() - 1,
                        if words.len() == 2 { "" } else { "s" }
                    ),
                )
                .with_label(format!("for example '{example}'")),
            );
            return;
        }
        let (range, range_at) = words[1];
        let (label, label_at) = words[2];
        let rspan = range_at..range_at + range.len();
        let parsed = self.binding_range(kind, range);
        let Some((first, last)) = parsed else {
            self.errors.push(
                Diagnostic::error(rspan, format!("'{range}' is not a {} range", kind.directive()))
                    .with_label(format!("for example '{example}'")),
            );
            return;
        };
        if last < first || last as u32 >= kind.file_size() as u32 {
            self.errors.push(Diagnostic::error(
                rspan,
                format!(
                    "'{range}' is not a range of existing registers: {} covers {}..{}",
                    kind.directive(),
                    kind.register_name(0),
                    kind.register_name(kind.file_size() - 1)
                ),
            ));
            return;
        }
        if !is_ident(label) {
            self.err(
                label_at..label_at + label.len(),
                format!("'{label}' is not a name: use letters, digits and '_', starting with a letter"),
            );
            return;
        }
        if self.program.bindings.iter().any(|b| b.name == label && b.kind == kind) {
            self.err(
                label_at..label_at + label.len(),
                format!("'{label}' is already bound by an earlier {} directive", kind.directive()),
            );
            return;
        }
        self.program.bindings.push(Binding { kind, first, count: last - first + 1, name: label.to_string() });
    }

    /// Parses `v0..v2`, `v4`, `cb0[0..2]`, `cb0[3]`, `t0`, `s1` as an inclusive range.
    fn binding_range(&self, kind: BindingKind, text: &str) -> Option<(u16, u16)> {
        let lower = text.to_ascii_lowercase();
        if kind == BindingKind::Const {
            let inner = lower.strip_prefix("cb0[")?.strip_suffix(']')?;
            let (a, b) = inner.split_once("..").unwrap_or((inner, inner));
            return Some((parse_index(a.trim())?.try_into().ok()?, parse_index(b.trim())?.try_into().ok()?));
        }
        let prefix = match kind {
            BindingKind::In => "v",
            BindingKind::Out => "o",
            BindingKind::Tex => "t",
            BindingKind::Sampler => "s",
            BindingKind::Const => unreachable!("handled above"),
        };
        let (a, b) = lower.split_once("..").unwrap_or((&lower, &lower));
        let a = parse_index(a.strip_prefix(prefix)?)?;
        let b = parse_index(b.strip_prefix(prefix)?)?;
        Some((a.try_into().ok()?, b.try_into().ok()?))
    }

    fn flow_diagnostic(&self, e: &FlowError, source_len: usize) -> Diagnostic {
        let spans = &self.skeleton_spans;
        let mnemonic_span = |pc: usize| {
            let s = spans[pc].clone();
            let len = self.skeleton[pc].opcode.mnemonic().len().min(s.len());
            s.start..s.start + len
        };
        let (pc, message) = describe_flow_error(e, &self.skeleton);
        let message = message.replace(" at instruction ", " at instruction #");
        let mut d = Diagnostic::error(mnemonic_span(pc), strip_pc(&message));
        match *e {
            FlowError::Unclosed { open } => {
                let closer = if self.skeleton[open].opcode == Opcode::Loop { "endloop" } else { "endif" };
                d = d.with_note(source_len..source_len, format!("the program ends here without the '{closer}'"));
            }
            FlowError::Mismatched { open, .. } => {
                d = d.with_note(
                    mnemonic_span(open),
                    format!("the '{}' it would close opened here", self.skeleton[open].opcode),
                );
            }
            FlowError::DuplicateElse { open, .. } => {
                d = d.with_note(mnemonic_span(open), "the 'if' opened here");
            }
            _ => {}
        }
        d
    }
}

/// Flow messages name instructions by index; in source diagnostics the note shows the place instead.
fn strip_pc(message: &str) -> String {
    match message.find(" at instruction #") {
        Some(i) => format!("{} here", &message[..i]),
        None => message.to_string(),
    }
}

/// The nearest spelling to an unknown mnemonic, if one is close.
pub fn suggest(word: &str) -> Option<&'static str> {
    let lower = word.to_ascii_lowercase();
    let chars = lower.chars().count();
    Opcode::spellings()
        // The distance is at least the difference in length: skip the
        // quadratic distance for spellings that cannot be within 2 (a long
        // junk word on every line made assembling slow; found by fuzzing).
        .filter(|(s, _)| chars.abs_diff(s.len()) <= 2)
        .map(|(s, _)| (strsim::damerau_levenshtein(&lower, s), s))
        .filter(|&(d, s)| d <= 2 && d < s.len())
        .min()
        .map(|(_, s)| s)
}

/// How an opcode is written, from its signature.
pub fn usage(opcode: Opcode) -> String {
    let mut srcs = ["a", "b", "c"].into_iter();
    let parts: Vec<String> = opcode
        .operands()
        .iter()
        .map(|k| match k {
            OperandKind::Dst | OperandKind::Dst4 => "d".to_string(),
            OperandKind::Src | OperandKind::Src3 => srcs.next().unwrap_or("x").to_string(),
            OperandKind::Coord2 => "c".to_string(),
            OperandKind::Tex => "tN".to_string(),
            OperandKind::Sampler => "sN".to_string(),
        })
        .collect();
    if parts.is_empty() {
        opcode.mnemonic().to_string()
    } else {
        format!("{} {}", opcode.mnemonic(), parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::suggest;

    /// The length filter in `suggest` keeps every spelling within distance 2.
    #[test]
    fn suggestions_within_two_edits() {
        assert_eq!(suggest("mvo"), Some("mov"));
        assert_eq!(suggest("SAMPEL"), Some("sample"));
        assert_eq!(suggest("sample_"), Some("sample"));
        assert_eq!(suggest("endlop"), Some("endloop"));
        assert_eq!(suggest("brk"), Some("break"));
        // Far longer than any spelling (the fuzzer's slow unit): no suggestion.
        assert_eq!(suggest(&"\0".repeat(5000)), None);
        assert_eq!(suggest(&"é".repeat(9)), None);
    }
}
