//! `report.html`: one self-contained page per run that people look at. The run's identity,
//! success@1..5 as a chart, per-task success sorted by failure rate, each task's failures
//! grouped by reason, the recorded failures as a gallery of animations with the commands that
//! replay them, and with a baseline the deltas and the chains that changed outcome.
//!
//! Every number on the page is read from the run's own files (`results.json`, `run.json`,
//! `chains.jsonl`, `recordings/`): the page never scores anything itself. No script, no
//! network: inline SVG and CSS, the animations embedded as GIFs.

pub mod chart;
pub mod gallery;
pub mod reasons;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;

use super::escape as esc;
use crate::eval::{read_chains, ChainResult, EvalError, RunId, RunReport, Scores};
use gallery::Animation;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A run file is missing or not what it should be.
    #[error(transparent)]
    Run(#[from] EvalError),
    /// A recording could not be read or animated.
    #[error("{path}: {message}")]
    Recording {
        /// The recording.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// The baseline could not be read.
    #[error("{path}: {message}")]
    Baseline {
        /// The baseline's `results.json`.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
}

/// How the page is made. `PageOptions::default()` is what `eval` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct PageOptions {
    /// Every how many control steps a frame goes into an animation (default 4: 7.5 frames
    /// per simulated second, a 360-step subtask in 90 frames, about 0.6 MB).
    pub every: usize,
    /// Animations at most, the first failed chains by index (default 10, as many as `eval`
    /// records by default).
    pub max_animations: usize,
}

impl Default for PageOptions {
    fn default() -> Self {
        PageOptions {
            every: 4,
            max_animations: 10,
        }
    }
}

/// A run to compare with: its scores, and its chains when its `chains.jsonl` lies beside its
/// `results.json`.
#[derive(Debug, Clone)]
pub struct Baseline {
    /// The baseline's `results.json`.
    pub path: PathBuf,
    /// Its scores.
    pub scores: Scores,
    /// Its chains, when there are some beside it.
    pub chains: Option<Vec<ChainResult>>,
}

impl Baseline {
    /// Reads a baseline `results.json` (of this or an older playtable: only its scores are
    /// needed) and the `chains.jsonl` beside it, if any.
    pub fn read(path: &Path) -> Result<Baseline, ReportError> {
        let bad = |message: String| ReportError::Baseline {
            path: path.to_path_buf(),
            message,
        };
        let text = playtable_sim::input::read_text(
            path,
            playtable_sim::input::limits::RUN_FILE,
            "baseline results.json",
        )
        .map_err(|e| bad(e.to_string()))?;
        let scores: Scores = serde_json::from_str(&text)
            .map_err(|e| bad(format!("not a playtable results.json: {e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let chains = if dir.join("chains.jsonl").is_file() {
            Some(read_chains(dir)?)
        } else {
            None
        };
        Ok(Baseline {
            path: path.to_path_buf(),
            scores,
            chains,
        })
    }
}

/// Everything the page shows, read from a run's folder.
#[derive(Debug, Clone)]
pub struct PageData {
    /// The run's folder, as the user named it (the replay commands use it).
    pub dir: PathBuf,
    /// `run.json`, when there is one.
    pub id: Option<RunId>,
    /// `results.json`.
    pub report: RunReport,
    /// `chains.jsonl`.
    pub chains: Vec<ChainResult>,
    /// The failed chains' animations.
    pub animations: Vec<Animation>,
    /// The run compared with.
    pub baseline: Option<Baseline>,
}

impl PageData {
    /// Reads run folder `dir`, and animates the failed chains recorded in `dir/recordings/`
    /// or in one of `recording_dirs`' (a merged run's shard folders).
    pub fn read(
        dir: &Path,
        recording_dirs: &[PathBuf],
        baseline: Option<Baseline>,
        opts: &PageOptions,
    ) -> Result<PageData, ReportError> {
        let report = crate::eval::read_report(dir)?;
        let id = crate::eval::read_run_id(dir)?;
        let chains = read_chains(dir)?;
        let mut dirs = vec![dir.to_path_buf()];
        dirs.extend(recording_dirs.iter().cloned());
        let animations = gallery::animations(&chains, &dirs, opts.every, opts.max_animations)?;
        Ok(PageData {
            dir: dir.to_path_buf(),
            id,
            report,
            chains,
            animations,
            baseline,
        })
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}%", x * 100.0)
}

/// A signed difference in percentage points, coloured by direction.
fn delta_pp(now: f64, before: f64) -> String {
    let d = (now - before) * 100.0;
    let class = if d > 0.05 {
        "up"
    } else if d < -0.05 {
        "down"
    } else {
        "muted"
    };
    format!(r#"<span class="{class}">{d:+.1} pp</span>"#)
}

fn rate(success: usize, attempts: usize) -> f64 {
    success as f64 / attempts.max(1) as f64
}

/// The page.
pub fn render(data: &PageData) -> String {
    let r = &data.report;
    let s = &r.scores;
    let mut h = String::new();
    let title = format!(
        "playtable: policy {} on scene {}, {} chains",
        r.policy, r.scene, s.chains
    );
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{}</title><style>{}</style></head><body>\n",
        esc(&title),
        include_str!("style.css")
    );
    let _ = writeln!(h, "<h1>{}</h1>", esc(&title));
    headline(&mut h, data);
    identity(&mut h, data);
    per_task(&mut h, data);
    failures(&mut h, data);
    gallery_section(&mut h, data);
    if let Some(b) = &data.baseline {
        changed(&mut h, data, b);
    }
    let _ = writeln!(
        h,
        "<footer>Made by <code>playtable report</code> {} from this run's <code>results.json</code>, <code>run.json</code> and <code>chains.jsonl</code>: the same numbers, never scored again.</footer>\n</body></html>",
        esc(&r.playtable_version)
    );
    h
}

fn headline(h: &mut String, data: &PageData) {
    let s = &data.report.scores;
    let base = data.baseline.as_ref().map(|b| &b.scores);
    let _ = write!(
        h,
        r#"<section class="headline"><div class="avg" id="avg-len" data-avg-len="{}">{:.3}<small>average length (tasks done in a row, of 5)"#,
        s.avg_len, s.avg_len
    );
    if let Some(b) = base {
        let d = s.avg_len - b.avg_len;
        let class = if d > 0.0005 {
            "up"
        } else if d < -0.0005 {
            "down"
        } else {
            "muted"
        };
        let _ = write!(
            h,
            r#"; baseline {:.3}, <span class="{class}">{d:+.3}</span>"#,
            b.avg_len
        );
    }
    let _ = write!(h, "</small></div><div>");
    h.push_str(&chart::success_chart(
        &s.success_rate,
        base.map(|b| &b.success_rate),
    ));
    if base.is_some() {
        h.push_str(r##"<div class="legend"><i style="background:#0072B2"></i>this run<i style="border:2px solid #E69F00"></i>baseline</div>"##);
    }
    h.push_str("</div></section>\n");
    let _ = write!(
        h,
        r#"<div class="scroll"><table id="success"><tr><th>tasks in a row</th>"#
    );
    for k in 1..=5 {
        let _ = write!(h, r#"<th class="num">{k}</th>"#);
    }
    h.push_str("</tr><tr><th>success</th>");
    for (k, v) in s.success_rate.iter().enumerate() {
        let _ = write!(
            h,
            r#"<td class="num" data-k="{}" data-rate="{v}">{}</td>"#,
            k + 1,
            pct(*v)
        );
    }
    h.push_str("</tr>");
    if let Some(b) = base {
        h.push_str("<tr><th>baseline</th>");
        for v in &b.success_rate {
            let _ = write!(h, r#"<td class="num">{}</td>"#, pct(*v));
        }
        h.push_str("</tr><tr><th>change</th>");
        for (v, bv) in s.success_rate.iter().zip(&b.success_rate) {
            let _ = write!(h, r#"<td class="num">{}</td>"#, delta_pp(*v, *bv));
        }
        h.push_str("</tr>");
    }
    h.push_str("</table></div>\n");
}

fn identity(h: &mut String, data: &PageData) {
    let r = &data.report;
    let s = &r.scores;
    let mut rows: Vec<(&str, String)> = vec![
        ("policy", r.policy.clone()),
        ("scene", format!("{} (hash {})", r.scene, r.scene_hash)),
        ("seed", r.seed.to_string()),
        ("chains", s.chains.to_string()),
    ];
    if let Some(id) = &data.id {
        rows.push((
            "chain list",
            format!("{} chains, hash {}", id.chains, id.chain_list_hash),
        ));
        rows.push((
            "variation (--vary)",
            if id.vary { "yes" } else { "no" }.into(),
        ));
    }
    if let Some((i, n)) = r.shard {
        rows.push(("shard", format!("{i}/{n}")));
    }
    rows.push((
        "cameras",
        if r.render {
            "rendered every step"
        } else {
            "not rendered (failed chains re-run with cameras when recorded)"
        }
        .into(),
    ));
    rows.push((
        "renderer",
        r.renderer.clone().unwrap_or_else(|| "none".into()),
    ));
    rows.push(("playtable", r.playtable_version.clone()));
    rows.push((
        "wall time",
        format!(
            "{:.1} s for {} control steps ({:.0} steps/s)",
            r.wall_seconds, s.steps, r.steps_per_second
        ),
    ));
    rows.push((
        "policy time",
        match r.policy_seconds_per_call() {
            Some(t) => format!(
                "{:.3} ms per call (p50 {:.3}, p99 {:.3}) over {} calls ({:.1} s)",
                t * 1e3,
                r.policy_time.p50_seconds * 1e3,
                r.policy_time.p99_seconds * 1e3,
                r.policy_time.calls,
                r.policy_time.seconds,
            ),
            None => "not measured".into(),
        },
    ));
    if r.simulator_time.calls > 0 {
        rows.push((
            "simulator time",
            format!(
                "{:.3} ms per step (p50 {:.3}, p99 {:.3}; physics, cameras, task check)",
                r.simulator_time.mean_seconds * 1e3,
                r.simulator_time.p50_seconds * 1e3,
                r.simulator_time.p99_seconds * 1e3,
            ),
        ));
    }
    rows.push((
        "simulated time",
        format!("{:.0} s", s.steps as f64 * r.control_period_s),
    ));
    rows.push(("output folder", data.dir.display().to_string()));
    h.push_str("<h2>Run</h2><div class=\"scroll\"><table id=\"identity\">");
    for (k, v) in rows {
        let _ = write!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(&v));
    }
    h.push_str("</table></div>\n");
}

fn per_task(h: &mut String, data: &PageData) {
    let s = &data.report.scores;
    let base = data.baseline.as_ref().map(|b| &b.scores);
    let mut tasks: Vec<(&String, usize, usize)> = s
        .per_task
        .iter()
        .map(|(n, t)| (n, t.success, t.attempts))
        .collect();
    // The worst first: by failure rate, then by failures, then by name.
    tasks.sort_by(|a, b| {
        rate(a.1, a.2)
            .total_cmp(&rate(b.1, b.2))
            .then((b.2 - b.1).cmp(&(a.2 - a.1)))
            .then(a.0.cmp(b.0))
    });
    h.push_str("<h2>Per task</h2><p class=\"muted\">Sorted by failure rate, the worst first. Attempts: chains that reached the task.</p><div class=\"scroll\"><table id=\"tasks\"><tr><th>task</th><th class=\"num\">success / attempts</th><th>rate</th>");
    if base.is_some() {
        h.push_str("<th class=\"num\">baseline</th><th class=\"num\">change</th>");
    }
    h.push_str("</tr>");
    for (name, ok, n) in tasks {
        let v = rate(ok, n);
        let _ = write!(
            h,
            r##"<tr class="task" data-task="{}" data-success="{ok}" data-attempts="{n}"><td>{}</td><td class="num">{ok} / {n}</td><td><span class="rate"><span style="width:{:.1}%"></span></span>{}</td>"##,
            esc(name),
            if ok < n {
                format!(r##"<a href="#fail-{}">{}</a>"##, esc(name), esc(name))
            } else {
                esc(name)
            },
            v * 100.0,
            pct(v)
        );
        if let Some(b) = base {
            match b.per_task.get(name) {
                Some(t) => {
                    let bv = rate(t.success, t.attempts);
                    let _ = write!(
                        h,
                        r#"<td class="num">{} / {}</td><td class="num">{}</td>"#,
                        t.success,
                        t.attempts,
                        delta_pp(v, bv)
                    );
                }
                None => h.push_str(r#"<td class="num muted">not attempted</td><td></td>"#),
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table></div>\n");
}

/// The chain indices of a group, linked to their animations where there is one.
fn chain_links(chains: &[usize], animated: &BTreeMap<usize, &Animation>) -> String {
    let shown: Vec<String> = chains
        .iter()
        .take(40)
        .map(|c| {
            if animated.contains_key(c) {
                format!(r##"<a href="#chain-{c}">{c}</a>"##)
            } else {
                c.to_string()
            }
        })
        .collect();
    let more = chains.len().saturating_sub(40);
    let mut s = shown.join(", ");
    if more > 0 {
        let _ = write!(s, " and {more} more");
    }
    s
}

fn failures(h: &mut String, data: &PageData) {
    let groups = reasons::group(&data.chains);
    let animated: BTreeMap<usize, &Animation> =
        data.animations.iter().map(|a| (a.chain, a)).collect();
    h.push_str("<h2>Why tasks failed</h2>");
    if groups.is_empty() {
        h.push_str("<p>No chain failed.</p>\n");
        return;
    }
    h.push_str("<p class=\"muted\">The failed check's reason at the subtask's last step, from <code>chains.jsonl</code>; measured numbers are put into ranges so that alike failures count together (thresholds as written).</p>");
    for t in &groups {
        let _ = write!(
            h,
            r#"<h3 id="fail-{}">{} <span class="muted">({} failed)</span></h3><div class="scroll"><table class="reasons" data-task="{}"><tr><th class="num">chains</th><th>reason</th><th>which</th></tr>"#,
            esc(&t.task),
            esc(&t.task),
            t.failed,
            esc(&t.task)
        );
        for g in &t.groups {
            let _ = write!(
                h,
                r#"<tr class="reason" data-count="{}"><td class="num">{}</td><td>{}</td><td>{}</td></tr>"#,
                g.chains.len(),
                g.chains.len(),
                esc(&g.reason),
                chain_links(&g.chains, &animated)
            );
        }
        h.push_str("</table></div>\n");
    }
}

/// The policy a replay command continues with: the run's own when `--policy` can name it
/// (built in, an ONNX model), else the scripted expert.
fn replay_policy(policy: &str) -> &str {
    if playtable_policy::PolicySpec::parse(policy).is_ok() {
        policy
    } else {
        "scripted"
    }
}

fn gallery_section(h: &mut String, data: &PageData) {
    let failed = data
        .chains
        .iter()
        .filter(|r| r.completed < r.tasks.len())
        .count();
    h.push_str("<h2>Recorded failures</h2>");
    if data.animations.is_empty() {
        let why = if failed == 0 {
            "No chain failed."
        } else {
            "No failed chain was recorded (<code>eval --record failures</code> records the first ones)."
        };
        let _ = writeln!(h, "<p>{why}</p>");
        return;
    }
    let _ = write!(
        h,
        "<p class=\"muted\">{} of {failed} failed chains, each its failed subtask: the static camera, the gripper camera, and the step, instruction and check written below.</p><div class=\"gallery\" id=\"gallery\">",
        data.animations.len()
    );
    let policy = replay_policy(&data.report.policy);
    for a in &data.animations {
        let Some(r) = data.chains.iter().find(|r| r.index == a.chain) else {
            continue;
        };
        let k = r.completed;
        let task = r.tasks.get(k).map(String::as_str).unwrap_or("?");
        let instruction = r.instructions.get(k).map(String::as_str).unwrap_or("");
        let tasks: Vec<String> = r
            .tasks
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let class = match i.cmp(&k) {
                    std::cmp::Ordering::Less => "done-task",
                    std::cmp::Ordering::Equal => "failed-task",
                    std::cmp::Ordering::Greater => "muted",
                };
                format!(r#"<span class="{class}">{}</span>"#, esc(t))
            })
            .collect();
        let rec = a.recording.display().to_string();
        let gif = base64::engine::general_purpose::STANDARD.encode(&a.gif);
        let _ = write!(
            h,
            r#"<figure id="chain-{c}" data-chain="{c}" data-task="{task_attr}" data-frames="{frames}"><img alt="chain {c}, subtask {sub} ({task_attr}) from step {from}: {frames} frames" src="data:image/gif;base64,{gif}"><figcaption><b>chain {c}</b>, subtask {sub} of {n}: <b>{task_html}</b> &ldquo;{instr}&rdquo;<br>{tasks}<br>check: {reason}<br>replay it step by step: <code class="cmd">playtable replay --verify {rec}</code>let the policy try again from the subtask's start (step {from}): <code class="cmd">playtable replay {rec} --from {from} --policy {policy}</code></figcaption></figure>"#,
            c = a.chain,
            task_attr = esc(task),
            task_html = esc(task),
            frames = a.frames,
            sub = k + 1,
            n = r.tasks.len(),
            from = a.from_step,
            instr = esc(instruction),
            tasks = tasks.join(" &rarr; "),
            reason = esc(&reasons::reason_of(r)),
            rec = esc(&shell_word(&rec)),
            policy = esc(policy),
        );
    }
    h.push_str("</div>\n");
}

/// `s` quoted for a POSIX shell when it needs to be.
fn shell_word(s: &str) -> String {
    let plain = s
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+:=@,".contains(c));
    if plain && !s.is_empty() {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn changed(h: &mut String, data: &PageData, b: &Baseline) {
    let _ = write!(
        h,
        "<h2>Against the baseline</h2><p class=\"muted\">Baseline: <code>{}</code>.</p>",
        esc(&b.path.display().to_string())
    );
    let Some(before) = &b.chains else {
        h.push_str("<p>The baseline has no <code>chains.jsonl</code> beside its <code>results.json</code>: which chains changed cannot be told.</p>\n");
        return;
    };
    let before: BTreeMap<usize, &ChainResult> = before.iter().map(|r| (r.index, r)).collect();
    let mut rows = Vec::new();
    let mut common = 0;
    for r in &data.chains {
        let Some(was) = before.get(&r.index) else {
            continue;
        };
        common += 1;
        if was.tasks != r.tasks {
            continue;
        }
        if was.completed != r.completed {
            rows.push((r, *was));
        }
    }
    let better = rows
        .iter()
        .filter(|(r, w)| r.completed > w.completed)
        .count();
    let _ = write!(
        h,
        "<p id=\"changed-summary\" data-changed=\"{}\">Of {common} chains in both runs, {} changed outcome: {better} better, {} worse.</p>",
        rows.len(),
        rows.len(),
        rows.len() - better
    );
    if rows.is_empty() {
        return;
    }
    h.push_str("<div class=\"scroll\"><table id=\"changed\"><tr><th class=\"num\">chain</th><th class=\"num\">tasks done, baseline &rarr; now</th><th>now fails at</th></tr>");
    for (r, w) in rows {
        let class = if r.completed > w.completed {
            "up"
        } else {
            "down"
        };
        let now = if r.completed < r.tasks.len() {
            esc(&format!(
                "{}: {}",
                r.tasks[r.completed],
                reasons::reason_of(r)
            ))
        } else {
            "(all done)".into()
        };
        let _ = write!(
            h,
            r#"<tr data-chain="{}"><td class="num">{}</td><td class="num {class}">{} &rarr; {}</td><td>{now}</td></tr>"#,
            r.index, r.index, w.completed, r.completed
        );
    }
    h.push_str("</table></div>\n");
}

#[cfg(test)]
mod tests;
