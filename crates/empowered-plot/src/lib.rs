//! Figures of the *Empowered Skills* experiments, written as PNG and SVG.
//!
//! This crate knows nothing of algorithms or tasks: every figure function takes plain
//! data (`Vec<f64>`, `[f64; 2]`, `[f64; 3]`, `String` labels) in a struct defined here
//! and an output path *stem*; it writes `stem.png` and `stem.svg` and returns their
//! paths as [`Written`]. Text is drawn with an embedded DejaVu Sans (Bitstream Vera
//! licence, see `assets/DejaVuSans-LICENSE.txt`), so no system fonts or libraries
//! are needed.
//!
//! | function | thesis figure |
//! |---|---|
//! | [`learning_curves`] | 5.1, 5.5: mean ± std of metrics over iterations |
//! | [`arm_postures`] | 5.2: overlaid planar arm postures per setting |
//! | [`scatter_panels`] | 5.3: named 2-D point sets per setting |
//! | [`table_top_view`] | 5.6, 5.9: landing points on the table |
//! | [`ball_trajectories`] | 5.7: 3-D ball paths, side and top view |
//! | [`strip_or_histogram`] | 5.8: 1-D outcomes per setting |
//! | [`robot_rendering`] | 5.4: robot stick figure, racket, ball and table |
//!
//! # Colours
//!
//! The `i`-th series, panel or group is drawn in [`palette`]`(i)` unless it sets its
//! own colour; targets are red crosses ([`Rgb::TARGET`]).
//!
//! # Invalid and non-finite input
//!
//! Input is validated before anything is drawn. No panel at all, or no finite datum in
//! the whole figure, is [`PlotError::EmptyData`]; a `std` or `x` whose length differs
//! from its `mean` is [`PlotError::LengthMismatch`]. *Data* values that are NaN or
//! infinite (curve points, point coordinates, polyline vertices, histogram values)
//! are skipped: the point is left out and a line or band is broken there. *Configured*
//! values (targets, axis ranges, table sizes, discs, thresholds) must be finite, else
//! [`PlotError::NonFinite`]; out-of-range options are [`PlotError::InvalidOption`].
//! A file that cannot be written is [`PlotError::Io`]. Nothing panics.
//!
//! # Example
//!
//! ```
//! use empowered_plot::{learning_curves, CurvePanel, CurveSeries, LearningCurves};
//!
//! let dir = tempfile::tempdir()?;
//! let reward: Vec<f64> = (0..75).map(|i| -1e5 * (-0.1 * i as f64).exp() - 2e3).collect();
//! let std = vec![500.0; 75];
//! let fig = LearningCurves::new(vec![CurvePanel::new(
//!     "Average reward",
//!     "reward",
//!     vec![CurveSeries::new("REPS", reward).with_std(std)],
//! )
//! .symlog(1.0)]);
//! let written = learning_curves(&fig, dir.path().join("fig5_1"))?;
//! assert!(written.png.exists() && written.svg.exists());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod arms;
mod clip;
mod curves;
mod distributions;
mod error;
mod render;
mod robot;
mod scatter;
mod style;
mod table;
mod ticks;
mod trajectories;

pub use arms::{arm_postures, ArmPanel, ArmPostures};
pub use curves::{learning_curves, CurvePanel, CurveSeries, LearningCurves, YScale};
pub use distributions::{strip_or_histogram, DistributionStyle, Distributions, ValueGroup};
pub use error::PlotError;
pub use render::Written;
pub use robot::{robot_rendering, Disc, Projection, RobotFrame, RobotScene};
pub use scatter::{scatter_panels, PointSet, ScatterPanel, ScatterPanels, Shape};
pub use style::{palette, Marker, Rgb, PALETTE};
pub use table::{table_top_view, LandingPanel, TableGeometry, TableRegion, TableTopView};
pub use trajectories::{ball_trajectories, BallTrajectories, TrajectoryPanel};
