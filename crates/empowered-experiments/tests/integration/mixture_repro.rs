//! A tiny `reproduce mixture`: 2 trials of 3 iterations per setting, the table with both
//! parts, the claims, the figures; a resumed run gives the same table.

use empowered_experiments::reproduce::mixture::{self, inverse};
use empowered_experiments::reproduce::ReproduceOptions;

#[test]
fn tiny_mixture_reproduction_writes_both_parts_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mix");
    let opts = ReproduceOptions {
        seed: 3,
        trials: Some(2),
        iterations: Some(3),
        progress: false,
        ..ReproduceOptions::new(out.clone())
    };
    let report = mixture::reproduce(&opts).unwrap();
    let table = std::fs::read_to_string(out.join("table_mixture.md")).unwrap();
    assert_eq!(table, report.table);
    for needle in [
        "| REPS |",
        "| mES K₀=4 β=1 |",
        "| mES K₀=4 σ*=4.95 |",
        "## Diversity targets beside the β rows",
        "## The inverse term on table tennis",
        "| β=[2.5, -2.5] on [[0, 1], [2]] |",
        "every update's sample KL",
        "covers all 4 goals",
        "impact speed shrinks its spread",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    for fig in [
        "fig_mixture_end_effectors.png",
        "fig_mixture_postures.png",
        "fig_mixture_components.png",
        "fig_mixture_target.png",
    ] {
        assert!(out.join(fig).exists(), "{fig}");
    }
    assert_eq!(inverse::config(&opts).trials, 2);
    let ids: Vec<&str> = report.claims.iter().map(|c| c.id.as_str()).collect();
    assert!(
        ids.contains(&"mixture.target.mes_k__4_sigma_4.95"),
        "{ids:?}"
    );
    let again = mixture::reproduce(&ReproduceOptions {
        resume: true,
        ..opts
    })
    .unwrap();
    assert_eq!(again.table, report.table);
}
