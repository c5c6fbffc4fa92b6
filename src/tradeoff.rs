//! `shadercore tradeoff`: every requested combination of fidelity mode,
//! precision and filter, each timed (median of repeated runs) and compared:
//! speed against the full cycle-level f32 run, cycle statistics against the
//! cycle-level run of the same precision and filter, the image against the
//! f64 reference renderer.

use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::fidelity::{analytical, sampled, Estimate, SampleConfig};
use shadercore_core::{run_kernel, Kernel, Outputs, Precision, RunConfig};
use shadercore_scene::render::{compose, prepare_keeping_all, prepare_to_shade_on, Prepared, RenderOptions};
use shadercore_scene::scene::{Scene, TextureSource};
use shadercore_texture::{Filter, MipMode};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeName {
    Functional,
    Analytical,
    Sampled,
    Cycle,
}

impl ModeName {
    pub fn name(self) -> &'static str {
        match self {
            ModeName::Functional => "functional",
            ModeName::Analytical => "analytical",
            ModeName::Sampled => "sampled",
            ModeName::Cycle => "cycle",
        }
    }
}

/// A filter override: the scene's own samplers, or one filter for all.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterChoice {
    AsIs,
    Nearest,
    Bilinear,
    Trilinear,
}

impl FilterChoice {
    pub const ALL: [FilterChoice; 4] =
        [FilterChoice::AsIs, FilterChoice::Nearest, FilterChoice::Bilinear, FilterChoice::Trilinear];

    /// The choice named `name`, given to flag `flag` (which the error names).
    pub fn parse(flag: &str, name: &str) -> Result<FilterChoice, String> {
        FilterChoice::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| format!("{flag}: '{name}' is not a filter: expected as-is, nearest, bilinear or trilinear"))
    }

    pub fn name(self) -> &'static str {
        match self {
            FilterChoice::AsIs => "as-is",
            FilterChoice::Nearest => "nearest",
            FilterChoice::Bilinear => "bilinear",
            FilterChoice::Trilinear => "trilinear",
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub mode: &'static str,
    pub precision: &'static str,
    pub filter: &'static str,
    pub time_ms: f64,
    pub fragments_per_s: f64,
    pub speedup_vs_cycle_f32: f64,
    pub cycles: Option<f64>,
    pub cycles_true: Option<u64>,
    pub cycle_error: Option<f64>,
    pub interval: Option<(f64, f64)>,
    pub interval_covers: Option<bool>,
    pub utilization_error: Option<f64>,
    /// The largest error of a stall reason, relative to the true cycles.
    pub stall_error: Option<f64>,
    pub image_max_abs: Option<f64>,
    pub image_rmse: Option<f64>,
    pub image_psnr: Option<f64>,
    pub pixels_off: Option<usize>,
    pub texels_per_fragment: f64,
}

/// What one configuration's run produced.
struct Outcome {
    seconds: f64,
    image: Vec<[f32; 4]>,
    covered: Vec<bool>,
    fragments: u64,
    texels: u64,
    issued: u64,
    cycles: Option<Estimate>,
    utilization: Option<f64>,
    stalls: Option<Vec<(String, f64)>>,
}

pub fn with_filter(scene: &Scene, f: FilterChoice) -> Scene {
    let mut s = scene.clone();
    if f == FilterChoice::AsIs {
        return s;
    }
    for m in &mut s.materials {
        let shadow: Vec<String> = m
            .textures
            .iter()
            .filter(|(_, t)| matches!(t, TextureSource::ShadowMap(_)))
            .map(|(n, _)| n.clone())
            .collect();
        for (name, sampler) in &mut m.samplers {
            if sampler.compare.is_some() || shadow.contains(name) {
                continue;
            }
            (sampler.mag, sampler.min, sampler.mip) = match f {
                FilterChoice::Nearest => (Filter::Nearest, Filter::Nearest, MipMode::None),
                FilterChoice::Bilinear => (Filter::Bilinear, Filter::Bilinear, MipMode::None),
                _ => (Filter::Bilinear, Filter::Bilinear, MipMode::Linear),
            };
        }
    }
    s
}

fn run_once(
    scene: &Scene,
    prepared: &Prepared,
    mode: ModeName,
    run: &RunConfig,
    cycle: &CycleConfig,
    sample: &SampleConfig,
) -> Result<Outcome, String> {
    let start = Instant::now();
    let mut outputs: Vec<Option<Outputs>> = Vec::new();
    let (mut fragments, mut texels, mut issued, mut lane_ops) = (0u64, 0u64, 0u64, 0u64);
    let mut cyc: Option<(f64, f64, f64)> = None;
    let mut stalls: Vec<(String, f64)> = Vec::new();
    for d in &prepared.draws {
        if d.fragments.is_empty() {
            outputs.push(None);
            continue;
        }
        let program =
            prepared.programs[d.material].as_ref().ok_or("internal error: a draw's program was not compiled")?;
        let kernel = Kernel::compile(program, &d.batch).map_err(|e| format!("{e:?}"))?;
        let (o, s, est) = match mode {
            ModeName::Cycle => {
                let r = run_cycle(&kernel, &d.batch, run, cycle, &mut NoObserver).map_err(|e| e.to_string())?;
                let st = r.cycle.stall_cycles;
                let named = [
                    ("texture_wait", st.texture_wait),
                    ("texture_queue", st.texture_queue),
                    ("alu_wait", st.alu_wait),
                    ("drain", st.drain),
                    ("launch", st.launch),
                    ("switch", st.switch),
                ];
                let c = r.cycle.cycles as f64;
                (r.outputs, r.stats, Some((Estimate::exact(c), named.map(|(k, v)| (k.to_string(), v as f64)).to_vec())))
            }
            _ => {
                let r = run_kernel(&kernel, &d.batch, run).map_err(|e| e.to_string())?;
                let e = match mode {
                    ModeName::Analytical => Some(analytical(&kernel, &r.stats, cycle)),
                    ModeName::Sampled => {
                        Some(sampled(&kernel, &d.batch, &r.stats, run, cycle, sample).map_err(|e| e.to_string())?)
                    }
                    _ => None,
                };
                let est = e.map(|e| (e.cycles, e.stall_cycles.iter().map(|(k, v)| (k.clone(), v.value)).collect()));
                (r.outputs, r.stats, est)
            }
        };
        fragments += s.fragments as u64;
        texels += s.texels;
        issued += s.issued;
        lane_ops += s.lane_ops;
        if let Some((c, st)) = est {
            let acc = cyc.get_or_insert((0.0, 0.0, 0.0));
            // Draws run one after another: values add; interval half-widths add in quadrature.
            acc.0 += c.value;
            acc.1 += (c.value - c.low).powi(2);
            acc.2 += (c.high - c.value).powi(2);
            for (k, v) in st {
                match stalls.iter_mut().find(|(n, _)| *n == k) {
                    Some(x) => x.1 += v,
                    None => stalls.push((k, v)),
                }
            }
        }
        outputs.push(Some(o));
    }
    let (image, covered) = compose(scene, prepared, &outputs);
    let seconds = start.elapsed().as_secs_f64();
    let _ = lane_ops;
    let cycles = cyc.map(|(v, lo, hi)| Estimate { value: v, low: v - lo.sqrt(), high: v + hi.sqrt() });
    let utilization = cycles.map(|c| issued as f64 / c.value);
    Ok(Outcome {
        seconds,
        image,
        covered,
        fragments,
        texels,
        issued,
        cycles,
        utilization,
        stalls: if mode == ModeName::Functional { None } else { Some(stalls) },
    })
}

/// The cycle-level run's cycles, utilization and stalls, the truth other modes are compared with.
type Truth = (u64, f64, Vec<(String, f64)>);

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub struct Request {
    pub modes: Vec<ModeName>,
    pub precisions: Vec<Precision>,
    pub filters: Vec<FilterChoice>,
    pub reps: usize,
}

/// Runs every combination on a scene.
pub fn tradeoff_scene(
    scene: &Scene,
    req: &Request,
    run: RunConfig,
    cycle: CycleConfig,
    sample: SampleConfig,
) -> Result<Vec<Row>, String> {
    let base_opts = RenderOptions { run, cycle: Some(cycle), raster: Default::default() };
    let reference_prepared = prepare_keeping_all(scene, &base_opts)?;
    let reference = shadercore_reference::scenes::reference_image(scene, &reference_prepared)?;
    let mut rows = Vec::new();
    let mut baseline_seconds: Option<f64> = None;
    // The baseline (cycle, f32, as-is) first, then every combination.
    let mut combos = vec![(ModeName::Cycle, Precision::F32, FilterChoice::AsIs)];
    for &f in &req.filters {
        for &p in &req.precisions {
            for &m in &req.modes {
                if !combos.contains(&(m, p, f)) {
                    combos.push((m, p, f));
                }
            }
        }
    }
    let mut truths: Vec<((Precision, FilterChoice), Truth)> = Vec::new();
    for (m, p, f) in combos {
        let s = with_filter(scene, f);
        let r = RunConfig { precision: p, ..run };
        // Shaded and composed only: the batches take the fragments' values.
        let options = RenderOptions { run: r, cycle: Some(cycle), raster: Default::default() };
        let prepared = prepare_to_shade_on(&s, &options, None)?;
        let mut times = Vec::new();
        let mut last = None;
        // One unmeasured run first, so caches and allocations are warm for every row alike.
        run_once(&s, &prepared, m, &r, &cycle, &sample)?;
        for _ in 0..req.reps.max(1) {
            let o = run_once(&s, &prepared, m, &r, &cycle, &sample)?;
            times.push(o.seconds);
            last = Some(o);
        }
        let o = last.ok_or("internal error: no repetition ran")?;
        let t = median(times);
        if baseline_seconds.is_none() {
            baseline_seconds = Some(t);
        }
        // The truth for cycle figures: the cycle run of this precision and filter.
        let truth = match truths.iter().find(|(k, _)| *k == (p, f)) {
            Some((_, v)) => v.clone(),
            None => {
                let c = if m == ModeName::Cycle {
                    None
                } else {
                    Some(run_once(&s, &prepared, ModeName::Cycle, &r, &cycle, &sample)?)
                };
                let c = c.as_ref().unwrap_or(&o);
                let v = (
                    c.cycles.map_or(0, |e| e.value as u64),
                    c.utilization.unwrap_or(0.0),
                    c.stalls.clone().unwrap_or_default(),
                );
                truths.push(((p, f), v.clone()));
                v
            }
        };
        let (true_cycles, true_util, true_stalls) = truth;
        let cycle_error = o.cycles.map(|e| (e.value - true_cycles as f64).abs() / true_cycles.max(1) as f64);
        let stall_error = o.stalls.as_ref().map(|st| {
            st.iter()
                .map(|(k, v)| {
                    let t = true_stalls.iter().find(|(n, _)| n == k).map_or(0.0, |x| x.1);
                    (v - t).abs() / true_cycles.max(1) as f64
                })
                .fold(0.0, f64::max)
        });
        // Image error against the f64 reference over the covered pixels.
        let mut errs = Vec::new();
        for (i, r) in reference.iter().enumerate() {
            if let (true, Some(r)) = (o.covered[i], r) {
                errs.push(shadercore_reference::scenes::pixel_error(o.image[i], r));
            }
        }
        let (max_abs, rmse, off) = if errs.is_empty() {
            (None, None, None)
        } else {
            let m = errs.iter().cloned().fold(0.0, f64::max);
            let r = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
            (Some(m), Some(r), Some(errs.iter().filter(|&&e| e > 1.0 / 255.0).count()))
        };
        rows.push(Row {
            mode: m.name(),
            precision: p.name(),
            filter: f.name(),
            time_ms: t * 1e3,
            fragments_per_s: o.fragments as f64 / t,
            speedup_vs_cycle_f32: baseline_seconds.unwrap_or(t) / t,
            cycles: o.cycles.map(|e| e.value),
            cycles_true: (m != ModeName::Functional).then_some(true_cycles),
            cycle_error,
            interval: o.cycles.filter(|_| m == ModeName::Sampled).map(|e| (e.low, e.high)),
            interval_covers: o.cycles.filter(|_| m == ModeName::Sampled).map(|e| e.covers(true_cycles as f64)),
            utilization_error: o.utilization.map(|u| (u - true_util).abs()),
            stall_error,
            image_max_abs: max_abs,
            image_rmse: rmse,
            image_psnr: rmse.map(|r| if r == 0.0 { f64::INFINITY } else { 20.0 * (1.0 / r).log10() }),
            pixels_off: off,
            texels_per_fragment: o.texels as f64 / o.fragments.max(1) as f64,
        });
        let _ = o.issued;
    }
    Ok(rows)
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.digits$}"))
}

pub fn table(rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "mode        prec  filter     time ms  Mfrag/s  speed-up   cycles err  95% covers  util err  stall err  img max   RMSE     PSNR  px>1/255  texels/frag"
    );
    for r in rows {
        let _ = writeln!(
            t,
            "{:<11} {:<5} {:<9} {:>8.2} {:>8.2} {:>8.2}x {:>11} {:>11} {:>9} {:>10} {:>8} {:>7} {:>8} {:>9} {:>11.2}",
            r.mode,
            r.precision,
            r.filter,
            r.time_ms,
            r.fragments_per_s / 1e6,
            r.speedup_vs_cycle_f32,
            r.cycle_error.map_or("-".into(), |e| format!("{:.2}%", e * 100.0)),
            r.interval_covers.map_or("-".into(), |c| if c { "yes".to_string() } else { "NO".to_string() }),
            r.utilization_error.map_or("-".into(), |e| format!("{:.4}", e)),
            r.stall_error.map_or("-".into(), |e| format!("{:.2}%", e * 100.0)),
            opt(r.image_max_abs.map(|e| e * 255.0), 2),
            opt(r.image_rmse, 5),
            opt(r.image_psnr, 1),
            r.pixels_off.map_or("-".into(), |n| n.to_string()),
            r.texels_per_fragment
        );
    }
    let _ = writeln!(
        t,
        "(img max in 1/255 steps; cycle figures against the cycle-level run of the same precision and filter)"
    );
    t
}

pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from("mode,precision,filter,time_ms,fragments_per_s,speedup_vs_cycle_f32,cycles,cycles_true,cycle_error,interval_low,interval_high,interval_covers,utilization_error,stall_error,image_max_abs,image_rmse,image_psnr,pixels_off,texels_per_fragment\n");
    let o = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.mode,
            r.precision,
            r.filter,
            r.time_ms,
            r.fragments_per_s,
            r.speedup_vs_cycle_f32,
            o(r.cycles),
            r.cycles_true.map_or(String::new(), |v| v.to_string()),
            o(r.cycle_error),
            o(r.interval.map(|i| i.0)),
            o(r.interval.map(|i| i.1)),
            r.interval_covers.map_or(String::new(), |c| c.to_string()),
            o(r.utilization_error),
            o(r.stall_error),
            o(r.image_max_abs),
            o(r.image_rmse),
            o(r.image_psnr),
            r.pixels_off.map_or(String::new(), |v| v.to_string()),
            r.texels_per_fragment
        ));
    }
    s
}
