use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use eventpro_erc::{
    ClassifierParams, CommandSetup, FeatureParams, FoldUnit, LabelledWindow, ModelKind, Segment, Signals, Span, Statistic,
    cross_validate_commands,
};
use eventpro_flight::Motion;
use eventpro_graph::table::read_table;
use polars::prelude::{DataFrame, DataType};

pub struct ClassifyArgs<'a> {
    pub speeds: &'a Path,
    /// Required unless `model_file` is given.
    pub labels: Option<&'a Path>,
    /// Predict with this saved model instead of cross-validating a new one.
    pub model_file: Option<&'a Path>,
    /// After cross-validation, train on every window and save the model here.
    pub save_model: Option<&'a Path>,
    pub model: &'a str,
    pub folds: usize,
    pub window_ms: f64,
    pub resample_hz: f64,
    pub cutoff_hz: f64,
    pub tune_svm: bool,
    pub signals: &'a str,
    pub airframe: Option<&'a str>,
    /// Comma-separated statistic names.
    pub statistics: &'a str,
    pub history_ms: &'a [f64],
    pub folds_by: &'a str,
    pub span: &'a str,
    pub seed: u64,
    pub out: &'a Path,
}

/// A column as i64 / f64 / strings, or an error naming the file and column.
fn column_as(df: &DataFrame, file: &Path, name: &str, ty: DataType) -> anyhow::Result<polars::prelude::Series> {
    let c = df.column(name).map_err(|_| {
        let have: Vec<String> = df.get_column_names().iter().map(|n| n.to_string()).collect();
        anyhow::anyhow!("{}: no column `{name}` (columns: {})", file.display(), have.join(", "))
    })?;
    c.as_materialized_series().cast(&ty).with_context(|| format!("{}: column `{name}` cannot be read as {ty}", file.display()))
}

/// Per propeller `(t_us, rpm)`, time-ordered; rows of one propeller must not go back in time.
fn read_speeds(path: &Path) -> anyhow::Result<Vec<Vec<(i64, f64)>>> {
    let df = read_table(path)?;
    let p = column_as(&df, path, "propeller", DataType::Int64)?;
    let t = column_as(&df, path, "t_us", DataType::Int64)?;
    let r = column_as(&df, path, "rpm", DataType::Float64)?;
    let (p, t, r) = (p.i64()?, t.i64()?, r.f64()?);
    let mut by: BTreeMap<i64, Vec<(i64, f64)>> = BTreeMap::new();
    for i in 0..df.height() {
        let row = i + 2; // 1-based, after the header (CSV line numbers)
        let (Some(p), Some(t), Some(r)) = (p.get(i), t.get(i), r.get(i)) else {
            anyhow::bail!("{}: row {row}: empty `propeller`, `t_us` or `rpm`", path.display());
        };
        if !(0..=16).contains(&p) || !r.is_finite() {
            anyhow::bail!("{}: row {row}: propeller {p}, rpm {r}: expected a propeller 0-16 and a finite rpm", path.display());
        }
        let s = by.entry(p).or_default();
        if s.last().is_some_and(|l| l.0 > t) {
            anyhow::bail!(
                "{}: row {row}, column `t_us`: {t} goes back in time for propeller {p} (expected rows sorted by t_us)",
                path.display()
            );
        }
        s.push((t, r));
    }
    let n = by.keys().max().map_or(0, |m| *m as usize + 1);
    if by.len() != n {
        anyhow::bail!("{}: propellers {:?}: expected ids 0..{n} without gaps", path.display(), by.keys().collect::<Vec<_>>());
    }
    Ok(by.into_values().collect())
}

/// Motion segments (`t_start_us`, `t_end_us`, `motion`; `segment` optional).
fn read_labels(path: &Path, window_us: i64, span: Span) -> anyhow::Result<Vec<Segment>> {
    let df = read_table(path)?;
    let [start, end] = span.columns();
    let t0 = column_as(&df, path, start, DataType::Int64)?;
    let t1 = column_as(&df, path, end, DataType::Int64)?;
    let m = column_as(&df, path, "motion", DataType::String)?;
    let ids = df.column("segment").ok().and_then(|c| c.as_materialized_series().cast(&DataType::Int64).ok());
    let (t0, t1, m) = (t0.i64()?, t1.i64()?, m.str()?);
    let names = Motion::NAMES;
    let mut segments = Vec::new();
    let mut short = Vec::new();
    for i in 0..df.height() {
        let row = i + 2;
        let (Some(a), Some(b), Some(name)) = (t0.get(i), t1.get(i), m.get(i)) else {
            anyhow::bail!("{}: row {row}: empty `{start}`, `{end}` or `motion`", path.display());
        };
        let class = names.iter().position(|n| *n == name).ok_or_else(|| {
            anyhow::anyhow!("{}: row {row}, column `motion`: `{name}`: expected one of {}", path.display(), names.join(", "))
        })?;
        if b <= a {
            anyhow::bail!("{}: row {row}: {end} {b} is not after {start} {a}", path.display());
        }
        if b - a < window_us {
            short.push(format!("row {row} ({name}, {:.3} s)", (b - a) as f64 * 1e-6));
            continue;
        }
        let id = ids.as_ref().and_then(|s| s.i64().ok()).and_then(|s| s.get(i)).unwrap_or(i as i64);
        segments.push(Segment { id: id as u32, t_start_us: a, t_end_us: b, class });
    }
    if !short.is_empty() {
        eprintln!(
            "warning: {}: {} segments shorter than one {:.3} s window are left out: {}",
            path.display(),
            short.len(),
            window_us as f64 * 1e-6,
            short.iter().take(5).cloned().collect::<Vec<_>>().join(", ")
        );
    }
    if segments.is_empty() {
        anyhow::bail!(
            "{}: no segment is as long as one {:.3} s window (use a shorter --window-ms)",
            path.display(),
            window_us as f64 * 1e-6
        );
    }
    Ok(segments)
}

/// `--signals`, `--airframe`, `--statistics` and `--history-ms`, checked, on default feature
/// settings.
fn feature_choice(a: &ClassifyArgs) -> anyhow::Result<FeatureParams> {
    let signals =
        Signals::parse(a.signals).ok_or_else(|| anyhow::anyhow!("--signals `{}`: expected rotors, differential or body", a.signals))?;
    let layout = match a.airframe {
        Some(name) => eventpro_operators::erc::commands::rotor_layout(super::airframe_named(name)?),
        None if signals == Signals::Body => anyhow::bail!("--signals body needs --airframe (whose rotor layout it mixes by)"),
        None => Vec::new(),
    };
    let statistics = a
        .statistics
        .split(',')
        .map(|s| {
            Statistic::parse(s.trim())
                .ok_or_else(|| anyhow::anyhow!("--statistics: `{s}`: expected some of mean, std, dominant_hz, energy, entropy"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let history_us = eventpro_erc::features::lags_from_ms(a.history_ms);
    let fp = FeatureParams { signals, layout, statistics, history_us, ..FeatureParams::default() };
    fp.check_statistics().map_err(|e| anyhow::anyhow!("--statistics: {e}"))?;
    fp.check_history().map_err(|e| anyhow::anyhow!("--history-ms: {e}"))?;
    Ok(fp)
}

/// Cross-validates a command classifier on a speed table and a label table (and saves it),
/// or predicts with a saved one.
pub fn classify(a: &ClassifyArgs) -> anyhow::Result<ExitCode> {
    let span = Span::parse(a.span).ok_or_else(|| anyhow::anyhow!("--span `{}`: expected episode or steady", a.span))?;
    if let Some(file) = a.model_file {
        return predict(a, file, span);
    }
    let labels = a.labels.ok_or_else(|| anyhow::anyhow!("--labels is needed to train (or give --model-file to predict)"))?;
    let model = ModelKind::parse(a.model).ok_or_else(|| anyhow::anyhow!("--model `{}`: expected svm, tree, knn or nb", a.model))?;
    if !(a.window_ms > 0.0 && a.window_ms <= 60_000.0) {
        anyhow::bail!("--window-ms {}: expected more than 0 and at most 60000", a.window_ms);
    }
    if !(a.cutoff_hz > 0.0 && a.cutoff_hz < a.resample_hz / 2.0) {
        anyhow::bail!("--cutoff-hz {}: expected more than 0 and below half of --resample-hz ({})", a.cutoff_hz, a.resample_hz);
    }
    let params = ClassifierParams { model, tune_svm: a.tune_svm, ..ClassifierParams::default() }.check()?;
    let window_us = (a.window_ms * 1e3).round() as i64;
    let fp = FeatureParams { window_us, resample_hz: a.resample_hz, cutoff_hz: Some(a.cutoff_hz), ..feature_choice(a)? };
    let speeds = read_speeds(a.speeds)?;
    let segments = read_labels(labels, window_us, span)?;
    let fold_unit =
        FoldUnit::parse(a.folds_by).ok_or_else(|| anyhow::anyhow!("--folds-by `{}`: expected window or segment", a.folds_by))?;
    let setup =
        CommandSetup { features: fp.clone(), hop_us: window_us, classifier: params, classes: 6, folds: a.folds, fold_unit, seed: a.seed };
    let report = cross_validate_commands(&speeds, &segments, &setup)?;
    let names = eventpro_operators::erc::commands::motion_names();
    for &(c, n) in &report.thin_classes {
        let name = names.get(c).copied().unwrap_or("?");
        println!("warning: {name}: {n} segments for {} folds: some training folds lack it (--folds-by segment)", a.folds);
    }
    println!(
        "{} propellers, {} windows of {:.0} ms in {} segments ({} without {} speed samples of every propeller, in the window or a lagged one, left out)",
        speeds.len(),
        report.windows.len(),
        a.window_ms,
        segments.len(),
        report.skipped,
        fp.min_samples
    );
    let mut per_class = [0usize; 6];
    for w in &report.windows {
        per_class[w.class] += 1;
    }
    println!("windows per motion: {}", names.iter().zip(per_class).map(|(n, c)| format!("{n} {c}")).collect::<Vec<_>>().join(", "));
    let (cv, latency_us) = (&report.cv, &report.latency_us);
    print_confusion(&cv.pooled, &names, setup.classifier.model, a.folds);
    if setup.classifier.model == ModelKind::Svm {
        let used: Vec<String> = cv.svm_params.iter().map(|(c, e)| format!("C {c}, eps {e:.1}")).collect();
        println!("SVM per fold: {}", used.join("; "));
    }
    let mut sorted = latency_us.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "features + prediction per window: median {:.1} us, p99 {:.1} us (one core)",
        sorted[sorted.len() / 2],
        sorted[sorted.len() * 99 / 100]
    );
    write_tables(a, &report)?;
    if let Some(path) = a.save_model {
        let saved = report.saved_model(&fp, window_us, speeds.len(), &names);
        std::fs::write(path, serde_json::to_string(&saved)?).with_context(|| format!("cannot write {}", path.display()))?;
        println!("model (trained on all {} windows) saved to {}", report.y.len(), path.display());
    }
    println!("{}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

/// Predicts with a saved model: over the labelled windows (and scores them) when labels are
/// given, else over consecutive windows spanning the speed table.
fn predict(a: &ClassifyArgs, file: &Path, span: Span) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let saved: eventpro_erc::SavedModel =
        serde_json::from_str(&text).with_context(|| format!("{}: not a saved command model", file.display()))?;
    let fp = saved.feature_params();
    let speeds = read_speeds(a.speeds)?;
    if speeds.len() != saved.propellers {
        anyhow::bail!("{}: {} propellers, but {} was trained on {}", a.speeds.display(), speeds.len(), file.display(), saved.propellers);
    }
    let windows: Vec<LabelledWindow> = match a.labels {
        Some(l) => eventpro_erc::labelled_windows(&read_labels(l, fp.window_us, span)?, fp.window_us, fp.window_us),
        None => {
            let start = speeds.iter().filter_map(|s| s.first()).map(|x| x.0).max().unwrap_or(0);
            let end = speeds.iter().filter_map(|s| s.last()).map(|x| x.0).min().unwrap_or(0);
            (1..)
                .map(|k| start + k * fp.window_us)
                .take_while(|&t| t <= end)
                .map(|t_end_us| LabelledWindow { segment: 0, t_end_us, class: 0 })
                .collect()
        }
    };
    let p = eventpro_erc::predict_windows(&speeds, &windows, &saved).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let (kept, predicted, latency) = (p.windows, p.classes, p.latency_us);
    let name = |c: usize| saved.classes.get(c).cloned().unwrap_or_default();
    println!("{} of {} windows of {:.0} ms had enough speed samples", kept.len(), windows.len(), fp.window_us as f64 / 1e3);
    if a.labels.is_some() {
        let mut c = eventpro_erc::Confusion::new(saved.classes.len());
        for (w, &p) in kept.iter().zip(&predicted) {
            c.add(w.class, p);
        }
        let names: Vec<&str> = saved.classes.iter().map(String::as_str).collect();
        let model = ModelKind::parse(&saved.model).unwrap_or(ModelKind::Svm);
        println!("saved {} model on new windows:", model.name());
        print_confusion(&c, &names, model, 0);
    } else {
        let mut counts = vec![0usize; saved.classes.len()];
        for &p in &predicted {
            counts[p] += 1;
        }
        println!("predicted: {}", counts.iter().enumerate().map(|(i, n)| format!("{} {n}", name(i))).collect::<Vec<_>>().join(", "));
    }
    use eventpro_graph::table::{ColumnData as C, Table};
    let table = Table::new()
        .with("segment", "", C::U32(kept.iter().map(|w| w.segment).collect()))
        .with("t_us", "us", C::I64(kept.iter().map(|w| w.t_end_us).collect()))
        .with("motion", "", C::Str(kept.iter().map(|w| if a.labels.is_some() { name(w.class) } else { String::new() }).collect()))
        .with("predicted", "", C::Str(predicted.iter().map(|&p| name(p)).collect()))
        .with("latency_us", "us", C::F64(latency));
    let dir = a.out.join("tables");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    table.write(&dir, "command_predictions", true, true)?;
    let provenance = serde_json::json!({
        "command": "eventpro classify --model-file",
        "model_file": file.canonicalize().unwrap_or_else(|_| file.to_path_buf()).display().to_string(),
        "speeds": a.speeds.canonicalize().unwrap_or_else(|_| a.speeds.to_path_buf()).display().to_string(),
        "labels": a.labels.map(|l| l.display().to_string()),
        "eventpro_version": env!("CARGO_PKG_VERSION"), "git_revision": env!("EVENTPRO_GIT_REVISION"),
    });
    std::fs::write(a.out.join("provenance.json"), serde_json::to_string_pretty(&provenance)?)?;
    println!("{}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

fn print_confusion(c: &eventpro_erc::Confusion, names: &[&str], model: ModelKind, folds: usize) {
    let how = if folds > 0 { format!("{folds}-fold") } else { "saved model".to_string() };
    println!("{} accuracy {:.2} % ({how}, {} windows); rows true, columns predicted:", model.name(), 100.0 * c.accuracy(), c.total());
    println!("{:>9} {}", "", names.iter().map(|n| format!("{n:>8}")).collect::<String>());
    for (i, row) in c.counts.iter().enumerate() {
        let recall = c.recall(i);
        println!(
            "{:>9} {}   recall {:5.1} %, precision {:5.1} %",
            names[i],
            row.iter().map(|v| format!("{v:>8}")).collect::<String>(),
            100.0 * recall,
            100.0 * c.precision(i)
        );
    }
}

fn write_tables(a: &ClassifyArgs, report: &eventpro_erc::CommandReport) -> anyhow::Result<()> {
    let dir = a.out.join("tables");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (predictions, confusion) = eventpro_operators::erc::commands::command_tables(report, None);
    predictions.write(&dir, "command_predictions", true, true)?;
    confusion.write(&dir, "confusion", true, true)?;
    let cv = &report.cv;
    let provenance = serde_json::json!({
        "command": "eventpro classify",
        "speeds": a.speeds.canonicalize().unwrap_or_else(|_| a.speeds.to_path_buf()).display().to_string(),
        "labels": a.labels.map(|l| l.canonicalize().unwrap_or_else(|_| l.to_path_buf()).display().to_string()),
        "model": a.model, "folds": a.folds, "window_ms": a.window_ms, "resample_hz": a.resample_hz, "cutoff_hz": a.cutoff_hz, "tune_svm": a.tune_svm, "signals": a.signals, "airframe": a.airframe, "statistics": a.statistics, "history_ms": a.history_ms, "folds_by": a.folds_by, "span": a.span, "seed": a.seed, "svm_params_per_fold": cv.svm_params,
        "accuracy": cv.pooled.accuracy(),
        "eventpro_version": env!("CARGO_PKG_VERSION"), "git_revision": env!("EVENTPRO_GIT_REVISION"),
    });
    std::fs::write(a.out.join("provenance.json"), serde_json::to_string_pretty(&provenance)?)?;
    Ok(())
}
