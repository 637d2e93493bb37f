//! Remote policies (`--policy ws://HOST:PORT`) against policy servers run in this test process:
//! openpi's protocol, decoded here with rmpv independently of playtable's encoder.

mod common;

use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{fails_with, ok, playtable, playtable_env};
use rmpv::Value;
use tungstenite::Message;

/// How the test server answers.
#[derive(Clone, Copy, PartialEq)]
enum Behaviour {
    /// A chunk of two actions computed from robot_obs.
    Chunks,
    /// Bytes that are not msgpack.
    Garbage,
    /// Never answers.
    Silent,
    /// A text frame (openpi's server sends its traceback so), then closes.
    Traceback,
    /// Answers this many requests, then drops the connection and stops listening.
    DieAfter(usize),
}

/// What the server saw and sent.
#[derive(Default)]
struct Log {
    /// Per request: the keys with their dtype and shape (or "str").
    keys: Vec<Vec<(String, String)>>,
    prompts: Vec<String>,
    sent: Vec<[f32; 7]>,
    authorization: Vec<String>,
}

fn key_str(k: &Value) -> String {
    match k {
        Value::String(s) => s.as_str().unwrap_or_default().to_string(),
        Value::Binary(b) => String::from_utf8_lossy(b).into_owned(),
        other => other.to_string(),
    }
}

fn field<'v>(map: &'v Value, key: &str) -> Option<&'v Value> {
    map.as_map()?
        .iter()
        .find(|(k, _)| key_str(k) == key)
        .map(|(_, v)| v)
}

/// A numpy array from openpi's encoding: (dtype, shape, data).
fn ndarray(v: &Value) -> (String, Vec<u64>, Vec<u8>) {
    assert_eq!(field(v, "__ndarray__"), Some(&Value::Boolean(true)));
    let dtype = field(v, "dtype").unwrap().as_str().unwrap().to_string();
    let shape = field(v, "shape")
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_u64().unwrap())
        .collect();
    let data = field(v, "data").unwrap().as_slice().unwrap().to_vec();
    (dtype, shape, data)
}

fn pack(v: &Value) -> Vec<u8> {
    let mut out = Vec::new();
    rmpv::encode::write_value(&mut out, v).unwrap();
    out
}

fn f32_array(shape: &[u64], values: &[f32]) -> Value {
    Value::Map(vec![
        (Value::Binary(b"__ndarray__".to_vec()), Value::Boolean(true)),
        (
            Value::Binary(b"data".to_vec()),
            Value::Binary(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ),
        (Value::Binary(b"dtype".to_vec()), Value::from("<f4")),
        (
            Value::Binary(b"shape".to_vec()),
            Value::Array(shape.iter().map(|n| Value::from(*n)).collect()),
        ),
    ])
}

/// The server's actions for one robot_obs: two relative actions toward x = 0.
fn chunk_for(robot_obs: &[f32]) -> [[f32; 7]; 2] {
    let dx = (-robot_obs[0] / 0.02).clamp(-1.0, 1.0) * 0.5;
    [
        [dx, 0.01, -0.01, 0.0, 0.0, 0.0, 1.0],
        [dx * 0.5, -0.01, 0.01, 0.0, 0.0, 0.0, -1.0],
    ]
}

/// Serves on `listener` until the test ends (or `DieAfter`); each connection on its thread.
fn serve(listener: TcpListener, behaviour: Behaviour, log: Arc<Mutex<Log>>) {
    std::thread::spawn(move || {
        let answered = Arc::new(Mutex::new(0usize));
        for stream in listener.incoming() {
            let Ok(stream) = stream else { break };
            let log = log.clone();
            let answered = answered.clone();
            let auth = log.clone();
            let handle = std::thread::spawn(move || {
                let callback =
                    |req: &tungstenite::handshake::server::Request,
                     resp: tungstenite::handshake::server::Response| {
                        if let Some(a) = req.headers().get("Authorization") {
                            auth.lock()
                                .unwrap()
                                .authorization
                                .push(a.to_str().unwrap_or_default().to_string());
                        }
                        Ok(resp)
                    };
                let Ok(mut ws) = tungstenite::accept_hdr(stream, callback) else {
                    return;
                };
                let meta = Value::Map(vec![(Value::from("server"), Value::from("test"))]);
                if ws.send(Message::Binary(pack(&meta).into())).is_err() {
                    return;
                }
                loop {
                    let msg = match ws.read() {
                        Ok(Message::Binary(b)) => b,
                        Ok(_) => continue,
                        Err(_) => return,
                    };
                    let obs = rmpv::decode::read_value(&mut &msg[..]).unwrap();
                    let mut keys = Vec::new();
                    let mut robot = Vec::new();
                    for (k, v) in obs.as_map().unwrap() {
                        let k = key_str(k);
                        if let Some(s) = v.as_str() {
                            log.lock().unwrap().prompts.push(s.to_string());
                            keys.push((k, "str".to_string()));
                            continue;
                        }
                        let (dtype, shape, data) = ndarray(v);
                        if k == "robot_obs" {
                            robot = data
                                .chunks_exact(4)
                                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                                .collect();
                        }
                        keys.push((k, format!("{dtype} {shape:?}")));
                    }
                    log.lock().unwrap().keys.push(keys);
                    match behaviour {
                        Behaviour::Silent => {
                            std::thread::sleep(Duration::from_secs(30));
                            return;
                        }
                        Behaviour::Garbage => {
                            let _ = ws.send(Message::Binary(vec![0x92, 0x01].into()));
                            continue;
                        }
                        Behaviour::Traceback => {
                            let _ = ws.send(Message::Text(
                                "Traceback (most recent call last):\n  ValueError: bad obs".into(),
                            ));
                            let _ = ws.close(None);
                            return;
                        }
                        Behaviour::DieAfter(n) => {
                            let mut a = answered.lock().unwrap();
                            if *a >= n {
                                return;
                            }
                            *a += 1;
                        }
                        Behaviour::Chunks => {}
                    }
                    let chunk = chunk_for(&robot);
                    let flat: Vec<f32> = chunk.iter().flatten().copied().collect();
                    let reply = Value::Map(vec![
                        (Value::from("actions"), f32_array(&[2, 7], &flat)),
                        (
                            Value::from("server_timing"),
                            Value::Map(vec![(Value::from("infer_ms"), Value::F64(0.1))]),
                        ),
                    ]);
                    log.lock().unwrap().sent.extend(chunk);
                    if ws.send(Message::Binary(pack(&reply).into())).is_err() {
                        return;
                    }
                }
            });
            if let Behaviour::DieAfter(_) = behaviour {
                // One connection, then the server is gone (the listener closes with this
                // thread).
                let _ = handle.join();
                break;
            }
        }
    });
}

/// A server on a free port; returns its URL and log.
fn server(behaviour: Behaviour) -> (String, Arc<Mutex<Log>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("ws://{}", listener.local_addr().unwrap());
    let log = Arc::new(Mutex::new(Log::default()));
    serve(listener, behaviour, log.clone());
    (url, log)
}

fn eval(policy: &str, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "eval",
        "--policy",
        policy,
        "--chains",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    playtable(&args)
}

#[test]
fn the_actions_the_server_sent_are_the_ones_executed() {
    let (url, log) = server(Behaviour::Chunks);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let policy = format!("{url},send=robot_obs+prompt");
    ok(&eval(&policy, &out, &["--record", "all"]));
    let rec = playtable::replay::Recording::open(&out.join("recordings/chain_0000.mcap")).unwrap();
    let log = log.lock().unwrap();
    let chains = std::fs::read_to_string(out.join("chains.jsonl")).unwrap();
    let chain: playtable::eval::ChainResult =
        serde_json::from_str(chains.lines().next().unwrap()).unwrap();
    assert_eq!(rec.actions.len() as u32, chain.steps.iter().sum::<u32>());
    let requests: u32 = chain.steps.iter().map(|s| s.div_ceil(2)).sum();
    assert_eq!(
        log.keys.len() as u32,
        requests,
        "one request per chunk of two"
    );
    // The actions executed, in order, are the chunks sent, less what a finished subtask
    // dropped; each chunk was computed from the observation it was asked with.
    let mut sent = log.sent.chunks_exact(2);
    let mut t = 0;
    for s in &chain.steps {
        for k in 0..*s as usize {
            let playtable::sim::Action::CartesianRel(got) = rec.actions[t] else {
                panic!("step {t}: {:?}", rec.actions[t])
            };
            if k % 2 == 0 {
                let chunk = sent.next().unwrap();
                assert_eq!(got, chunk[0], "step {t}");
                assert_eq!(chunk_for(&rec.robot_obs[t])[0], got, "step {t}");
            } else {
                assert_eq!(got, chunk_for(&rec.robot_obs[t - 1])[1], "step {t}");
            }
            t += 1;
        }
    }
    assert_eq!(
        log.keys[0],
        vec![
            ("robot_obs".to_string(), "<f4 [15]".to_string()),
            ("prompt".to_string(), "str".to_string())
        ]
    );
    assert_eq!(log.prompts[0], chain.instructions[0]);
    ok(&playtable(&[
        "replay",
        "--verify",
        out.join("recordings/chain_0000.mcap").to_str().unwrap(),
    ]));
    let r = common::json(&out.join("results.json"));
    assert_eq!(r["policy_time"]["calls"], requests);
}

#[test]
fn images_keys_and_sizes_follow_the_options() {
    let (url, log) = server(Behaviour::Chunks);
    let dir = tempfile::tempdir().unwrap();
    // The defaults: both cameras as uint8 HWC, robot_obs, prompt.
    ok(&eval(&url, &dir.path().join("a"), &["--record", "none"]));
    let first = log.lock().unwrap().keys[0].clone();
    assert_eq!(
        first,
        vec![
            ("rgb_static".to_string(), "|u1 [200, 200, 3]".to_string()),
            ("rgb_gripper".to_string(), "|u1 [84, 84, 3]".to_string()),
            ("robot_obs".to_string(), "<f4 [15]".to_string()),
            ("prompt".to_string(), "str".to_string()),
        ]
    );
    // Renamed, resized, with depth.
    let policy = format!(
        "{url},send=rgb_static+depth_gripper+robot_obs,key.rgb_static=observation/image,resize=224x224"
    );
    ok(&eval(&policy, &dir.path().join("b"), &["--record", "none"]));
    let last = log.lock().unwrap().keys.last().unwrap().clone();
    assert_eq!(
        last,
        vec![
            (
                "observation/image".to_string(),
                "|u1 [224, 224, 3]".to_string()
            ),
            ("depth_gripper".to_string(), "<f4 [224, 224]".to_string()),
            ("robot_obs".to_string(), "<f4 [15]".to_string()),
        ]
    );
}

#[test]
fn the_api_key_goes_in_openpis_header() {
    let (url, log) = server(Behaviour::Chunks);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let policy = format!("{url},send=robot_obs");
    let args = [
        "eval",
        "--policy",
        &policy,
        "--chains",
        "1",
        "--record",
        "none",
        "--out",
        out.to_str().unwrap(),
    ];
    ok(&playtable_env(
        &args,
        &[("PLAYTABLE_POLICY_API_KEY", "s3cret")],
    ));
    assert!(log
        .lock()
        .unwrap()
        .authorization
        .iter()
        .all(|a| a == "Api-Key s3cret"));
    // The key is in no output file.
    for f in ["run.json", "results.json", "chains.jsonl"] {
        assert!(!std::fs::read_to_string(out.join(f))
            .unwrap()
            .contains("s3cret"));
    }
}

#[test]
fn bad_servers_end_the_run_with_the_chain_and_step_and_never_hang() {
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let (url, _) = server(Behaviour::Garbage);
    let e = fails_with(
        &eval(&format!("{url},send=robot_obs"), &dir.path().join("g"), &[]),
        "chain 0",
    );
    assert!(e.contains("step 0") && e.contains("not msgpack"), "{e}");

    let (url, _) = server(Behaviour::Traceback);
    let e = fails_with(
        &eval(&format!("{url},send=robot_obs"), &dir.path().join("t"), &[]),
        "the server reported an error",
    );
    assert!(e.contains("ValueError: bad obs"), "{e}");

    let (url, _) = server(Behaviour::Silent);
    let e = fails_with(
        &eval(
            &format!("{url},send=robot_obs,timeout=0.5,reconnects=1"),
            &dir.path().join("s"),
            &[],
        ),
        "no answer within 0.5 s",
    );
    assert!(e.contains("after 1 reconnects"), "{e}");
    assert!(started.elapsed() < Duration::from_secs(60));

    // Nothing listening: refused before the run starts, no output folder made.
    let free = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("ws://{}", free.local_addr().unwrap());
    drop(free);
    let never = dir.path().join("never");
    let e = fails_with(&eval(&url, &never, &[]), &url);
    assert!(e.contains("connecting"), "{e}");
    assert!(!never.exists());
}

#[test]
fn a_run_whose_server_died_resumes_when_it_is_back() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let url = format!("ws://{addr},send=robot_obs,reconnects=1");
    let log = Arc::new(Mutex::new(Log::default()));
    // Chain 0 (one subtask, 180 requests) finishes; the server dies early in chain 1.
    serve(listener, Behaviour::DieAfter(200), log.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = |url: &str| {
        vec![
            "eval".to_string(),
            "--policy".into(),
            url.to_string(),
            "--chains".into(),
            "2".into(),
            "--jobs".into(),
            "1".into(),
            "--record".into(),
            "none".into(),
            "--out".into(),
            out.to_str().unwrap().to_string(),
        ]
    };
    let a = args(&url);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let e = fails_with(&playtable(&a), "chain 1");
    assert!(e.contains("after 1 reconnects"), "{e}");
    // The server is back on the same port: the rerun keeps chain 0 and runs chain 1.
    let listener = TcpListener::bind(addr).unwrap();
    let log2 = Arc::new(Mutex::new(Log::default()));
    serve(listener, Behaviour::Chunks, log2.clone());
    ok(&playtable(&a));
    let chains = std::fs::read_to_string(out.join("chains.jsonl")).unwrap();
    assert_eq!(chains.lines().count(), 2);
    assert_eq!(
        log2.lock().unwrap().keys.len(),
        180,
        "only chain 1 ran again"
    );
}
