//! The paper's §3.1 findings, checked by assertions at a small size (one repeat, 300 pairs):
//! a reward model ranks trajectories well inside its training region and worse as the
//! evaluation region grows past it; larger training regions rank the full grid better; more
//! feedback ranks better. The Morse network's AUROC is computed next to the variance's.

#![allow(clippy::unwrap_used)]

use pbrl::study::coverage::{CoverageConfig, run};

#[test]
fn coverage_study_reproduces_the_papers_qualitative_findings() {
    let c = CoverageConfig {
        repeats: 1,
        pairs: 300,
        epochs: 30,
        train_regions: vec![3, 9],
        feedback_counts: vec![10, 300],
        feedback_regions: vec![9],
        morse_iterations: 150,
        morse_hidden: 64,
        ..CoverageConfig::default()
    };
    let r = run(&c, &mut |l| eprintln!("{l}"));
    for g in &r.regions {
        let row: Vec<String> = g
            .spearman
            .iter()
            .map(|s| format!("{:.3}", s.mean))
            .collect();
        eprintln!("train {}: {}", g.region, row.join(" "));
    }
    let s = |train: usize, eval: usize| {
        let g = r.regions.iter().find(|g| g.region == train).unwrap();
        g.spearman[eval - 1].mean
    };
    assert!(s(3, 3) > 0.8, "inside a small training region: {}", s(3, 3));
    for eval in 5..=9 {
        assert!(
            s(3, eval) < s(3, 3) - 0.4,
            "falls once the evaluation region grows past the training region: {} on region {eval} vs {} on 3",
            s(3, eval),
            s(3, 3)
        );
    }
    assert!(
        s(9, 9) > s(3, 9) + 0.2,
        "a larger training region ranks the full grid better: {} vs {}",
        s(9, 9),
        s(3, 9)
    );
    let fb = |n: usize| r.feedback.iter().find(|f| f.1 == n).unwrap().2.mean;
    assert!(
        fb(300) > fb(10),
        "more feedback ranks better: {} vs {}",
        fb(300),
        fb(10)
    );
    let g3 = r.regions.iter().find(|g| g.region == 3).unwrap();
    assert!(g3.auroc_morse.mean.is_finite() && g3.auroc_variance.mean.is_finite());
    assert!(
        g3.morse_out.mean > g3.morse_in.mean,
        "M is higher outside the preference buffer's region: {:?}",
        g3
    );
}
