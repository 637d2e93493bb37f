//! Evaluating a policy from a Rust `#[test]`: run a small chain set and assert on the
//! scores with the same gates as `playtable eval --fail-under`.
//!
//! ```
//! use playtable::policy::Noop;
//! use playtable::testing::Evaluation;
//!
//! let report = Evaluation::new("D").chains(2).run(|_chain| Box::new(Noop)).unwrap();
//! assert_eq!(report.scores.chains, 2);
//! // A policy that holds still completes nothing: this gate fails, and says by how much.
//! let failed = report.check(&["avg_len=0.5"]).unwrap_err();
//! assert!(failed[0].contains("avg_len 0.0000 < 0.5"));
//! report.assert_gates(&["avg_len=0", "success@1=0"]);
//! ```

use playtable_policy::Policy;
use playtable_sim::Scene;

use crate::eval::{ChainResult, EvalError, Evaluator, RenderMode, Scores};
use crate::gates::{check_all, Gate};

/// A small evaluation to run from a test.
#[derive(Debug, Clone)]
pub struct Evaluation {
    scene: String,
    chains: usize,
    seed: u64,
    jobs: usize,
    render: RenderMode,
}

/// What an [`Evaluation`] gives back.
#[derive(Debug, Clone)]
pub struct Report {
    /// One result per chain, in chain order.
    pub results: Vec<ChainResult>,
    /// success@1..5, average length, per task.
    pub scores: Scores,
}

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum TestingError {
    /// The scene did not load.
    #[error(transparent)]
    Sim(#[from] playtable_sim::SimError),
    /// The evaluation failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

impl Evaluation {
    /// The first 10 chains of the default list (seed 0) on `scene` (a bundled name or a
    /// path), on one thread, with cameras when the policy needs images.
    pub fn new(scene: &str) -> Evaluation {
        Evaluation {
            scene: scene.to_string(),
            chains: 10,
            seed: 0,
            jobs: 1,
            render: RenderMode::Auto,
        }
    }

    /// How many chains (the head of the generated list).
    pub fn chains(mut self, n: usize) -> Evaluation {
        self.chains = n;
        self
    }

    /// The chain list's seed.
    pub fn seed(mut self, seed: u64) -> Evaluation {
        self.seed = seed;
        self
    }

    /// Worker threads; results do not depend on it.
    pub fn jobs(mut self, jobs: usize) -> Evaluation {
        self.jobs = jobs;
        self
    }

    /// When to render the cameras.
    pub fn render(mut self, mode: RenderMode) -> Evaluation {
        self.render = mode;
        self
    }

    /// Runs the protocol with one policy per chain from `make(chain index)`.
    pub fn run<F>(&self, make: F) -> Result<Report, TestingError>
    where
        F: Fn(usize) -> Box<dyn Policy> + Sync,
    {
        let scene = Scene::load(&self.scene)?;
        let outcome = Evaluator::new(scene, &self.scene)
            .policy("test", |i| Ok(make(i)))
            .chains(self.chains)
            .seed(self.seed)
            .jobs(self.jobs)
            .render(self.render)
            .run()?;
        Ok(Report {
            scores: outcome.report.scores,
            results: outcome.chains,
        })
    }
}

impl Report {
    /// Checks gates written as on the command line (`avg_len=3.5`, `success@5=0.4`,
    /// `task:open_drawer=0.9`); the failures, explained, when any does not hold.
    pub fn check(&self, gates: &[&str]) -> Result<(), Vec<String>> {
        let mut errors = Vec::new();
        let mut parsed = Vec::new();
        for g in gates {
            match g.parse::<Gate>() {
                Ok(g) => parsed.push(g),
                Err(e) => errors.push(e.to_string()),
            }
        }
        errors.extend(
            check_all(&self.scores, &parsed, None)
                .iter()
                .map(|f| f.to_string()),
        );
        if errors.is_empty() {
            Ok(())
        } else {
            Err(errors)
        }
    }

    /// Panics, listing every failed gate, unless all hold: for `#[test]` functions.
    #[track_caller]
    pub fn assert_gates(&self, gates: &[&str]) {
        if let Err(failures) = self.check(gates) {
            panic!(
                "{} of {} gates failed on {} chains:\n  {}",
                failures.len(),
                gates.len(),
                self.scores.chains,
                failures.join("\n  ")
            );
        }
    }
}
