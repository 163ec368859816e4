//! `reproduce all`'s `report.html` as a reader sees it: a tiny run of both reproductions
//! (1 trial × 3 iterations, 8 table-tennis samples), structural checks of the HTML, then
//! headless Chromium loads it from disk, a probe records every image's decoded size and
//! every error event, and screenshots are taken and checked for the pass/fail marks.
//!
//! Chromium is Debian's `chromium` package (`.ci/run` installs it). Without it the
//! browser half is skipped with a message, except under CI (`CI` set), where it fails.
//! The screenshots stay in `target/tmp/report-browser/` to be looked at.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use empowered_experiments::reproduce::all::{reproduce_parts, BuildInfo, Part};
use empowered_experiments::reproduce::table_tennis::{
    experiment_config, reproduce_with, Experiment,
};
use empowered_experiments::reproduce::{reaching, ReproduceOptions};

fn options(out: PathBuf) -> ReproduceOptions {
    ReproduceOptions {
        out,
        resume: false,
        force: false,
        progress: false,
        seed: 5,
        trials: Some(1),
        iterations: Some(3),
        skip_baselines: false,
    }
}

fn tiny_parts() -> Vec<Part> {
    vec![
        Part {
            title: "Section 5.1: planar reaching".into(),
            folder: "reaching".into(),
            run: Box::new(reaching::reproduce),
        },
        Part {
            title: "Section 5.2: robot table tennis".into(),
            folder: "table-tennis".into(),
            run: Box::new(|opts: &ReproduceOptions| {
                let tiny = |e| {
                    let mut c = experiment_config(opts, e);
                    c.samples = 8;
                    c.final_samples = 8;
                    c
                };
                reproduce_with(
                    &tiny(Experiment::LandingPoint),
                    &tiny(Experiment::ImpactSpeed),
                    opts,
                )
            }),
        },
    ]
}

/// Every `attr="…"` value in `html`.
fn attributes<'a>(html: &'a str, attr: &str) -> Vec<&'a str> {
    let needle = format!(" {attr}=\"");
    html.match_indices(&needle)
        .map(|(i, _)| {
            let rest = &html[i + needle.len()..];
            &rest[..rest.find('"').expect("closed attribute")]
        })
        .collect()
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Runs headless Chromium on `page` with `args`, killed after a minute.
fn run_chromium(exe: &Path, profile: &Path, args: &[String], page: &Path) -> String {
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromium starts");
    let start = Instant::now();
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).map(|_| s)
    });
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "chromium exited with {status}");
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("chromium did not finish within 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().expect("reader").expect("utf-8 output")
}

/// Records every image's state and every error event into `<pre id="probe">` on load.
const PROBE: &str = r#"<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push('error: ' + (e.message || (e.target && (e.target.src || e.target.href)))), true);
for (const level of ['error', 'warn']) {
  console[level] = (...a) => window.__errors.push('console.' + level + ': ' + a.join(' '));
}
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const broken = imgs.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt);
  const sizes = imgs.map(i => [i.naturalWidth, i.naturalHeight]);
  const p = document.createElement('pre');
  p.id = 'probe';
  p.textContent = JSON.stringify({ images: imgs.length, broken, sizes, errors: window.__errors });
  document.body.appendChild(p);
});
</script>"#;

#[derive(Default)]
struct Colours {
    pass: usize,
    fail: usize,
    total: usize,
}

/// Counts the pixels of the report's pass and fail mark colours (#2e7d32, #c62828).
fn colours(png_path: &Path) -> Colours {
    let decoder = png::Decoder::new(std::fs::File::open(png_path).expect("screenshot"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a frame");
    let channels = info.color_type.samples();
    let mut c = Colours::default();
    for px in buf[..info.buffer_size()].chunks(channels) {
        c.total += 1;
        let near = |r: u8, g: u8, b: u8| {
            px[0].abs_diff(r) < 12 && px[1].abs_diff(g) < 12 && px[2].abs_diff(b) < 12
        };
        if near(0x2e, 0x7d, 0x32) {
            c.pass += 1;
        }
        if near(0xc6, 0x28, 0x28) {
            c.fail += 1;
        }
    }
    c
}

#[test]
fn report_html_is_self_contained_and_renders_in_chromium() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("all");
    let build = BuildInfo {
        commit: "0123abc (test)".into(),
        command: "empowered reproduce all --trials 1 --iterations 3".into(),
    };
    let all = reproduce_parts(&options(out.clone()), &tiny_parts(), &build).unwrap();
    let html = std::fs::read_to_string(&all.html).unwrap();

    // Structure: one document, every section, every claim with its mark, every figure.
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(html.contains("0123abc (test)") && html.contains("master seed"));
    assert!(!html.contains("<script"), "the report needs no script");
    for s in &all.sections {
        assert!(
            html.contains(&format!("<h2>{}</h2>", s.title)),
            "{}",
            s.title
        );
        assert!(s.report.table.contains("|---|"), "a Markdown table");
    }
    let claims: Vec<_> = all.sections.iter().flat_map(|s| &s.report.claims).collect();
    // Every part checks claims; the report lists each once, with its mark.
    assert!(all.sections.iter().all(|s| !s.report.claims.is_empty()));
    let marked = |class: &str| html.matches(&format!("<tr class=\"{class}\" ")).count();
    assert_eq!(
        marked("pass") + marked("fail") + marked("info"),
        claims.len(),
        "one row per claim"
    );
    for (class, v) in [("pass", Some(true)), ("fail", Some(false)), ("info", None)] {
        assert_eq!(
            marked(class),
            claims.iter().filter(|c| c.holds == v).count(),
            "{class}"
        );
    }
    for c in &claims {
        assert!(html.contains(&format!("id=\"claim-{}\"", c.id)), "{}", c.id);
    }
    // The banner counts the typed claims.
    let holds = claims.iter().filter(|c| c.holds == Some(true)).count();
    let fails = claims.iter().filter(|c| c.holds == Some(false)).count();
    assert!(html.contains(&format!(
        "<strong>{holds} of {} checked claims hold</strong>",
        holds + fails
    )));
    // Tables: Table 5.1, 5.2 and the others, rendered from Markdown; solver statuses.
    assert!(html.matches("<table>").count() >= 8, "tables");
    assert!(html.contains("Table 5.1") && html.contains("Table 5.2"));
    assert!(html.contains("Solver statuses: reaching"));
    for name in ["landing-point", "impact-speed"] {
        assert!(html.contains(&format!("Solver statuses: table-tennis-{name}")));
    }
    // Figures: every one embedded as a PNG data URI that decodes; nothing else loaded.
    let figures: usize = all.sections.iter().map(|s| s.report.figures.len()).sum();
    let srcs = attributes(&html, "src");
    assert_eq!(srcs.len(), figures, "one <img> per figure");
    for src in &srcs {
        let data = src
            .strip_prefix("data:image/png;base64,")
            .expect("a PNG data URI");
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(data)
            .expect("valid base64");
        let reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .expect("a valid PNG");
        assert!(reader.info().width > 100 && reader.info().height > 100);
    }
    for href in attributes(&html, "href") {
        let id = href.strip_prefix('#').expect("only in-page links");
        assert!(html.contains(&format!("id=\"{id}\"")), "link to #{id}");
    }
    assert!(!html.contains("http://") && !html.contains("https://"));
    let md = std::fs::read_to_string(&all.markdown).unwrap();
    assert!(md.contains("# Table 5.1") && md.contains("# Table 5.2"));

    let Some(exe) = chromium() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI needs chromium (Debian's `chromium` package) for the browser test"
        );
        eprintln!("SKIPPED the browser half: no chromium on PATH (apt-get install chromium)");
        return;
    };
    // The probe goes into a copy, so the report itself stays script-free.
    let probe_page = out.join("probe.html");
    std::fs::write(
        &probe_page,
        html.replacen("</head>", &format!("{PROBE}</head>"), 1),
    )
    .unwrap();
    let dom = run_chromium(
        &exe,
        &dir.path().join("profile-dom"),
        &["--virtual-time-budget=10000".into(), "--dump-dom".into()],
        &probe_page,
    );
    let start = dom
        .find("<pre id=\"probe\">")
        .unwrap_or_else(|| panic!("the probe did not run:\n{}", &dom[..dom.len().min(2000)]))
        + "<pre id=\"probe\">".len();
    let json = &dom[start..start + dom[start..].find("</pre>").expect("probe end")];
    let probe: serde_json::Value = serde_json::from_str(&json.replace("&quot;", "\"")).unwrap();
    assert_eq!(probe["images"], figures, "{probe}");
    assert_eq!(
        probe["broken"],
        serde_json::json!([]),
        "broken images: {probe}"
    );
    assert_eq!(probe["errors"], serde_json::json!([]), "errors: {probe}");
    for size in probe["sizes"].as_array().unwrap() {
        assert!(size[0].as_u64().unwrap() > 100 && size[1].as_u64().unwrap() > 100);
    }

    // Screenshots of the page as it opens (the verdict and the claims) and of a tall
    // window (tables and the first figures), kept for a person to look at.
    let shots = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-browser");
    std::fs::create_dir_all(&shots).unwrap();
    for (name, size) in [("top", "1280,1000"), ("tall", "1280,6000")] {
        let png_path = shots.join(format!("report-{name}.png"));
        let _ = std::fs::remove_file(&png_path);
        run_chromium(
            &exe,
            &dir.path().join(format!("profile-{name}")),
            &[
                format!("--screenshot={}", png_path.display()),
                format!("--window-size={size}"),
            ],
            &all.html,
        );
        let c = colours(&png_path);
        assert!(c.total > 1_000_000, "{name}: {} pixels", c.total);
        // Every claim's mark is a coloured cell, visible on the first screen.
        let holds = claims.iter().any(|c| c.holds == Some(true));
        let fails = claims.iter().any(|c| c.holds == Some(false));
        assert_eq!(c.pass > 200, holds, "{name}: pass colour {} px", c.pass);
        assert_eq!(c.fail > 200, fails, "{name}: fail colour {} px", c.fail);
    }
}
