//! The `shadercore` command line: assemble, disassemble and run shader programs
//! on the simulated core. Everything that touches files lives here and in the
//! batch crate; the core itself knows nothing of them.

use clap::{Parser, Subcommand};
use shadercore_core::{run_functional, RunConfig, RunResult, Stats};
use shadercore_isa::{assemble, Program};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit status for bad input (a malformed program, batch or file) or a failed run.
const EXIT_BAD_INPUT: u8 = 1;

#[derive(Parser)]
#[command(name = "shadercore", version, about = "A simulator of a SIMD GPU shader core", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Assemble a program and print its annotated listing, or its errors.
    #[command(
        after_help = "Example:\n  shadercore asm programs/diffuse.sasm\n  shadercore asm programs/diffuse.sasm --json diffuse.json"
    )]
    Asm {
        /// The program (.sasm).
        program: PathBuf,
        /// Also write the assembled form as JSON (what `disasm` and `run` read).
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Print the canonical text of an assembled program (JSON from `asm --json`).
    #[command(after_help = "Example:\n  shadercore disasm diffuse.json")]
    Disasm {
        /// The assembled program (.json).
        program: PathBuf,
    },
    /// Run a program over a batch of fragments and print what the core did.
    #[command(
        after_help = "Example:\n  shadercore run programs/diffuse.sasm --batch programs/diffuse.batch.json --lanes 8 --image diffuse.png"
    )]
    Run {
        /// The program: assembly text (.sasm) or the assembled JSON form.
        program: PathBuf,
        /// The fragment batch (JSON; see README.md for the format).
        #[arg(long, value_name = "FILE")]
        batch: PathBuf,
        /// ALU lanes sharing one instruction fetcher: 8..=64.
        #[arg(long, default_value_t = 8, value_name = "W")]
        lanes: usize,
        /// Write the outputs and statistics as JSON.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Write o0..o3 as an RGBA8 PNG (the batch needs width and height).
        #[arg(long, value_name = "FILE.png")]
        image: Option<PathBuf>,
        /// Instructions one group may issue before it is stopped as a runaway.
        #[arg(long, default_value_t = shadercore_core::run::DEFAULT_MAX_ISSUES, value_name = "N")]
        max_issues: u64,
    },
}

/// An error already worded for the user.
struct Failure(String);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Failure {
        Failure(e.to_string())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Asm { program, json } => cmd_asm(&program, json.as_deref()),
        Command::Disasm { program } => cmd_disasm(&program),
        Command::Run {
            program,
            batch,
            lanes,
            out,
            image,
            max_issues,
        } => cmd_run(
            &program,
            &batch,
            lanes,
            out.as_deref(),
            image.as_deref(),
            max_issues,
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("{message}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

fn read_text(path: &Path, what: &str) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .map_err(|e| Failure(format!("{}: cannot read the {what}: {e}", path.display())))
}

fn assemble_file(path: &Path) -> Result<shadercore_isa::Assembled, Failure> {
    let source = read_text(path, "program")?;
    assemble(&path.display().to_string(), &source).map_err(|d| Failure(d.to_string()))
}

/// Loads a program from assembly text or from the assembled JSON form.
fn load_program(path: &Path) -> Result<Program, Failure> {
    if path.extension().is_some_and(|e| e == "json") {
        let text = read_text(path, "assembled program")?;
        let program: Program = serde_json::from_str(&text).map_err(|e| {
            Failure(format!(
                "{}:{}:{}: not an assembled program: {e}",
                path.display(),
                e.line(),
                e.column()
            ))
        })?;
        if let Err(errors) = shadercore_isa::validate(&program) {
            let list: Vec<String> = errors
                .iter()
                .map(|e| format!("{}: {e}", path.display()))
                .collect();
            return Err(Failure(list.join("\n")));
        }
        Ok(program)
    } else {
        Ok(assemble_file(path)?.program)
    }
}

fn cmd_asm(path: &Path, json: Option<&Path>) -> Result<(), Failure> {
    let assembled = assemble_file(path)?;
    print!("{}", shadercore_isa::listing::listing(&assembled));
    if let Some(out) = json {
        let text = serde_json::to_string_pretty(&assembled.program)? + "\n";
        shadercore_batch::write_atomic(out, text.as_bytes())
            .map_err(|e| Failure(format!("{}: cannot write: {e}", out.display())))?;
    }
    Ok(())
}

fn cmd_disasm(path: &Path) -> Result<(), Failure> {
    let program = load_program(path)?;
    print!("{program}");
    Ok(())
}

fn cmd_run(
    program_path: &Path,
    batch_path: &Path,
    lanes: usize,
    out: Option<&Path>,
    image: Option<&Path>,
    max_issues: u64,
) -> Result<(), Failure> {
    let mut config = RunConfig::new(lanes)?;
    config.max_issues = max_issues.max(1);
    let program = load_program(program_path)?;
    let batch = shadercore_batch::load_batch(batch_path)?;
    if image.is_some() && batch.image_size.is_none() {
        return Err(Failure(format!(
            "{}: --image needs a batch with \"width\" and \"height\", and this one gives only \"fragments\"",
            batch_path.display()
        )));
    }
    let RunResult { outputs, stats } = run_functional(&program, &batch, &config)
        .map_err(|e| Failure(format!("{}: {e}", program_path.display())))?;
    // Build every output in memory first, so a failure leaves no file behind.
    let json_bytes = out.map(|_| {
        serde_json::to_string(&shadercore_batch::output_json(&outputs, &stats)).map(|s| s + "\n")
    });
    let png_bytes = match (image, batch.image_size) {
        (Some(_), Some((w, h))) => Some(shadercore_batch::image::encode_png(
            w,
            h,
            &shadercore_batch::outputs_rgba8(&outputs),
        )?),
        _ => None,
    };
    if let (Some(path), Some(bytes)) = (out, json_bytes) {
        shadercore_batch::write_atomic(path, bytes?.as_bytes())
            .map_err(|e| Failure(format!("{}: cannot write: {e}", path.display())))?;
    }
    if let (Some(path), Some(bytes)) = (image, png_bytes) {
        shadercore_batch::write_atomic(path, &bytes)
            .map_err(|e| Failure(format!("{}: cannot write: {e}", path.display())))?;
    }
    print!(
        "{}",
        stats_table(&program_path.display().to_string(), &stats)
    );
    Ok(())
}

fn stats_table(name: &str, s: &Stats) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{name}: {} fragments on {} lanes, {} groups (functional mode)",
        s.fragments, s.lanes, s.groups
    );
    let _ = writeln!(t, "  issued           {}", s.issued);
    let _ = writeln!(t, "  lane ops         {}", s.lane_ops);
    let _ = writeln!(t, "  SIMD efficiency  {:.1}%", s.simd_efficiency * 100.0);
    let _ = writeln!(
        t,
        "  branches         {} uniform, {} divergent",
        s.branches.uniform, s.branches.divergent
    );
    let _ = writeln!(
        t,
        "  texture          {} requests, {} texels",
        s.texture_requests, s.texels
    );
    if s.killed > 0 {
        let _ = writeln!(t, "  killed           {} fragments", s.killed);
    }
    let hist: Vec<String> = s
        .active_lanes_histogram
        .iter()
        .enumerate()
        .filter(|(_, &n)| n > 0)
        .map(|(k, n)| format!("{k}:{n}"))
        .collect();
    let _ = writeln!(t, "  active lanes     {}", hist.join(" "));
    let ops: Vec<String> = s.opcodes.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let _ = writeln!(t, "  opcodes          {}", ops.join(", "));
    t
}
