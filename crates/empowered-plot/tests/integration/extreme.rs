//! Extreme but finite data must not panic.

use empowered_plot::*;

#[test]
fn huge_values_are_an_error_or_a_figure_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let fig = LearningCurves::new(vec![CurvePanel::new(
        "huge",
        "y",
        vec![CurveSeries::new("a", vec![-1e308, 1e308, 0.0]).with_std(vec![1e308; 3])],
    )]);
    let r = learning_curves(&fig, dir.path().join("huge"));
    assert!(
        matches!(r, Ok(_) | Err(PlotError::InvalidOption { .. })),
        "{r:?}"
    );

    let fig = ScatterPanels::new(vec![ScatterPanel {
        title: "huge".into(),
        sets: vec![PointSet::new("p", vec![[-1e308, 0.0], [1e308, 1e-308]])],
        ..Default::default()
    }]);
    let r = scatter_panels(&fig, dir.path().join("huge_scatter"));
    assert!(
        matches!(r, Ok(_) | Err(PlotError::InvalidOption { .. })),
        "{r:?}"
    );

    let fig = Distributions::histogram(
        vec![ValueGroup {
            label: "a".into(),
            values: vec![-1e308, 1e308],
            color: None,
        }],
        "v",
        10,
    );
    let r = strip_or_histogram(&fig, dir.path().join("huge_hist"));
    assert!(
        matches!(r, Ok(_) | Err(PlotError::InvalidOption { .. })),
        "{r:?}"
    );
}

#[test]
fn large_finite_spans_draw() {
    let dir = tempfile::tempdir().unwrap();
    let fig = ScatterPanels::new(vec![ScatterPanel {
        title: "large".into(),
        sets: vec![PointSet::new("p", vec![[-1e200, 0.0], [1e200, 1e150]])],
        ..Default::default()
    }]);
    scatter_panels(&fig, dir.path().join("large")).unwrap();
    let fig = LearningCurves::new(vec![CurvePanel::new(
        "large",
        "y",
        vec![CurveSeries::new("a", vec![-1e300, -1e3, 1e250])],
    )
    .symlog(1.0)]);
    learning_curves(&fig, dir.path().join("large_curves")).unwrap();
}

#[test]
fn huge_spans_are_invalid_options() {
    let dir = tempfile::tempdir().unwrap();
    let fig = ScatterPanels::new(vec![ScatterPanel {
        title: "huge".into(),
        sets: vec![PointSet::new("p", vec![[-1e308, 0.0], [1e308, 0.0]])],
        ..Default::default()
    }]);
    let err = scatter_panels(&fig, dir.path().join("h")).unwrap_err();
    assert!(matches!(err, PlotError::InvalidOption { .. }), "{err}");
}

#[test]
fn tiny_spans_still_draw() {
    let dir = tempfile::tempdir().unwrap();
    let fig = ScatterPanels::new(vec![ScatterPanel {
        title: "tiny".into(),
        sets: vec![PointSet::new("p", vec![[1.0, 1.0], [1.0 + 1e-12, 1.0]])],
        ..Default::default()
    }]);
    scatter_panels(&fig, dir.path().join("tiny")).unwrap();
    let fig = LearningCurves::new(vec![CurvePanel::new(
        "flat",
        "y",
        vec![CurveSeries::new("a", vec![5.0])],
    )]);
    learning_curves(&fig, dir.path().join("flat")).unwrap();
}

#[test]
fn fixed_ranges_of_any_finite_span_draw_or_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    for (k, r) in [
        [1e10, 1e10 + 1e-3],
        [0.0, 1e-250],
        [-1e300, 1e300],
        [1.0, 1.0 + 1e-15],
    ]
    .into_iter()
    .enumerate()
    {
        let mut fig = ScatterPanels::new(vec![ScatterPanel {
            title: "fixed".into(),
            sets: vec![PointSet::new("p", vec![[0.5, 0.5]])],
            ..Default::default()
        }]);
        fig.x_range = Some(r);
        fig.equal_aspect = false;
        let res = scatter_panels(&fig, dir.path().join(format!("fixed{k}")));
        assert!(
            matches!(res, Ok(_) | Err(PlotError::InvalidOption { .. })),
            "{r:?}: {res:?}"
        );
    }
}
