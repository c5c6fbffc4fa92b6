//! Property tests of the assembler: it never panics, whatever the text, and
//! disassembly round-trips: assemble(disassemble(p)) == p for generated programs.

use proptest::prelude::*;
use shadercore_isa::*;

fn reg(file: RegFile, width: u8) -> impl Strategy<Value = Reg> {
    (0..=file.size() - width).prop_map(move |i| Reg::new(file, i))
}

fn immediate() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<u32>().prop_map(f32::from_bits).prop_map(|x| if x.is_nan() { f32::NAN } else { x }),
        Just(0.0f32),
        Just(-0.0f32),
        Just(1.0f32),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::NAN),
        Just(f32::MIN_POSITIVE / 4.0),
        (-1000i32..1000).prop_map(|i| i as f32 / 8.0),
    ]
}

fn src(width: u8) -> impl Strategy<Value = Src> {
    let reg_src = (prop_oneof![reg(RegFile::Input, width), reg(RegFile::Temp, width)], any::<bool>(), any::<bool>())
        .prop_map(|(r, negate, abs)| Src { base: SrcBase::Reg(r), negate, abs });
    let const_src = (0..=(CONSTANTS - width as u16) as u8, any::<bool>(), any::<bool>())
        .prop_map(|(c, negate, abs)| Src { base: SrcBase::Const(c), negate, abs });
    prop_oneof![reg_src, const_src, immediate().prop_map(Src::imm)]
}

fn operand(kind: OperandKind) -> BoxedStrategy<Operand> {
    match kind {
        OperandKind::Dst => prop_oneof![reg(RegFile::Temp, 1), reg(RegFile::Output, 1)].prop_map(Operand::Dst).boxed(),
        OperandKind::Dst4 => prop_oneof![reg(RegFile::Temp, 4), reg(RegFile::Output, 4)].prop_map(Operand::Dst).boxed(),
        OperandKind::Src => src(1).prop_map(Operand::Src).boxed(),
        OperandKind::Src3 => src(3).prop_map(Operand::Src).boxed(),
        OperandKind::Coord2 => {
            prop_oneof![reg(RegFile::Input, 2), reg(RegFile::Temp, 2)].prop_map(|r| Operand::Src(Src::reg(r))).boxed()
        }
        OperandKind::Tex => (0..TEXTURES).prop_map(Operand::Tex).boxed(),
        OperandKind::Sampler => (0..SAMPLERS).prop_map(Operand::Sampler).boxed(),
    }
}

/// One straight-line instruction (anything but block structure and breaks).
fn simple_instruction() -> impl Strategy<Value = Instruction> {
    let ops: Vec<Opcode> = Opcode::ALL
        .iter()
        .copied()
        .filter(|o| {
            !matches!(
                o,
                Opcode::If
                    | Opcode::Else
                    | Opcode::Endif
                    | Opcode::Loop
                    | Opcode::Endloop
                    | Opcode::Break
                    | Opcode::Breakc
            )
        })
        .collect();
    proptest::sample::select(ops).prop_flat_map(|op| {
        let parts: Vec<BoxedStrategy<Operand>> = op.operands().iter().map(|&k| operand(k)).collect();
        parts.prop_map(move |operands| Instruction::new(op, operands))
    })
}

/// A well-nested block of instructions; `in_loop` allows breaks.
fn block(depth: u32, in_loop: bool) -> BoxedStrategy<Vec<Instruction>> {
    let leaf = prop::collection::vec(simple_instruction(), 0..4).boxed();
    if depth == 0 {
        return leaf;
    }
    let nested = prop_oneof![
        3 => simple_instruction().prop_map(|i| vec![i]),
        1 => (src(1), block(depth - 1, in_loop), prop::option::of(block(depth - 1, in_loop))).prop_map(|(c, then, els)| {
            let mut v = vec![Instruction::new(Opcode::If, vec![Operand::Src(c)])];
            v.extend(then);
            if let Some(e) = els {
                v.push(Instruction::new(Opcode::Else, vec![]));
                v.extend(e);
            }
            v.push(Instruction::new(Opcode::Endif, vec![]));
            v
        }),
        1 => (src(1), block(depth - 1, true)).prop_map(|(c, body)| {
            let mut v = vec![Instruction::new(Opcode::Loop, vec![]), Instruction::new(Opcode::Breakc, vec![Operand::Src(c)])];
            v.extend(body);
            v.push(Instruction::new(Opcode::Endloop, vec![]));
            v
        }),
        if in_loop { 1 } else { 0 } => Just(vec![Instruction::new(Opcode::Break, vec![])]),
    ];
    prop::collection::vec(nested, 0..5).prop_map(|parts| parts.concat()).boxed()
}

fn binding() -> impl Strategy<Value = Binding> {
    let kinds = vec![BindingKind::In, BindingKind::Const, BindingKind::Out, BindingKind::Tex, BindingKind::Sampler];
    (proptest::sample::select(kinds), "[a-z_][a-z0-9_]{0,8}").prop_flat_map(|(kind, name)| {
        let size = kind.file_size();
        (0..size).prop_flat_map(move |first| {
            let name = name.clone();
            (1..=size - first).prop_map(move |count| Binding { kind, first, count, name: name.clone() })
        })
    })
}

fn program() -> impl Strategy<Value = Program> {
    (prop::option::of("[A-Za-z_][A-Za-z0-9_]{0,10}"), prop::collection::vec(binding(), 0..4), block(3, false)).prop_map(
        |(name, mut bindings, instructions)| {
            // Names are unique per kind.
            let mut seen = std::collections::HashSet::new();
            bindings.retain(|b| seen.insert((b.kind, b.name.clone())));
            Program { name, bindings, instructions }
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn round_trips(p in program()) {
        let text = p.to_string();
        let again = assemble("generated.sasm", &text);
        prop_assert!(again.is_ok(), "the disassembly does not assemble:\n{text}\n{}", again.unwrap_err());
        prop_assert_eq!(again.unwrap().program, p);
    }

    #[test]
    fn never_panics_on_any_text(text in "\\PC{0,200}") {
        let _ = assemble("fuzz.sasm", &text);
    }

    #[test]
    fn never_panics_on_assembly_like_text(
        lines in prop::collection::vec("[ \t]*[a-z.<|-]{0,8}[ \t]+[rvoctsbl0-9\\[\\]().,|\\- \t;/]{0,30}", 0..20)
    ) {
        let _ = assemble("fuzz.sasm", &lines.join("\n"));
    }

    #[test]
    fn never_panics_on_mutated_programs(
        p in program(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0..3u8, proptest::sample::select(vec![
            ' ', ',', '[', ']', '(', ')', '|', '-', '.', ';', '\n', 'r', 'v', 'o', '9', 'é', '\t', 'l', '0',
        ])), 1..8),
    ) {
        let mut chars: Vec<char> = p.to_string().chars().collect();
        for (at, kind, c) in edits {
            if chars.is_empty() { chars.push(c); continue; }
            let i = at.index(chars.len());
            match kind {
                0 => { chars.remove(i); }
                1 => chars.insert(i, c),
                _ => chars[i] = c,
            }
        }
        let text: String = chars.into_iter().collect();
        match assemble("mutated.sasm", &text) {
            // Whatever assembles must still round-trip.
            Ok(a) => {
                let again = assemble("again.sasm", &a.program.to_string()).expect("disassembly assembles");
                prop_assert_eq!(again.program, a.program);
            }
            Err(d) => {
                let rendered = d.to_string();
                prop_assert!(rendered.contains("error:"), "{}", rendered);
                prop_assert!(d.error_count() >= 1);
            }
        }
    }
}

#[test]
fn validate_accepts_what_assembles() {
    let a = assemble("t.sasm", "if v0\nloop\nbreakc r1\nendloop\nelse\nkill\nendif\nmov o0, l(1)\n").unwrap();
    assert!(validate(&a.program).is_ok());
}

#[test]
fn validate_rejects_bad_json_programs() {
    // A program from JSON bypasses the parser: validation must catch what the parser would.
    let bad = Program {
        name: None,
        bindings: vec![],
        instructions: vec![
            Instruction::new(Opcode::Mul, vec![Operand::Dst(Reg::new(RegFile::Input, 0)), Operand::Src(Src::imm(1.0))]),
            Instruction::new(Opcode::Endif, vec![]),
        ],
    };
    let errors = validate(&bad).unwrap_err();
    let text: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
    assert_eq!(
        text,
        vec!["instructions[0]: 'mul' takes 3 operands, found 2", "instructions[1]: 'endif' without a matching opener"]
    );
}
