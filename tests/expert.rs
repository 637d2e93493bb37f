//! The scripted expert's regression test: its results on the first 24 chains of the default
//! list (scene D, seed 0) are pinned line for line. A change to the simulator, the controller
//! or the expert that changes any of them fails here; if the change is meant, regenerate the
//! file from a 1000-chain run (`playtable eval --chains 1000 --record none --out DIR`, then
//! `head -24 DIR/chains.jsonl`) and say in the commit what moved and by how much.

use playtable::eval::Evaluator;
use playtable::sim::Scene;

const PINNED: &str = include_str!("golden/expert_first_24_chains.jsonl");

#[test]
fn the_expert_reproduces_its_pinned_chains() {
    let pinned: Vec<&str> = PINNED.lines().collect();
    let outcome = Evaluator::new(Scene::load("D").unwrap(), "D")
        .built_in("scripted")
        .chains(pinned.len())
        .jobs(2)
        .run()
        .unwrap();
    let list =
        playtable::sim::chains::generate(playtable::sim::TaskTable::bundled(), pinned.len(), 0);
    for (r, chain) in outcome.chains.iter().zip(&list) {
        r.check(Some(chain))
            .unwrap_or_else(|e| panic!("chain {}: {e}", r.index));
    }
    let now: Vec<String> = outcome
        .chains
        .iter()
        .map(|r| serde_json::to_string(r).unwrap())
        .collect();
    let changed: Vec<String> = now
        .iter()
        .zip(&pinned)
        .enumerate()
        .filter(|(_, (a, b))| a != *b)
        .map(|(i, (a, b))| format!("chain {i}:\n  pinned {b}\n  now    {a}"))
        .collect();
    let avg_now = outcome.report.scores.avg_len;
    assert!(
        changed.is_empty(),
        "{} of {} pinned expert chains changed (avg len now {avg_now:.3}):\n{}",
        changed.len(),
        pinned.len(),
        changed.join("\n")
    );
    assert_eq!(now.len(), pinned.len());
}
