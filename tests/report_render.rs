//! Figures and the HTML report (issue 4, parts 5 and 6): every PNG decodes at the figure size
//! and shows its data, the report is well-formed, self-contained, and carries the numbers of
//! the summaries.
//!
//! Set `BRAKEBLEND_FIGURE_DIR=DIR` to keep the files in DIR (to look at them) instead of a
//! temporary folder.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::figures::{compare_figures, run_figures, RunKind, FIGURE_HEIGHT, FIGURE_WIDTH};
use brakeblend::html::write_report;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, run_stop, RunOutput, SimSettings, StopSpec};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A folder for one test: under `BRAKEBLEND_FIGURE_DIR` if set, else a fresh temporary one.
fn out_dir(name: &str) -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("BRAKEBLEND_FIGURE_DIR") {
        Some(d) => (None, PathBuf::from(d).join(name)),
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().join(name);
            (Some(t), p)
        }
    }
}

fn cycle_run(kind: StrategyKind) -> RunOutput {
    let car = VehicleConfig::default();
    let settings = SimSettings::default();
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = kind.build(&VehicleModel::of(&plant));
    run_cycle(&car, &Cycle::embedded("us06").unwrap(), s.as_mut(), &settings).unwrap()
}

fn stop_run(kind: StrategyKind) -> RunOutput {
    let car = VehicleConfig::default();
    let settings = SimSettings::default();
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = kind.build(&VehicleModel::of(&plant));
    run_stop(&car, &StopSpec::default(), s.as_mut(), &settings).unwrap()
}

/// US06 with parallel and series, and the default hard stop with both (computed once).
fn runs() -> &'static [RunOutput; 4] {
    static RUNS: OnceLock<[RunOutput; 4]> = OnceLock::new();
    RUNS.get_or_init(|| {
        [
            cycle_run(StrategyKind::Parallel),
            cycle_run(StrategyKind::Series),
            stop_run(StrategyKind::Parallel),
            stop_run(StrategyKind::Series),
        ]
    })
}

/// Decodes a PNG: (width, height, RGB pixels).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(bytes);
    let mut reader = dec.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let px = buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

/// The first two colours of the figures' palette (first and second strategy).
const BLUE: [u8; 3] = [31, 119, 180];
const ORANGE: [u8; 3] = [255, 127, 14];

/// Checks that `path` is a figure-sized PNG with real content, and that each of `colours`
/// covers at least `min_px` pixels (the data lines, not just the legend sample).
fn check_png(path: &Path, colours: &[[u8; 3]], min_px: usize) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    check_png_bytes(&path.display().to_string(), &bytes, colours, min_px);
}

fn check_png_bytes(what: &str, bytes: &[u8], colours: &[[u8; 3]], min_px: usize) {
    let (w, h, px) = decode(bytes);
    assert_eq!((w, h), (FIGURE_WIDTH, FIGURE_HEIGHT), "{what}");
    let distinct: HashSet<[u8; 3]> = px.iter().copied().collect();
    assert!(distinct.len() > 3, "{what}: only {} colours", distinct.len());
    for c in colours {
        let n = px.iter().filter(|p| *p == c).count();
        assert!(n >= min_px, "{what}: colour {c:?} on {n} pixels only");
    }
}

fn names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn run_figures_of_a_cycle_and_of_a_stop() {
    let r = runs();
    let (_keep, dir) = out_dir("run_cycle");
    let paths = run_figures(&dir, &r[1].series, &r[1].summary, RunKind::Cycle).unwrap();
    assert_eq!(
        names(&paths),
        ["speed.png", "speed_zoom.png", "soc.png", "motor_torque.png", "slip.png"]
    );
    for p in &paths {
        check_png(p, &[BLUE], 300);
    }
    let (_keep, dir) = out_dir("run_stop");
    let paths = run_figures(&dir, &r[3].series, &r[3].summary, RunKind::Stop).unwrap();
    assert_eq!(
        names(&paths),
        [
            "speed.png",
            "speed_zoom.png",
            "soc.png",
            "motor_torque.png",
            "slip.png",
            "deceleration.png"
        ]
    );
    for p in &paths {
        check_png(p, &[BLUE], 300);
    }
    // No temporary files are left behind by the atomic writes.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn compare_figures_overlay_every_strategy() {
    let r = runs();
    let (_keep, dir) = out_dir("compare_cycle");
    let runs_c = [("parallel", &r[0].series[..]), ("series", &r[1].series[..])];
    let paths = compare_figures(&dir, &runs_c, r[0].summary.slip_limit, RunKind::Cycle).unwrap();
    assert_eq!(
        names(&paths),
        [
            "compare_speed.png",
            "compare_speed_zoom.png",
            "compare_soc.png",
            "compare_motor_torque.png",
            "compare_slip_front.png"
        ]
    );
    // Speeds overlap almost exactly (the later line covers the earlier), so the first
    // strategy's colour is only required where the curves differ.
    for p in &paths {
        let min = if p.to_string_lossy().contains("speed") { 20 } else { 300 };
        check_png(p, &[BLUE, ORANGE], min);
    }
    let (_keep, dir) = out_dir("compare_stop");
    let runs_s = [("parallel", &r[2].series[..]), ("series", &r[3].series[..])];
    let paths = compare_figures(&dir, &runs_s, r[2].summary.slip_limit, RunKind::Stop).unwrap();
    assert_eq!(paths.len(), 6);
    assert!(paths[5].ends_with("compare_deceleration.png"));
    for p in &paths {
        check_png(p, &[ORANGE], 100);
    }
}

#[test]
fn figures_of_a_long_run_render_fast() {
    // WLTC 3b at 100 Hz: 180 000 samples per series.
    let car = VehicleConfig::default();
    let settings = SimSettings::default();
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = StrategyKind::Series.build(&VehicleModel::of(&plant));
    let out = run_cycle(&car, &Cycle::embedded("wltc3b").unwrap(), s.as_mut(), &settings).unwrap();
    assert!(out.series.len() > 170_000);
    let (_keep, dir) = out_dir("run_wltc3b");
    let t = std::time::Instant::now();
    let paths = run_figures(&dir, &out.series, &out.summary, RunKind::Cycle).unwrap();
    let per_figure = t.elapsed().as_secs_f64() / paths.len() as f64;
    eprintln!("WLTC 3b: {per_figure:.3} s per figure");
    // About 0.1 s each on one core of the CI machine (opt-level 2); the bound leaves room.
    assert!(per_figure < 1.0, "{per_figure:.3} s per figure");
    for p in &paths {
        check_png(p, &[BLUE], 300);
    }
}

#[test]
fn a_folder_that_cannot_be_made_is_an_io_error_naming_it() {
    let r = runs();
    let t = tempfile::tempdir().unwrap();
    let file = t.path().join("not_a_folder");
    std::fs::write(&file, b"x").unwrap();
    let dir = file.join("figs");
    let err = run_figures(&dir, &r[3].series, &r[3].summary, RunKind::Stop).unwrap_err();
    match &err {
        brakeblend::Error::Io { path, .. } => assert!(path.starts_with(&file), "{err}"),
        other => panic!("expected an Io error, got {other:?}"),
    }
    assert!(run_figures(t.path(), &[], &r[3].summary, RunKind::Stop).is_err());
}

/// Standard base64 decoding (independent of the encoder under test).
fn unbase64(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {}", c as char),
        }
    };
    let bytes = s.as_bytes();
    assert_eq!(bytes.len() % 4, 0, "base64 length");
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for q in bytes.chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let mut n = 0u32;
        for &c in q {
            n = (n << 6) | if c == b'=' { 0 } else { val(c) };
        }
        let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&three[..3 - pad]);
    }
    out
}

/// A small well-formedness check of the HTML we emit: one doctype, every non-void element
/// closed in order, attributes quoted, no raw `<`, `>` or `&` outside tags and entities.
/// Returns the `src` of every `<img>`.
fn check_html(html: &str) -> Vec<String> {
    const VOID: [&str; 4] = ["meta", "img", "br", "hr"];
    let rest = html.strip_prefix("<!DOCTYPE html>").expect("doctype first");
    let mut stack: Vec<String> = Vec::new();
    let mut imgs = Vec::new();
    let mut i = 0;
    let b = rest.as_bytes();
    let mut in_style = false;
    while i < b.len() {
        if b[i] == b'<' {
            let end = i + rest[i..].find('>').expect("unclosed tag");
            let tag = &rest[i + 1..end];
            if let Some(name) = tag.strip_prefix('/') {
                let open = stack
                    .pop()
                    .unwrap_or_else(|| panic!("</{name}> without an opening tag"));
                assert_eq!(open, name, "</{name}> closes <{open}>");
                in_style = false;
            } else {
                let name: String = tag.chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
                assert!(!name.is_empty(), "bad tag <{tag}>");
                // Attributes: name="value" pairs with no stray quote or angle bracket.
                let attrs = &tag[name.len()..];
                assert_eq!(attrs.matches('"').count() % 2, 0, "unbalanced quotes in <{tag:.80}>");
                if name == "img" {
                    let src = attrs.split("src=\"").nth(1).expect("img without src");
                    imgs.push(src[..src.find('"').unwrap()].to_string());
                    assert!(attrs.contains("alt=\""), "img without alt");
                }
                in_style = name == "style";
                if !VOID.contains(&name.as_str()) {
                    stack.push(name);
                }
            }
            i = end + 1;
        } else {
            let c = b[i];
            if !in_style {
                assert!(
                    c != b'>',
                    "raw '>' in text near {:?}",
                    &rest[i.saturating_sub(40)..i + 1]
                );
                if c == b'&' {
                    let semi = rest[i..].find(';').expect("entity");
                    let ent = &rest[i + 1..i + semi];
                    assert!(
                        ["amp", "lt", "gt", "quot", "#39"].contains(&ent),
                        "unknown entity &{ent};"
                    );
                }
            }
            i += 1;
        }
    }
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
    imgs
}

#[test]
fn report_is_self_contained_and_carries_the_numbers() {
    let r = runs();
    let (_keep, dir) = out_dir("report");
    let mut figs = Vec::new();
    for out in &r[..2] {
        figs.extend(
            run_figures(
                &dir.join(&out.summary.strategy),
                &out.series,
                &out.summary,
                RunKind::Cycle,
            )
            .unwrap(),
        );
    }
    let runs_c = [("parallel", &r[0].series[..]), ("series", &r[1].series[..])];
    figs.extend(compare_figures(&dir, &runs_c, r[0].summary.slip_limit, RunKind::Cycle).unwrap());
    let summaries = [r[0].summary.clone(), r[1].summary.clone()];
    let path = dir.join("report.html");
    let scenario = "US06, dry road, SOC 0.80 <script>alert('x') & \"quotes\"</script>";
    write_report(
        &path,
        "US06 <compare>",
        scenario,
        &VehicleConfig::default(),
        &summaries,
        &figs,
    )
    .unwrap();
    let html = std::fs::read_to_string(&path).unwrap();

    let imgs = check_html(&html);
    assert_eq!(imgs.len(), figs.len(), "one <img> per figure");
    for (k, src) in imgs.iter().enumerate() {
        let data = src.strip_prefix("data:image/png;base64,").expect("data URI");
        let png = unbase64(data);
        assert_eq!(png, std::fs::read(&figs[k]).unwrap(), "figure {k} round-trips");
        check_png_bytes(&format!("img {k}"), &png, &[], 0);
    }
    // Nothing fetched from elsewhere.
    for needle in ["http://", "https://", "<script", "<link", "url("] {
        assert!(!html.contains(needle), "report contains {needle}");
    }
    // The driver's SAE J2951 ratings of each run, as summary.json has them.
    assert!(html.contains("Drive quality (SAE J2951)"));
    for s in &summaries {
        let d = s.drive_quality.as_ref().expect("a cycle run has drive-quality ratings");
        assert!(
            html.contains(&format!("<td class=\"n\">{:.2}</td>", d.iwr_pct)),
            "IWR of {}",
            s.strategy
        );
        assert!(
            html.contains(&format!("<td class=\"n\">{:.3}</td>", d.rmsse_kmh)),
            "RMSSE of {}",
            s.strategy
        );
    }
    // Every run's braking quality, as summary.json has it.
    assert!(html.contains("<h3>Braking quality</h3>"));
    for s in &summaries {
        let q = &s.braking_quality;
        assert!(q.braking_time_s > 0.0, "{} braked", s.strategy);
        assert!(
            html.contains(&format!("<td class=\"n\">{:.1}</td>", q.torque_tracking_error_nms)),
            "tracking error of {}",
            s.strategy
        );
    }
    // Escaped text.
    assert!(html.contains("&lt;script&gt;alert(&#39;x&#39;) &amp; &quot;quotes&quot;&lt;/script&gt;"));
    assert!(html.contains("<title>US06 &lt;compare&gt;</title>"));
    // The comparison table's numbers, formatted from the summaries.
    for s in &summaries {
        for cell in [
            format!("{:.1}", 100.0 * s.recovery_rate),
            format!("{:.0}", s.energy_kj.regen_battery),
            format!("{:.0}", s.energy_kj.braking_total),
            format!("{:.4}", s.soc_end),
            format!("{:.1}", s.motor_brake_torque_max_nm),
        ] {
            assert!(
                html.contains(&format!("<td class=\"n\">{cell}</td>")),
                "{}: cell {cell}",
                s.strategy
            );
        }
        assert!(html.contains(&format!("<td>{}</td>", s.strategy)));
    }
    // The paper's numbers, labelled as the paper's, and the vehicle.
    for needle in [
        "nmpc (paper, WLTC)",
        "parallel (paper, WLTC)",
        "30.4",
        "21.1",
        "3474",
        "11417",
        "0.732",
        "0.685",
        "90 N·m",
    ] {
        assert!(html.contains(needle), "paper number {needle}");
    }
    assert!(html.contains("not the digits"));
    assert!(html.contains("<td class=\"n\">1928</td>"), "vehicle mass");
}

#[test]
fn stop_report_has_the_stop_table() {
    let r = runs();
    let (_keep, dir) = out_dir("report_stop");
    let runs_s = [("parallel", &r[2].series[..]), ("series", &r[3].series[..])];
    let figs = compare_figures(&dir, &runs_s, r[2].summary.slip_limit, RunKind::Stop).unwrap();
    let summaries = [r[2].summary.clone(), r[3].summary.clone()];
    let path = dir.join("report.html");
    write_report(
        &path,
        "Hard stop",
        "stop from 100 km/h at z = 0.8",
        &VehicleConfig::default(),
        &summaries,
        &figs,
    )
    .unwrap();
    let html = std::fs::read_to_string(&path).unwrap();
    assert!(
        !html.contains("Drive quality (SAE J2951)"),
        "a stop has no drive-quality ratings"
    );
    assert_eq!(check_html(&html).len(), 6);
    for s in &summaries {
        let st = s.stop.as_ref().unwrap();
        assert!(html.contains(&format!("<td class=\"n\">{:.2}</td>", st.stopping_distance_m)));
        assert!(html.contains(&format!("<td class=\"n\">{:.2}</td>", st.mfdd_mps2)));
    }
    assert!(html.contains("15–25 %"));
}
