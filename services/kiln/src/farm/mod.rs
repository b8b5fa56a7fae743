//! The build farm: a level's jobs run on `kiln worker` processes that share a NATS JetStream
//! work queue and a content-addressed store (the daemon's `/v1/cas`).
//!
//! ```text
//!  kiln bake --farm (coordinator)              NATS JetStream                  kiln worker (xN)
//!  plan, run front jobs locally
//!  job ready: PUT description + inputs ──► CAS
//!            publish kiln.jobs.<kind> ──────► stream KILN_JOBS (work queue,
//!            (Nats-Msg-Id = job key)          de-dup by message id)
//!                                             consumer kiln-workers ──────────► fetch 1
//!                                             (durable, pull, explicit ack)     GET description, inputs
//!                                                                               (BLAKE3 checked)
//!                                                                               run (progress acks)
//!                                                                     CAS ◄──── PUT outputs
//!  KV watch ◄──────────────────────────────── KV kiln-results[key] ◄────────── done {outputs, stats}
//!  GET outputs, action record                                                    then ack
//! ```
//!
//! - **Exactly one result per key.** A job's message id is its key, so a second publish within
//!   the stream's duplicate window is dropped by the server; a worker that finds a `done` entry
//!   for its key with every output in the CAS acknowledges without running (the case of a worker
//!   killed between reporting and acking). Results are deterministic functions of the key, so
//!   a job that does run twice (after an expired `ack_wait`) writes the same bytes.
//! - **Nothing acked before it is stored**: a worker uploads the outputs, then writes the
//!   completion, then acks. A worker killed at any point leaves the message unacked, and the
//!   server redelivers it after `ack_wait`; a live worker sends `AckKind::Progress` every quarter
//!   of `ack_wait`, so only dead workers lose their jobs.
//! - **Failures end.** A worker whose job fails records `attempt_failed` (with the error) and naks;
//!   on the last delivery (`max_deliver`) it records `failed` and acks, so the message leaves the
//!   stream. If the last delivery's worker dies, the server's `MAX_DELIVERIES` advisory tells the
//!   coordinator, which fails the job with the last error seen and deletes the message (a work
//!   queue keeps a message after its last delivery).
//! - **The coordinator owns its action cache.** It writes the action record of a farm job into
//!   its own store after it fetched (and so verified) every output; workers never write the
//!   coordinator's records. The daemon has no action-record route; the completion entry in the
//!   `kiln-results` KV bucket is the worker's report.
//!
//! # Why these dependencies
//!
//! - `async-nats` (0.53, features `jetstream` and `kv` only): the official Rust client of NATS;
//!   JetStream gives the work queue, de-duplication, redelivery and the KV bucket of results
//!   from one server with no other moving part. Default features are trimmed (no websockets,
//!   object store or service API); `nkeys` stays for `--nats-creds` files, `ring` for TLS.
//! - `futures-util`: `StreamExt::next` over the client's message streams.
//! - `reqwest` (no default features: plain HTTP, no TLS stack): the worker's and coordinator's
//!   client of the daemon's `GET|HEAD|PUT /v1/cas/{digest}`; `zstd` decodes the blobs it GETs
//!   with `Accept-Encoding: zstd` (the store's files as they are: rasters come at about a quarter
//!   of their size, which is what the CAS's bandwidth at 128 workers is spent on, BENCH.md 8b).

pub mod build;
pub mod coordinator;
pub mod worker;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context as _, bail};
use async_nats::jetstream;
use cas::Digest;
use serde::{Deserialize, Serialize};

/// The work-queue stream of jobs.
pub const STREAM: &str = "KILN_JOBS";
/// Subjects of jobs: `kiln.jobs.<kind>`.
pub const SUBJECT_PREFIX: &str = "kiln.jobs";
/// The durable pull consumer every worker shares (a work queue allows one unfiltered consumer).
pub const CONSUMER: &str = "kiln-workers";
/// The KV bucket of completions, keyed by job key (hex).
pub const RESULTS: &str = "kiln-results";

/// The queue's settings, applied when the stream and consumer are first created (an existing
/// consumer keeps its own).
#[derive(Debug, Clone, Copy)]
pub struct QueueSettings {
    /// How long a delivered job may go without an ack or a progress ack before the server
    /// redelivers it. Workers send progress every quarter of it, so this bounds how long a dead
    /// worker holds a job, not how long a job may run.
    pub ack_wait: Duration,
    /// Deliveries of a job before it fails for good.
    pub max_deliver: i64,
    /// Jobs delivered and not yet acked, over all workers.
    pub max_ack_pending: i64,
    /// How long the server remembers a message id for de-duplication.
    pub duplicate_window: Duration,
}

impl Default for QueueSettings {
    /// Measured job lengths (BENCH.md): tiles of the default 64k texels take 0.1 to 5 s at draft,
    /// front jobs under 1 s; 30 s without a heartbeat means the worker is gone.
    fn default() -> Self {
        Self {
            ack_wait: Duration::from_secs(30),
            max_deliver: 4,
            max_ack_pending: 1024,
            duplicate_window: Duration::from_secs(120),
        }
    }
}

/// Where the farm is: the NATS server and the CAS, and how to authenticate to each.
#[derive(Debug, Clone)]
pub struct FarmOptions {
    /// NATS server URL (`nats://host:4222`).
    pub nats: String,
    /// A NATS credentials file (JWT + nkey seed), if the server wants one.
    pub nats_creds: Option<PathBuf>,
    /// The CAS: a daemon's base URL (`http://host:7777`), or a folder every machine shares.
    pub cas: String,
    /// A file holding the daemon's bearer token (for `PUT`).
    pub token_file: Option<PathBuf>,
    /// Queue settings.
    pub queue: QueueSettings,
}

/// A job on the queue: its key and its description's digest in the CAS.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobMessage {
    /// The job key (hex).
    pub key: String,
    /// The job kind.
    pub kind: String,
    /// The label, for logs.
    pub label: String,
    /// Digest of the `proto::JobDescription` JSON in the CAS.
    pub description: Digest,
}

/// What a completion entry says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompletionStatus {
    /// A worker took the job (delivery `attempt`) and is running it: what `/v1/jobs` and the
    /// events name the worker by. Not a result: a coordinator waits on.
    Running,
    /// Ran (or was answered by the worker's cache); every output is in the CAS.
    Done,
    /// One delivery failed; the job will be delivered again.
    AttemptFailed,
    /// Failed on its last delivery: the job's final state.
    Failed,
}

/// A worker's report of a job, the value of `kiln-results[key]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Completion {
    /// What happened.
    pub status: CompletionStatus,
    /// The job key (hex).
    pub key: String,
    /// The job kind (for metrics; empty in entries of older workers).
    #[serde(default)]
    pub kind: String,
    /// The worker's name.
    pub worker: String,
    /// Which delivery this was (1 for the first).
    pub attempt: i64,
    /// Outputs by name (when done).
    #[serde(default)]
    pub outputs: BTreeMap<String, Digest>,
    /// The runner's stats (when done), their floats sent exactly ([`exact_floats`]).
    #[serde(default, with = "exact_floats")]
    pub stats: serde_json::Map<String, serde_json::Value>,
    /// Seconds the job ran on the worker.
    #[serde(default)]
    pub seconds: f64,
    /// The error (when failed).
    #[serde(default)]
    pub error: Option<String>,
}

impl Completion {
    /// A report of `status` without outputs, stats or error.
    pub fn new(
        status: CompletionStatus,
        key: &str,
        kind: &str,
        worker: &str,
        attempt: i64,
    ) -> Self {
        Completion {
            status,
            key: key.to_owned(),
            kind: kind.to_owned(),
            worker: worker.to_owned(),
            attempt,
            outputs: Default::default(),
            stats: Default::default(),
            seconds: 0.0,
            error: None,
        }
    }
}

/// The NATS side of the farm: connection, stream, consumer and results bucket.
pub struct Queue {
    /// The core client (advisories).
    pub client: async_nats::Client,
    /// JetStream.
    pub js: jetstream::Context,
    /// The job stream.
    pub stream: jetstream::stream::Stream,
    /// Completions.
    pub results: jetstream::kv::Store,
}

/// The subject of a job of `kind`.
pub fn subject(kind: &str) -> String {
    format!("{SUBJECT_PREFIX}.{kind}")
}

impl Queue {
    /// Connects and creates the stream and the results bucket if they are missing.
    pub async fn connect(opts: &FarmOptions, name: &str) -> anyhow::Result<Queue> {
        let mut connect = async_nats::ConnectOptions::new()
            .name(name)
            .connection_timeout(Duration::from_secs(5));
        if let Some(creds) = &opts.nats_creds {
            connect = connect
                .credentials_file(creds)
                .await
                .with_context(|| format!("cannot read NATS credentials {}", creds.display()))?;
        }
        let client =
            tokio::time::timeout(Duration::from_secs(20), connect.connect(opts.nats.as_str()))
                .await
                .with_context(|| format!("no NATS server answered at {} in 20 s", opts.nats))?
                .with_context(|| format!("cannot connect to NATS at {}", opts.nats))?;
        let js = jetstream::new(client.clone());
        let q = opts.queue;
        let stream = js
            .get_or_create_stream(jetstream::stream::Config {
                name: STREAM.to_owned(),
                subjects: vec![format!("{SUBJECT_PREFIX}.>")],
                retention: jetstream::stream::RetentionPolicy::WorkQueue,
                storage: jetstream::stream::StorageType::File,
                duplicate_window: q.duplicate_window,
                ..Default::default()
            })
            .await
            .context("cannot create the job stream (is JetStream on? `nats-server -js`)")?;
        let results = match js.get_key_value(RESULTS).await {
            Ok(kv) => kv,
            Err(_) => match js
                .create_key_value(jetstream::kv::Config {
                    bucket: RESULTS.to_owned(),
                    history: 1,
                    max_age: Duration::from_secs(7 * 24 * 3600),
                    ..Default::default()
                })
                .await
            {
                Ok(kv) => kv,
                // Another process created it first.
                Err(_) => js
                    .get_key_value(RESULTS)
                    .await
                    .context("cannot create the results bucket")?,
            },
        };
        Ok(Queue {
            client,
            js,
            stream,
            results,
        })
    }

    /// The shared durable pull consumer, created with `settings` if missing.
    pub async fn consumer(
        &self,
        settings: &QueueSettings,
    ) -> anyhow::Result<jetstream::consumer::PullConsumer> {
        self.stream
            .get_or_create_consumer(
                CONSUMER,
                jetstream::consumer::pull::Config {
                    durable_name: Some(CONSUMER.to_owned()),
                    ack_policy: jetstream::consumer::AckPolicy::Explicit,
                    ack_wait: settings.ack_wait,
                    max_deliver: settings.max_deliver,
                    max_ack_pending: settings.max_ack_pending,
                    ..Default::default()
                },
            )
            .await
            .context("cannot create the workers' consumer")
    }

    /// The shared consumer's state on the server (pending, unacked, idle workers), if it can
    /// be read.
    pub async fn consumer_info(&self) -> Option<jetstream::consumer::Info> {
        let mut c = self
            .stream
            .get_consumer::<jetstream::consumer::pull::Config>(CONSUMER)
            .await
            .ok()?;
        c.info().await.ok().cloned()
    }

    /// The completion recorded for `key`, if any (an unreadable one is none).
    pub async fn completion(&self, key: &str) -> anyhow::Result<Option<Completion>> {
        let v = self
            .results
            .get(key)
            .await
            .with_context(|| format!("cannot read the result of job {key}"))?;
        Ok(v.and_then(|b| serde_json::from_slice(&b).ok()))
    }

    /// Records `c` under its key.
    pub async fn report(&self, c: &Completion) -> anyhow::Result<()> {
        self.results
            .put(&c.key, serde_json::to_vec(c)?.into())
            .await
            .with_context(|| format!("cannot record the result of job {}", c.key))?;
        Ok(())
    }
}

/// The farm's content-addressed store, as workers and coordinators reach it.
#[derive(Debug, Clone)]
pub enum Cas {
    /// A daemon's `/v1/cas`.
    Http {
        /// The client.
        client: reqwest::Client,
        /// Base URL without the trailing slash.
        base: String,
        /// The bearer token for `PUT`.
        token: Option<String>,
    },
    /// A store folder every machine mounts.
    Dir(cas::Store),
}

impl Cas {
    /// `http://...` is a daemon; anything else a store folder.
    pub fn open(url: &str, token_file: Option<&Path>) -> anyhow::Result<Cas> {
        if url.starts_with("http://") || url.starts_with("https://") {
            let token = match token_file {
                Some(p) => Some(
                    std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read the token file {}", p.display()))?
                        .trim()
                        .to_owned(),
                ),
                None => None,
            };
            let client = reqwest::Client::builder()
                .timeout(Duration::from_secs(300))
                .build()?;
            Ok(Cas::Http {
                client,
                base: url.trim_end_matches('/').to_owned(),
                token,
            })
        } else {
            let dir = url.strip_prefix("file://").unwrap_or(url);
            Ok(Cas::Dir(cas::Store::open(dir).with_context(|| {
                format!("cannot open the shared store at {dir}")
            })?))
        }
    }

    /// The blob `d`, its BLAKE3 checked.
    pub async fn get(&self, d: &Digest) -> anyhow::Result<Vec<u8>> {
        let bytes = match self {
            Cas::Http { client, base, .. } => {
                // The store's file as it is (zstd), a quarter of the bytes of a raster.
                let r = client
                    .get(format!("{base}/v1/cas/{d}"))
                    .header("accept-encoding", "zstd")
                    .send()
                    .await
                    .with_context(|| format!("GET blob {d}"))?;
                if !r.status().is_success() {
                    bail!("GET blob {d}: {}", r.status());
                }
                let zstd = r
                    .headers()
                    .get("content-encoding")
                    .is_some_and(|v| v.as_bytes().eq_ignore_ascii_case(b"zstd"));
                let body = r.bytes().await.with_context(|| format!("GET blob {d}"))?;
                if zstd {
                    zstd::stream::decode_all(&body[..])
                        .with_context(|| format!("GET blob {d}: the CAS sent bad zstd"))?
                } else {
                    body.to_vec()
                }
            }
            Cas::Dir(store) => store.get(d).with_context(|| format!("blob {d}"))?,
        };
        let got = Digest::of(&bytes);
        if got != *d {
            bail!("blob {d}: the CAS sent bytes of digest {got}; refusing a corrupt input");
        }
        Ok(bytes)
    }

    /// Whether the CAS has `d`.
    pub async fn contains(&self, d: &Digest) -> anyhow::Result<bool> {
        match self {
            Cas::Http { client, base, .. } => {
                let r = client
                    .head(format!("{base}/v1/cas/{d}"))
                    .send()
                    .await
                    .with_context(|| format!("HEAD blob {d}"))?;
                Ok(r.status().is_success())
            }
            Cas::Dir(store) => Ok(store.contains(d)),
        }
    }

    /// Whether `c` is done with every output in the CAS (a result to use without running).
    pub async fn has_result(&self, c: &Completion) -> anyhow::Result<bool> {
        if c.status != CompletionStatus::Done {
            return Ok(false);
        }
        for d in c.outputs.values() {
            if !self.contains(d).await? {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Stores `bytes`, whose digest is `d`.
    pub async fn put(&self, d: &Digest, bytes: Vec<u8>) -> anyhow::Result<()> {
        match self {
            Cas::Http {
                client,
                base,
                token,
            } => {
                let mut req = client
                    .put(format!("{base}/v1/cas/{d}"))
                    .header("content-type", "application/octet-stream")
                    .body(bytes);
                if let Some(t) = token {
                    req = req.bearer_auth(t);
                }
                let r = req.send().await.with_context(|| format!("PUT blob {d}"))?;
                if !r.status().is_success() {
                    let status = r.status();
                    let body = r.text().await.unwrap_or_default();
                    bail!("PUT blob {d}: {status} {body}");
                }
                Ok(())
            }
            Cas::Dir(store) => {
                store
                    .put_reader_expecting(&bytes[..], d)
                    .with_context(|| format!("storing blob {d}"))?;
                Ok(())
            }
        }
    }

    /// Copies `d` from `local` to the CAS unless it is there.
    pub async fn upload_from(&self, local: &cas::Store, d: &Digest) -> anyhow::Result<()> {
        if self.contains(d).await? {
            return Ok(());
        }
        let bytes = local.get(d).with_context(|| format!("local blob {d}"))?;
        self.put(d, bytes).await
    }

    /// Copies `d` from the CAS into `local` (checked) unless it is there.
    pub async fn download_into(&self, local: &cas::Store, d: &Digest) -> anyhow::Result<()> {
        if local.contains(d) {
            return Ok(());
        }
        let bytes = self.get(d).await?;
        local
            .put_reader_expecting(&bytes[..], d)
            .with_context(|| format!("storing blob {d} locally"))?;
        Ok(())
    }
}

/// Stats cross the queue as JSON, and serde_json's default parser may round a float one ulp off
/// (its `float_roundtrip` feature is off in this workspace), which would make a farm bake's
/// manifest differ from a local one. So every float is sent as the hex of its bits:
/// `"f64:3fb999999999999a"`; a string that begins `f64:` or `str:` gets `str:` in front.
pub mod exact_floats {
    use serde::{Deserialize as _, Deserializer, Serialize as _, Serializer};
    use serde_json::{Map, Value};

    fn encode(v: &Value) -> Value {
        match v {
            Value::Number(n) if !(n.is_i64() || n.is_u64()) => match n.as_f64() {
                Some(x) => Value::String(format!("f64:{:016x}", x.to_bits())),
                None => v.clone(),
            },
            Value::String(s) if s.starts_with("f64:") || s.starts_with("str:") => {
                Value::String(format!("str:{s}"))
            }
            Value::Array(a) => Value::Array(a.iter().map(encode).collect()),
            Value::Object(m) => {
                Value::Object(m.iter().map(|(k, v)| (k.clone(), encode(v))).collect())
            }
            _ => v.clone(),
        }
    }

    fn decode(v: Value) -> Value {
        match v {
            Value::String(s) => {
                if let Some(bits) = s.strip_prefix("f64:")
                    && let Ok(bits) = u64::from_str_radix(bits, 16)
                    && let Some(n) = serde_json::Number::from_f64(f64::from_bits(bits))
                {
                    Value::Number(n)
                } else if let Some(rest) = s.strip_prefix("str:") {
                    Value::String(rest.to_owned())
                } else {
                    Value::String(s)
                }
            }
            Value::Array(a) => Value::Array(a.into_iter().map(decode).collect()),
            Value::Object(m) => Value::Object(m.into_iter().map(|(k, v)| (k, decode(v))).collect()),
            v => v,
        }
    }

    /// Serializes `m` with its floats as bits.
    pub fn serialize<S: Serializer>(m: &Map<String, Value>, s: S) -> Result<S::Ok, S::Error> {
        m.iter()
            .map(|(k, v)| (k.clone(), encode(v)))
            .collect::<Map<_, _>>()
            .serialize(s)
    }

    /// The inverse of [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Map<String, Value>, D::Error> {
        Ok(Map::deserialize(d)?
            .into_iter()
            .map(|(k, v)| (k, decode(v)))
            .collect())
    }

    #[cfg(test)]
    mod tests {
        /// Floats whose shortest decimal form serde_json's default parser may misround, strings
        /// that look like the encoding, integers and nesting all come back exactly.
        #[test]
        fn stats_round_trip_bit_exactly() {
            let stats = serde_json::json!({
                "a": 2.8414879992014334e-8, "b": [0.1, 1e-300, -0.0, 3],
                "c": {"d": "f64:0", "e": "str:x", "f": "plain", "g": u64::MAX}
            });
            let c = super::super::Completion {
                status: super::super::CompletionStatus::Done,
                key: String::new(),
                kind: String::new(),
                worker: String::new(),
                attempt: 1,
                outputs: Default::default(),
                stats: stats.as_object().unwrap().clone(),
                seconds: 0.0,
                error: None,
            };
            let back: super::super::Completion =
                serde_json::from_slice(&serde_json::to_vec(&c).unwrap()).unwrap();
            let bits = |v: &serde_json::Value| v.as_f64().unwrap().to_bits();
            assert_eq!(bits(&back.stats["a"]), 2.8414879992014334e-8f64.to_bits());
            assert_eq!(bits(&back.stats["b"][2]), (-0.0f64).to_bits());
            assert_eq!(serde_json::Value::Object(back.stats), stats);
        }
    }
}
