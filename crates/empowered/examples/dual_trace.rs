//! Prints the dual solver's convergence history on a benchmark-sized problem.
use empowered::dual::{solve_reps, EmpoweredDual, SolverOptions};
use empowered::outcome::{BoxRegion, Quadrature, QuadratureConfig, RbfFeatures};
use empowered::rng::stream;
use empowered::{sample_population, standardize, Gaussian};
use rand::RngExt;

fn main() {
    let beta: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1e4);
    let q = Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap();
    let thetas = sample_population(&q, 50, 3, 0);
    let mut rng = stream(4, &[]);
    let rewards: Vec<f64> = thetas
        .iter()
        .map(|t| -1e4 * t.iter().map(|v| v * v).sum::<f64>())
        .collect();
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .map(|t| {
            vec![
                (t[0] * 0.5).tanh() + 0.01 * rng.random::<f64>(),
                (t[1] * 0.5).tanh(),
            ]
        })
        .collect();
    let (r, s) = standardize(&rewards);
    let region = BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap();
    let quad = Quadrature::for_region(&region, &QuadratureConfig::default(), 0);
    let f = RbfFeatures::from_outcomes(&outcomes, 20, 2.0 / 64.0, &mut stream(0, &[2, 0])).unwrap();
    let phi = f.matrix(&outcomes);
    let nodes = quad.node_features(&f);
    let log_w = vec![quad.log_weight; nodes.len()];
    let opts = SolverOptions::default();
    let reps = solve_reps(&r, 0.5, &opts);
    let dual = EmpoweredDual {
        r: &r,
        phi: &phi,
        nodes: &nodes,
        log_w: &log_w,
        beta: beta / s,
        epsilon: 0.5,
        l2: 0.0,
    };
    let t = std::time::Instant::now();
    let sol = dual.solve(reps.eta, &opts);
    println!(
        "beta' {:.3e} time {:?} status {} iters {}",
        beta / s,
        t.elapsed(),
        sol.status,
        sol.iterations
    );
    let mut x = vec![sol.eta.ln()];
    x.extend(&sol.nu);
    let t = std::time::Instant::now();
    for _ in 0..100 {
        std::hint::black_box(dual.eval(&x, false));
    }
    println!("eval(value+gradient): {:?}", t.elapsed() / 100);
    let t = std::time::Instant::now();
    for _ in 0..100 {
        std::hint::black_box(dual.eval(&x, true));
    }
    println!("eval(+hessian): {:?}", t.elapsed() / 100);
    for (i, h) in sol.history.iter().enumerate() {
        println!(
            "{i:3} g {:.12e} res {:.3e} deta {:.3e} trials {}",
            h.0, h.1, h.2, h.3
        );
    }
}
