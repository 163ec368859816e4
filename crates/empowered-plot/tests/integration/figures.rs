//! Every figure writes a non-empty PNG and SVG and rejects bad input with the right error.

use std::path::Path;

use empowered_plot::*;

fn check_written(w: &Written) {
    let png = std::fs::read(&w.png).expect("png exists");
    assert!(png.len() > 1000, "png too small: {} bytes", png.len());
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(&w.svg).expect("svg exists");
    assert!(
        svg.starts_with("<svg"),
        "svg starts with {:?}",
        &svg[..20.min(svg.len())]
    );
    assert!(svg.contains("<text"), "svg has no text");
    assert!(svg.trim_end().ends_with("</svg>"));
}

fn series(label: &str, n: usize, offset: f64) -> CurveSeries {
    let mean: Vec<f64> = (0..n).map(|i| offset - (i as f64).sqrt()).collect();
    CurveSeries::new(label, mean).with_std(vec![0.5; n])
}

fn curves() -> LearningCurves {
    LearningCurves::new(vec![
        CurvePanel::new(
            "Outcome entropy",
            "entropy [nats]",
            vec![series("a", 30, 0.0), series("b", 30, 2.0)],
        ),
        CurvePanel::new(
            "Reward",
            "reward",
            vec![CurveSeries::new(
                "a",
                (0..30).map(|i| -1e6 / (1.0 + i as f64)).collect(),
            )],
        )
        .symlog(1.0),
    ])
    .with_title("curves")
}

#[test]
fn learning_curves_write_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let w = learning_curves(&curves(), dir.path().join("curves")).unwrap();
    assert_eq!(w.png, dir.path().join("curves.png"));
    assert_eq!(w.svg, dir.path().join("curves.svg"));
    check_written(&w);
}

#[test]
fn a_dotted_stem_keeps_its_dots() {
    let dir = tempfile::tempdir().unwrap();
    let w = learning_curves(&curves(), dir.path().join("fig5.1")).unwrap();
    assert_eq!(w.png, dir.path().join("fig5.1.png"));
    check_written(&w);
}

#[test]
fn learning_curves_skip_non_finite_values_and_honour_fixed_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let mut fig = curves();
    fig.panels[0].series[0].mean[3] = f64::NAN;
    fig.panels[0].series[0].std[7] = f64::INFINITY;
    fig.panels[0].series[1].x = (0..30).map(|i| 10.0 * i as f64).collect();
    fig.panels[1] = fig.panels[1].clone().with_y_range(-1e7, -1e3);
    check_written(&learning_curves(&fig, dir.path().join("c")).unwrap());
}

#[test]
fn learning_curves_reject_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("bad");
    let err = learning_curves(&LearningCurves::new(vec![]), &stem).unwrap_err();
    assert!(matches!(err, PlotError::EmptyData { .. }), "{err}");

    let mut fig = curves();
    fig.panels[0].series[0].std.pop();
    let err = learning_curves(&fig, &stem).unwrap_err();
    assert!(
        matches!(
            err,
            PlotError::LengthMismatch {
                expected: 30,
                found: 29,
                ..
            }
        ),
        "{err}"
    );

    let mut fig = curves();
    fig.panels[0].series[1].x = vec![1.0, 2.0];
    assert!(matches!(
        learning_curves(&fig, &stem).unwrap_err(),
        PlotError::LengthMismatch { .. }
    ));

    let nan = LearningCurves::new(vec![CurvePanel::new(
        "p",
        "y",
        vec![CurveSeries::new("a", vec![f64::NAN; 4])],
    )]);
    assert!(matches!(
        learning_curves(&nan, &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));

    let mut fig = curves();
    fig.panels[1].y_scale = YScale::SymLog { linthresh: 0.0 };
    assert!(matches!(
        learning_curves(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));

    let mut fig = curves();
    fig.panels[0].y_range = Some([f64::NAN, 1.0]);
    assert!(matches!(
        learning_curves(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));

    let mut fig = curves();
    fig.panels[0].y_range = Some([1.0, 0.0]);
    assert!(matches!(
        learning_curves(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));

    let mut fig = curves();
    fig.panel_size = [10, 10];
    assert!(matches!(
        learning_curves(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    assert!(!stem.with_extension("png").exists());
}

#[test]
fn an_unwritable_path_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("no_such_folder").join("fig");
    match learning_curves(&curves(), &stem).unwrap_err() {
        PlotError::Io { path, .. } => assert_eq!(path, dir.path().join("no_such_folder/fig.png")),
        other => panic!("expected Io, got {other}"),
    }
}

fn arm_fig() -> ArmPostures {
    let arm = |d: f64| {
        vec![
            [0.0, 0.0],
            [0.0, 1.0],
            [0.5 + d, 1.8],
            [1.3, 2.0],
            [2.0, 1.5],
            [2.3, 0.8],
        ]
    };
    ArmPostures::new(vec![
        ArmPanel {
            title: "REPS".into(),
            arms: vec![arm(0.0); 5],
            target: Some([2.3, 0.8]),
            color: None,
        },
        ArmPanel {
            title: "β = 100".into(),
            arms: (0..5).map(|k| arm(0.05 * k as f64)).collect(),
            target: Some([2.3, 0.8]),
            color: Some(Rgb(0, 0, 0)),
        },
    ])
}

#[test]
fn arm_postures_write_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut fig = arm_fig();
    fig.panels[1].arms[2][3] = [f64::NAN, 0.0];
    check_written(&arm_postures(&fig, dir.path().join("arms")).unwrap());
    fig.panels.insert(1, ArmPanel::blank());
    assert!(fig.panels[1].is_blank() && !fig.panels[0].is_blank());
    check_written(&arm_postures(&fig, dir.path().join("arms_blank")).unwrap());
}

#[test]
fn arm_postures_reject_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("a");
    assert!(matches!(
        arm_postures(&ArmPostures::new(vec![]), &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let mut fig = arm_fig();
    fig.panels[0].target = Some([f64::INFINITY, 0.0]);
    assert!(matches!(
        arm_postures(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
    let mut fig = arm_fig();
    fig.opacity = 0.0;
    assert!(matches!(
        arm_postures(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    let mut fig = arm_fig();
    for p in &mut fig.panels {
        p.arms = vec![vec![[f64::NAN, 0.0]]];
    }
    assert!(matches!(
        arm_postures(&fig, &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
}

fn scatter_fig() -> ScatterPanels {
    let pts = |c: f64| {
        (0..20)
            .map(|k| [c + 0.01 * k as f64, 1.0 - 0.02 * k as f64])
            .collect()
    };
    ScatterPanels::new(vec![
        ScatterPanel {
            title: "one".into(),
            sets: vec![
                PointSet::new("joint", pts(0.5)),
                PointSet::new("tip", pts(1.5)).with_marker(Marker::Square),
            ],
            target: Some([1.5, 1.0]),
            shapes: vec![
                Shape::Rect {
                    min: [0.0, 0.0],
                    max: [2.0, 1.5],
                    fill: Some(Rgb(230, 230, 230)),
                    stroke: Some(Rgb::BLACK),
                    width: 1,
                },
                Shape::Line {
                    points: vec![[0.0, 0.75], [2.0, 0.75]],
                    color: Rgb::GREY,
                    width: 2,
                },
            ],
        },
        ScatterPanel {
            title: "two".into(),
            sets: vec![
                PointSet::new("joint", pts(0.2)).with_marker(Marker::Triangle),
                PointSet::new("empty", vec![]),
            ],
            target: None,
            shapes: vec![],
        },
    ])
}

#[test]
fn scatter_panels_write_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut fig = scatter_fig();
    fig.panels[0].sets[0].points.push([f64::NAN, 1.0]);
    check_written(&scatter_panels(&fig, dir.path().join("s")).unwrap());
    fig.panels.insert(0, ScatterPanel::blank());
    check_written(&scatter_panels(&fig, dir.path().join("s_blank")).unwrap());
    fig.equal_aspect = false;
    fig.shared_axes = false;
    fig.x_range = Some([-1.0, 3.0]);
    check_written(&scatter_panels(&fig, dir.path().join("s2")).unwrap());
}

#[test]
fn scatter_panels_reject_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("s");
    let mut fig = scatter_fig();
    for p in &mut fig.panels {
        p.sets.clear();
    }
    assert!(matches!(
        scatter_panels(&fig, &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let mut fig = scatter_fig();
    fig.panels[0].shapes.push(Shape::Line {
        points: vec![[0.0, f64::NAN]],
        color: Rgb::BLACK,
        width: 1,
    });
    assert!(matches!(
        scatter_panels(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
    let mut fig = scatter_fig();
    fig.marker_size = 0;
    assert!(matches!(
        scatter_panels(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
}

fn landing_fig() -> TableTopView {
    TableTopView::new(vec![
        LandingPanel {
            title: "REPS".into(),
            points: vec![[0.3, 1.0]; 10],
            target: Some([0.3, 1.0]),
            color: None,
        },
        LandingPanel {
            title: "β = 1000".into(),
            points: (0..30)
                .map(|k| [-0.9 + 0.06 * k as f64, 0.05 * k as f64])
                .collect(),
            target: Some([0.3, 1.0]),
            color: None,
        },
        LandingPanel {
            title: "no landings".into(),
            points: vec![],
            target: None,
            color: None,
        },
    ])
}

#[test]
fn table_top_view_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    check_written(&table_top_view(&landing_fig(), dir.path().join("t")).unwrap());
    let mut fig = landing_fig();
    fig.panels.insert(1, LandingPanel::blank());
    check_written(&table_top_view(&fig, dir.path().join("t_blank")).unwrap());
    let mut fig = landing_fig();
    fig.region = TableRegion::Full;
    fig.table.centre = [0.0, 1.37, 0.76];
    check_written(&table_top_view(&fig, dir.path().join("t2")).unwrap());
}

#[test]
fn table_top_view_rejects_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("t");
    assert!(matches!(
        table_top_view(&TableTopView::new(vec![]), &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let mut fig = landing_fig();
    fig.table.length = -1.0;
    assert!(matches!(
        table_top_view(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    let mut fig = landing_fig();
    fig.table.centre[2] = f64::NAN;
    assert!(matches!(
        table_top_view(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
}

fn path(dx: f64) -> Vec<[f64; 3]> {
    (0..40)
        .map(|k| {
            let t = k as f64 * 0.015;
            [dx * t, -1.5 + 4.5 * t, 0.3 + 2.0 * t - 4.9 * t * t]
        })
        .collect()
}

fn traj_fig() -> BallTrajectories {
    BallTrajectories::new(vec![
        TrajectoryPanel {
            title: "REPS".into(),
            paths: vec![path(0.1); 5],
            incoming: vec![path(0.3); 2],
            target: Some([0.1, 1.0]),
            color: None,
        },
        TrajectoryPanel {
            title: "β = 100".into(),
            paths: (0..10).map(|k| path(-0.5 + 0.1 * k as f64)).collect(),
            incoming: Vec::new(),
            target: None,
            color: None,
        },
    ])
}

#[test]
fn ball_trajectories_write_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut fig = traj_fig();
    fig.panels[1].paths[0][5] = [0.0, f64::NAN, 0.0];
    check_written(&ball_trajectories(&fig, dir.path().join("b")).unwrap());
}

#[test]
fn ball_trajectories_reject_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("b");
    assert!(matches!(
        ball_trajectories(&BallTrajectories::new(vec![]), &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let mut fig = traj_fig();
    fig.panels[0].target = Some([f64::NAN, 0.0]);
    assert!(matches!(
        ball_trajectories(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
    let mut fig = traj_fig();
    fig.opacity = 1.5;
    assert!(matches!(
        ball_trajectories(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
}

fn groups() -> Vec<ValueGroup> {
    (0..3)
        .map(|g| ValueGroup {
            label: format!("β = {}", 10u32.pow(g)),
            values: (0..50)
                .map(|k| 5.0 + g as f64 + 0.02 * (k as f64 - 25.0) * (g + 1) as f64)
                .collect(),
            color: None,
        })
        .collect()
}

#[test]
fn strip_and_histogram_write_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = groups();
    g[0].values.push(f64::NAN);
    let mut strip = Distributions::strip(g.clone(), "impact speed [m/s]");
    strip.target = Some(6.0);
    check_written(&strip_or_histogram(&strip, dir.path().join("strip")).unwrap());
    let mut hist = Distributions::histogram(g, "impact speed [m/s]", 25);
    hist.value_range = Some([4.0, 9.0]);
    check_written(&strip_or_histogram(&hist, dir.path().join("hist")).unwrap());
}

#[test]
fn strip_and_histogram_reject_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("d");
    assert!(matches!(
        strip_or_histogram(&Distributions::strip(vec![], "v"), &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let nan = vec![ValueGroup {
        label: "a".into(),
        values: vec![f64::NAN, f64::INFINITY],
        color: None,
    }];
    assert!(matches!(
        strip_or_histogram(&Distributions::strip(nan, "v"), &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    assert!(matches!(
        strip_or_histogram(&Distributions::histogram(groups(), "v", 0), &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    let mut fig = Distributions::strip(groups(), "v");
    fig.value_range = Some([3.0, 3.0]);
    assert!(matches!(
        strip_or_histogram(&fig, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    let mut fig = Distributions::strip(groups(), "v");
    fig.target = Some(f64::NAN);
    assert!(matches!(
        strip_or_histogram(&fig, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
}

fn robot_scene() -> RobotScene {
    let frames = (0..3)
        .map(|f| {
            let s = f as f64 * 0.2;
            RobotFrame {
                label: format!("frame {f}"),
                joints: vec![
                    [0.0, -1.8, 1.5],
                    [0.0, -1.8, 1.2],
                    [0.2 + s, -1.6, 1.0],
                    [0.4 + s, -1.4, 0.9],
                ],
                racket: Some(Disc {
                    centre: [0.5 + s, -1.35, 0.9],
                    normal: [0.0, 1.0, 0.3],
                    radius: 0.08,
                }),
                ball: Some([0.5, -1.0 - s, 0.9]),
                color: None,
            }
        })
        .collect();
    let ball = (0..20)
        .map(|k| [0.5, 1.0 - 0.12 * k as f64, 0.3 + 0.03 * k as f64])
        .collect();
    RobotScene::new(frames, ball)
}

#[test]
fn robot_rendering_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    check_written(&robot_rendering(&robot_scene(), dir.path().join("r")).unwrap());
    let mut scene = robot_scene();
    scene.projections = vec![Projection::Front, Projection::Top];
    scene.table = None;
    check_written(&robot_rendering(&scene, dir.path().join("r2")).unwrap());
}

#[test]
fn robot_rendering_rejects_bad_input() {
    let stem = tempfile::tempdir().unwrap().path().join("r");
    let mut scene = robot_scene();
    scene.frames[1].racket.as_mut().unwrap().normal = [0.0; 3];
    assert!(matches!(
        robot_rendering(&scene, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
    let mut scene = robot_scene();
    scene.frames[0].racket.as_mut().unwrap().radius = f64::NAN;
    assert!(matches!(
        robot_rendering(&scene, &stem).unwrap_err(),
        PlotError::NonFinite { .. }
    ));
    let mut scene = robot_scene();
    scene.projections.clear();
    assert!(matches!(
        robot_rendering(&scene, &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let empty = RobotScene {
        table: None,
        ..RobotScene::new(vec![], vec![])
    };
    assert!(matches!(
        robot_rendering(&empty, &stem).unwrap_err(),
        PlotError::EmptyData { .. }
    ));
    let mut scene = robot_scene();
    scene.projections = vec![Projection::Oblique {
        azimuth_deg: 0.0,
        elevation_deg: 120.0,
    }];
    assert!(matches!(
        robot_rendering(&scene, &stem).unwrap_err(),
        PlotError::InvalidOption { .. }
    ));
}

#[test]
fn errors_explain_what_to_change() {
    let err = learning_curves(&LearningCurves::new(vec![]), Path::new("x")).unwrap_err();
    assert!(err.to_string().contains("panels"), "{err}");
}
