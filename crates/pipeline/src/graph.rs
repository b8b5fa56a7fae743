//! The job graph of one run: jobs in the order they were added, inputs pointing backwards.
//!
//! # Invariants (checked by [`Graph::validate`])
//!
//! ```text
//! for every job j and every input i of j:
//!   i = Job { job: p, output: o }  =>  p < j  and  jobs[p] declares o
//!   i.name is non-empty and unique among j's inputs
//! every parameter and extra output name is non-empty; extra outputs unique per job
//! no two jobs have the same (kind, label, params, inputs, outputs)
//! ```
//!
//! Because inputs only point to earlier jobs, the graph is acyclic by construction and the id
//! order is a topological order.
//!
//! # Planning conventions
//!
//! - **A stage that is switched off or not needed is simply not added.** The planner (the
//!   `kiln bake` command, the daemon) decides from the scene and the settings: no seams, no
//!   stitch job; no flagged node, no occlusion volume; compression off, no compress job, and the
//!   package reads the projected pages instead. There is no "disabled" job state.
//! - **Cache hits are not planned away**: the executor asks the cache for every job in order, so a
//!   hit costs one lookup and the plan stays a pure function of the scene and settings.
//! - [`Graph::prune`] drops jobs that no needed output depends on (a preview that only wants the
//!   baked pages, an API call that wants one page).

use std::collections::{BTreeMap, BTreeSet};

use serde_json::json;

use crate::error::{Error, ErrorKind, Result};
use crate::spec::{Input, JobId, JobSpec, OutputRef};

/// A DAG of jobs. Add jobs in dependency order with [`Graph::add`]; check with
/// [`Graph::validate`] (the executors do).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Graph {
    jobs: Vec<JobSpec>,
}

/// Result of [`Graph::prune`]: the smaller graph and where each old job went.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pruned {
    /// The kept jobs, in their old relative order, inputs renumbered.
    pub graph: Graph,
    /// `map[old.index()]` is the job's new id, or `None` if it was dropped.
    pub map: Vec<Option<JobId>>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// A graph of `jobs` in this order, validated.
    pub fn from_specs(jobs: Vec<JobSpec>) -> Result<Self> {
        let g = Self { jobs };
        g.validate()?;
        Ok(g)
    }

    /// Appends a job and returns its id. Its inputs should only name jobs added before it; this
    /// and the other invariants are checked by [`Graph::validate`], so planning code can add jobs
    /// without handling errors at every step.
    pub fn add(&mut self, spec: JobSpec) -> JobId {
        let id = JobId(self.jobs.len() as u32);
        self.jobs.push(spec);
        id
    }

    /// The jobs, indexed by [`JobId::index`].
    pub fn jobs(&self) -> &[JobSpec] {
        &self.jobs
    }

    /// Number of jobs.
    pub fn len(&self) -> usize {
        self.jobs.len()
    }

    /// Whether the graph has no jobs.
    pub fn is_empty(&self) -> bool {
        self.jobs.is_empty()
    }

    /// The job `id`, if it exists.
    pub fn get(&self, id: JobId) -> Option<&JobSpec> {
        self.jobs.get(id.index())
    }

    /// Every job id, in order.
    pub fn ids(&self) -> impl Iterator<Item = JobId> + '_ {
        (0..self.jobs.len() as u32).map(JobId)
    }

    /// Checks every invariant of the module docs. The message names the job (id, kind, label)
    /// and the offending input or name.
    pub fn validate(&self) -> Result<()> {
        if u32::try_from(self.jobs.len()).is_err() {
            return Err(Error::new(
                ErrorKind::Executor,
                format!(
                    "graph has {} jobs; at most 2^32 - 1 are supported",
                    self.jobs.len()
                ),
            ));
        }
        let mut seen: BTreeMap<&JobSpec, usize> = BTreeMap::new();
        for (j, spec) in self.jobs.iter().enumerate() {
            let who = || format!("job #{j} ({})", spec.describe());
            for (name, _) in spec.params.iter() {
                if name.is_empty() {
                    return Err(Error::new(
                        ErrorKind::EmptyName,
                        format!("{}: a parameter has an empty name; give it a name", who()),
                    ));
                }
            }
            let mut outs = BTreeSet::new();
            for o in &spec.outputs {
                if o.is_empty() {
                    return Err(Error::new(
                        ErrorKind::EmptyName,
                        format!("{}: an extra output has an empty name", who()),
                    ));
                }
                if spec.kind.outputs().contains(&o.as_str()) || !outs.insert(o.as_str()) {
                    return Err(Error::new(
                        ErrorKind::DuplicateOutputName,
                        format!(
                            "{}: output {o:?} is declared twice (the kind {} already declares [{}])",
                            who(),
                            spec.kind,
                            spec.kind.outputs().join(", ")
                        ),
                    ));
                }
            }
            let mut names = BTreeSet::new();
            for input in &spec.inputs {
                let name = input.name();
                if name.is_empty() {
                    return Err(Error::new(
                        ErrorKind::EmptyName,
                        format!("{}: an input has an empty name; name every input", who()),
                    ));
                }
                if !names.insert(name) {
                    return Err(Error::new(
                        ErrorKind::DuplicateInputName,
                        format!(
                            "{}: two inputs are named {name:?}; input names must be unique per job",
                            who()
                        ),
                    ));
                }
                if let Input::Job { job, output, .. } = input {
                    if job.index() >= j {
                        return Err(Error::new(
                            ErrorKind::ForwardReference,
                            format!(
                                "{}: input {name:?} reads job {job}, which is not earlier in the graph \
                                 ({} jobs before this one); add producers before their consumers",
                                who(),
                                j
                            ),
                        ));
                    }
                    let producer = &self.jobs[job.index()];
                    if !producer.declares_output(output) {
                        let declared: Vec<&str> = producer.declared_outputs().collect();
                        return Err(Error::new(
                            ErrorKind::UnknownOutput,
                            format!(
                                "{}: input {name:?} reads output {output:?} of job {job} ({}), which \
                                 declares only [{}]",
                                who(),
                                producer.describe(),
                                declared.join(", ")
                            ),
                        ));
                    }
                }
            }
            if let Some(first) = seen.insert(spec, j) {
                return Err(Error::new(
                    ErrorKind::DuplicateJob,
                    format!(
                        "{}: same kind, label, parameters and inputs as job #{first}; add each job once",
                        who()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Jobs that read an output of `id` directly, ascending, each once.
    pub fn dependents(&self, id: JobId) -> Vec<JobId> {
        self.all_dependents()
            .into_iter()
            .nth(id.index())
            .unwrap_or_default()
    }

    /// `dependents` for every job at once (one pass), indexed by job.
    pub fn all_dependents(&self) -> Vec<Vec<JobId>> {
        let mut deps = vec![Vec::new(); self.jobs.len()];
        for (j, spec) in self.jobs.iter().enumerate() {
            for p in self.upstream(spec) {
                if let Some(list) = deps.get_mut(p.index())
                    && list.last() != Some(&JobId(j as u32))
                {
                    list.push(JobId(j as u32));
                }
            }
        }
        deps
    }

    /// The distinct jobs `spec` reads from, ascending.
    pub fn upstream(&self, spec: &JobSpec) -> BTreeSet<JobId> {
        spec.inputs
            .iter()
            .filter_map(|i| match i {
                Input::Job { job, .. } => Some(*job),
                Input::Blob { .. } => None,
            })
            .collect()
    }

    /// A topological order (producers before consumers). For a valid graph this is the id
    /// order, which is also the order the executors prefer among ready jobs.
    pub fn topological_order(&self) -> Result<Vec<JobId>> {
        self.validate()?;
        Ok(self.ids().collect())
    }

    /// Keeps only the jobs that `needed` outputs depend on (the producers of `needed` and,
    /// transitively, everything they read) and renumbers them in their old relative order.
    ///
    /// Errors: [`ErrorKind::UnknownJob`] or [`ErrorKind::UnknownOutput`] if a needed output does
    /// not exist; any [`Graph::validate`] error.
    pub fn prune(&self, needed: &[OutputRef]) -> Result<Pruned> {
        self.validate()?;
        let mut keep = vec![false; self.jobs.len()];
        for r in needed {
            let Some(spec) = self.get(r.job) else {
                return Err(Error::new(
                    ErrorKind::UnknownJob,
                    format!(
                        "prune: needed output {:?} of job {}, but the graph has {} jobs",
                        r.output,
                        r.job,
                        self.jobs.len()
                    ),
                ));
            };
            if !spec.declares_output(&r.output) {
                return Err(Error::new(
                    ErrorKind::UnknownOutput,
                    format!(
                        "prune: job {} ({}) declares no output {:?}",
                        r.job,
                        spec.describe(),
                        r.output
                    ),
                ));
            }
            keep[r.job.index()] = true;
        }
        // Inputs point backwards, so one reverse sweep reaches every transitive producer.
        for j in (0..self.jobs.len()).rev() {
            if keep[j] {
                for p in self.upstream(&self.jobs[j]) {
                    keep[p.index()] = true;
                }
            }
        }
        let mut map = vec![None; self.jobs.len()];
        let mut graph = Graph::new();
        for (j, spec) in self.jobs.iter().enumerate() {
            if !keep[j] {
                continue;
            }
            let mut spec = spec.clone();
            for input in &mut spec.inputs {
                if let Input::Job { job, .. } = input {
                    // Producers are kept before consumers, so the new id exists.
                    *job = map[job.index()].unwrap_or(*job);
                }
            }
            map[j] = Some(graph.add(spec));
        }
        Ok(Pruned { graph, map })
    }

    /// A JSON description for debugging and `kiln inspect`: every job with its id, kind,
    /// version, label, params, inputs, declared outputs and direct dependents.
    pub fn to_json(&self) -> serde_json::Value {
        let deps = self.all_dependents();
        let jobs: Vec<serde_json::Value> = self
            .jobs
            .iter()
            .enumerate()
            .map(|(j, spec)| {
                json!({
                    "id": j,
                    "kind": spec.kind,
                    "version": spec.kind.version(),
                    "label": spec.label,
                    "params": spec.params,
                    "inputs": spec.inputs,
                    "outputs": spec.declared_outputs().collect::<Vec<_>>(),
                    "dependents": deps[j],
                })
            })
            .collect();
        json!({ "jobs": jobs })
    }
}
