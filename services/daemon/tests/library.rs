//! Issue 20, step 4: the daemon as a library. It runs on a listener its caller bound, as one
//! future that ends with its shutdown signal, and its router answers in-process (no socket)
//! with the same guards and errors as over the network.

mod common;

use std::sync::Arc;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use common::{TestBaker, wait_for};
use tower::ServiceExt;

const LEVEL: &[u8] = br#"{"asset": {"version": "2.0"}}"#;

async fn json_of(response: axum::response::Response) -> serde_json::Value {
    let bytes = axum::body::to_bytes(response.into_body(), 1 << 20)
        .await
        .unwrap();
    serde_json::from_slice(&bytes).unwrap()
}

/// `serve` on a caller's listener bakes and serves the project, and returns once the shutdown
/// future completes; after that the port accepts nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_daemon_runs_on_a_listener_the_caller_bound_until_its_shutdown_signal() {
    let project = tempfile::tempdir().unwrap();
    std::fs::write(project.path().join("room.gltf"), LEVEL).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let daemon = tokio::spawn(daemon::serve(
        common::config(project.path()),
        Arc::new(TestBaker::default()),
        listener,
        async {
            let _ = stopped.await;
        },
    ));
    let base = format!("http://{addr}");
    let health = reqwest::get(format!("{base}/healthz")).await.unwrap();
    assert_eq!(health.status(), 200);
    wait_for("the level to be ready", || async {
        let list: serde_json::Value = reqwest::get(format!("{base}/v1/levels"))
            .await
            .ok()?
            .json()
            .await
            .ok()?;
        (list["levels"][0]["status"] == "ready").then_some(())
    })
    .await;
    stop.send(()).unwrap();
    daemon.await.unwrap().unwrap();
    assert!(
        tokio::net::TcpStream::connect(addr).await.is_err(),
        "the port still accepts after shutdown"
    );
}

/// `RunningServer::app` is the daemon's router over its state: called in-process it lists the
/// levels the daemon baked, answers an unknown level and an unknown route with the JSON errors of
/// `proto/openapi.yaml`, and keeps the Host guard.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_router_answers_in_process_with_the_same_guards() {
    let project = tempfile::tempdir().unwrap();
    std::fs::write(project.path().join("room.gltf"), LEVEL).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let server = daemon::start_on(
        common::config(project.path()),
        Arc::new(TestBaker::default()),
        listener,
    )
    .await
    .unwrap();
    let host = server.local_addr().to_string();
    let get = |path: &str, host: &str| {
        Request::get(path)
            .header(header::HOST, host)
            .body(Body::empty())
            .unwrap()
    };
    let levels = wait_for("the level to be ready in-process", || async {
        let r = server.app().oneshot(get("/v1/levels", &host)).await.ok()?;
        let list = json_of(r).await;
        (list["levels"][0]["status"] == "ready").then_some(list)
    })
    .await;
    assert_eq!(levels["levels"][0]["id"], "room.gltf");

    let r = server
        .app()
        .oneshot(get("/v1/levels/nothere.gltf", &host))
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::NOT_FOUND);
    assert_eq!(json_of(r).await["error"]["code"], "not_found");

    let r = server
        .app()
        .oneshot(get("/v2/anything", &host))
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::NOT_FOUND);
    let body = json_of(r).await;
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("no route GET /v2/anything"),
        "{body}"
    );

    let r = server
        .app()
        .oneshot(get("/v1/levels", "attacker.example"))
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::FORBIDDEN);
    assert_eq!(json_of(r).await["error"]["code"], "host_not_allowed");
    server.shutdown().await.unwrap();
}

/// A listener on every interface needs a token, whoever bound it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_caller_bound_listener_on_every_interface_still_needs_a_token() {
    let project = tempfile::tempdir().unwrap();
    let listener = tokio::net::TcpListener::bind("0.0.0.0:0").await.unwrap();
    let mut config = common::config(project.path());
    config.token = None;
    let e = daemon::start_on(config, Arc::new(TestBaker::default()), listener)
        .await
        .unwrap_err();
    assert_eq!(e.kind(), &daemon::ErrorKind::Bind);
    assert!(e.to_string().contains("without a token"), "{e}");
}
