//! Figures are written atomically (issue 10: 6 of 100 kills near the end left a 0-byte
//! PNG, and a full disk a truncated PNG and SVG): each file appears whole or not at all,
//! and a failed write leaves no temporary file behind.

use empowered_io::is_temporary;
use empowered_plot::*;

fn figure() -> LearningCurves {
    LearningCurves::new(vec![CurvePanel::new(
        "p",
        "y",
        vec![CurveSeries::new("a", vec![1.0, 2.0, 1.5])],
    )])
}

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_figure_replaces_the_old_one_whole_and_leaves_no_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("fig");
    std::fs::write(dir.path().join("fig.png"), b"old").unwrap();
    let w = learning_curves(&figure(), &stem).unwrap();
    let png = std::fs::read(&w.png).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    assert!(decoder.read_info().is_ok(), "the PNG decodes");
    assert!(std::fs::read_to_string(&w.svg)
        .unwrap()
        .trim_end()
        .ends_with("</svg>"));
    assert_eq!(names(dir.path()), ["fig.png", "fig.svg"]);
}

#[test]
fn a_failed_write_leaves_the_old_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    // `fig.png` is a non-empty folder: the rename onto it fails, like a full disk fails
    // the write.
    std::fs::create_dir(dir.path().join("fig.png")).unwrap();
    std::fs::write(dir.path().join("fig.png/keep"), b"x").unwrap();
    let r = learning_curves(&figure(), dir.path().join("fig"));
    assert!(matches!(r, Err(PlotError::Io { .. })), "{r:?}");
    assert_eq!(names(dir.path()), ["fig.png"]);
    assert!(!names(dir.path()).iter().any(|n| is_temporary(n)));
}
