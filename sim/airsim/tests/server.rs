//! The server over TCP with the crate's own client: pipelining and completion-order responses, preemption,
//! malformed and hostile input (only that client is dropped), disconnects mid-call, and a 100-client load test.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use airsim::client::Client;
use airsim::{Dialect, Server, Settings, Shared, World, WorldConfig};
use rmpv::Value;

async fn start() -> (SocketAddr, Arc<Shared>) {
    let settings = Settings::parse(
        r#"{"SettingsVersion": 1.2, "ClockSpeed": 10,
            "Vehicles": {"Drone1": {"VehicleType": "SimpleFlight"}, "Drone2": {"VehicleType": "SimpleFlight", "X": 5}}}"#,
        "test",
    )
    .unwrap();
    let shared = Shared::open_world(&settings);
    let server = Server::bind("127.0.0.1:0".parse().unwrap(), shared.clone())
        .await
        .unwrap();
    let addr = server.local_addr().unwrap();
    tokio::spawn(server.serve());
    (addr, shared)
}

fn yaw_mode() -> Value {
    Value::Map(vec![
        ("is_rate".into(), true.into()),
        ("yaw_or_rate".into(), Value::F64(0.0)),
    ])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pipelined_calls_answer_in_completion_order_and_preempt() {
    let (addr, _) = start().await;
    let mut c = Client::connect(addr).await.unwrap();
    assert_eq!(
        c.call("enableApiControl", vec![true.into(), "Drone1".into()])
            .await
            .unwrap(),
        Ok(Value::Nil)
    );
    // Two motion calls and a getter sent back to back: the getter answers first, the first motion is preempted.
    let long = c
        .send(
            "moveByVelocity",
            vec![
                1.into(),
                0.into(),
                0.into(),
                30.into(),
                0.into(),
                yaw_mode(),
                "Drone1".into(),
            ],
        )
        .await
        .unwrap();
    let short = c
        .send(
            "moveByVelocity",
            vec![
                0.into(),
                1.into(),
                0.into(),
                Value::F64(0.5),
                0.into(),
                yaw_mode(),
                "Drone1".into(),
            ],
        )
        .await
        .unwrap();
    let get = c
        .send("getMultirotorState", vec!["Drone1".into()])
        .await
        .unwrap();
    let mut order = Vec::new();
    let mut results = std::collections::HashMap::new();
    for _ in 0..3 {
        let (id, r) = c.next_response().await.unwrap().unwrap();
        order.push(id);
        results.insert(id, r);
    }
    assert_eq!(order[2], short, "the short motion ends last: {order:?}");
    assert_eq!(results[&long], Ok(Value::Boolean(false)));
    assert_eq!(results[&short], Ok(Value::Boolean(true)));
    assert!(results[&get].is_ok());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_drops_only_that_client() {
    let (addr, _) = start().await;
    let mut good = Client::connect(addr).await.unwrap();
    // Split frames are reassembled.
    let req = airsim::client::request(7, "ping", vec![]);
    let mut split = Client::connect(addr).await.unwrap();
    split.send_raw(&req[..3]).await.unwrap();
    tokio::time::sleep(Duration::from_millis(20)).await;
    split.send_raw(&req[3..]).await.unwrap();
    assert_eq!(
        split.next_response().await.unwrap().unwrap(),
        (7, Ok(Value::Boolean(true)))
    );
    for garbage in [
        vec![0xc1u8],                       // reserved marker
        vec![0xdb, 0xff, 0xff, 0xff, 0xff], // a 4 GiB string
        vec![0x93, 0x05, 0x01, 0x02],       // not an rpc message
        airsim::client::request(1, "ping", vec![])
            .into_iter()
            .chain([0x91; 80])
            .collect(), // too deep
    ] {
        let mut bad = Client::connect(addr).await.unwrap();
        bad.send_raw(&garbage).await.unwrap();
        // The server closes this connection (after answering any complete request before the garbage).
        let mut closed = false;
        for _ in 0..3 {
            match tokio::time::timeout(Duration::from_secs(2), bad.next_response()).await {
                Ok(Ok(None)) | Ok(Err(_)) => {
                    closed = true;
                    break;
                }
                Ok(Ok(Some(_))) => continue,
                Err(_) => break,
            }
        }
        assert!(closed, "connection not closed after {garbage:?}");
    }
    // Errors that are answers, not disconnects.
    let e = good
        .call("ping", vec![1.into()])
        .await
        .unwrap()
        .unwrap_err();
    assert_eq!(
        e.as_str(),
        Some(
            "rpclib: Function 'ping' was called with an invalid number of arguments. Expected: 0, got: 1"
        )
    );
    let e = good.call("fly", vec![]).await.unwrap().unwrap_err();
    assert!(
        e.as_str()
            .unwrap()
            .contains("could not find function 'fly' with argument count 0")
    );
    // A client that disconnects mid-call is cleaned up; the others keep being served.
    let mut gone = Client::connect(addr).await.unwrap();
    gone.send(
        "moveByVelocity",
        vec![
            1.into(),
            0.into(),
            0.into(),
            60.into(),
            0.into(),
            yaw_mode(),
            "Drone2".into(),
        ],
    )
    .await
    .unwrap();
    drop(gone);
    assert_eq!(
        good.call("ping", vec![]).await.unwrap(),
        Ok(Value::Boolean(true))
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hundred_clients_lose_no_response() {
    let (addr, _) = start().await;
    let deadline = Instant::now() + Duration::from_millis(1500);
    let tasks: Vec<_> = (0..100)
        .map(|k| {
            tokio::spawn(async move {
                let mut c = Client::connect(addr).await.unwrap();
                let name = if k % 2 == 0 { "Drone1" } else { "Drone2" };
                let mut n = 0u64;
                while Instant::now() < deadline {
                    let r = c
                        .call("getMultirotorState", vec![name.into()])
                        .await
                        .unwrap();
                    let state = r.expect("no error response");
                    assert!(matches!(state, Value::Map(ref m) if m.len() == 6));
                    n += 1;
                }
                n
            })
        })
        .collect();
    let mut total = 0;
    for t in tasks {
        let n = t.await.unwrap();
        assert!(n > 0, "a client got no answer at all");
        total += n;
    }
    assert!(total > 1000, "{total} responses");
}

/// The fuzz target's loop on random and mutated inputs (CI runs this; `cargo +nightly fuzz run
/// decoder_dispatcher` in sim/airsim/fuzz explores further).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_bytes_and_mutated_requests_never_panic() {
    let (_, shared) = start().await;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let methods = [
        "ping",
        "getMultirotorState",
        "simGetObjectPose",
        "simSetVehiclePose",
        "moveToPosition",
        "simGetImages",
        "simAddVehicle",
        "armDisarm",
        "simContinueForTime",
        "getImuData",
        "listVehicles",
        "reset",
    ];
    let values = [
        Value::Nil,
        Value::from(-1),
        Value::from(u64::MAX),
        Value::F64(f64::NAN),
        Value::F64(3e38),
        Value::from("Drone1"),
        Value::from(""),
        Value::Binary(vec![0xff; 3]),
        Value::Boolean(true),
        Value::Array(vec![Value::Map(vec![])]),
        Value::Map(vec![(
            "position".into(),
            Value::Map(vec![("x_val".into(), "x".into())]),
        )]),
    ];
    for _ in 0..3000 {
        let m = methods[(rnd() % methods.len() as u64) as usize];
        let n = (rnd() % 11) as usize;
        let params: Vec<Value> = (0..n)
            .map(|_| values[(rnd() % values.len() as u64) as usize].clone())
            .collect();
        let _ = tokio::time::timeout(
            Duration::from_millis(20),
            airsim::dispatch::call(&shared, m, &params),
        )
        .await;
        // Raw bytes: scanner and decoder.
        let bytes: Vec<u8> = (0..(rnd() % 40)).map(|_| rnd() as u8).collect();
        if let Ok(airsim::wire::Frame::Complete(len)) = airsim::wire::frame_len(&bytes) {
            let _ = airsim::wire::decode(&bytes[..len]);
        }
    }
    // The server still answers.
    let w = shared.world();
    assert!(!w.vehicles.is_empty());
}

/// Vehicles marked autonomous fly the fission-fusion swarm logic server-side; scripts observe them and cannot
/// command them; the settings' disturbances become the swarm's threats.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn autonomous_vehicles_fly_the_swarm_logic() {
    let mut vehicles = String::new();
    for k in 0..8 {
        vehicles.push_str(&format!(
            r#""S{k}": {{"VehicleType": "SimpleFlight", "X": {}, "Y": {}, "Z": -10, "Autonomous": true}},"#,
            (k % 4) as f64 * 0.8,
            (k / 4) as f64 * 0.8
        ));
    }
    let settings = Settings::parse(
        &format!(
            r#"{{"SettingsVersion": 1.2, "Vehicles": {{{vehicles} "Pilot": {{"VehicleType": "SimpleFlight", "X": -20}}}},
               "Disturbances": {{"T0": {{"X": 30, "Y": 0, "Z": -10, "Speed": 0.7, "Standoff": 0}}}}}}"#
        ),
        "test",
    )
    .unwrap();
    let mut world = World::new(
        &settings,
        WorldConfig::default(),
        Arc::new(site::GroundPlane::default()),
    );
    assert!(world.autonomy.is_some());
    let start: Vec<glam::DVec3> = world.vehicles.iter().map(|v| v.position()).collect();
    let t0 = world.disturbances[0].position;
    let steps = (20.0 / world.cfg.dt) as usize;
    for _ in 0..steps {
        world.step();
    }
    let moved = world
        .vehicles
        .iter()
        .zip(&start)
        .filter(|(v, s)| v.position().distance(**s) > 1.0)
        .count();
    assert_eq!(
        moved, 8,
        "the eight autonomous vehicles fly, the pilot's vehicle waits"
    );
    assert!(
        world.disturbances[0].position.distance(t0) > 1.0,
        "the threat homes in"
    );
    let shared = Shared::new(world, "{}".into(), Dialect::AirSim, None);
    let e = airsim::dispatch::call(&shared, "enableApiControl", &[true.into(), "S3".into()])
        .await
        .unwrap_err();
    assert!(e.contains("autonomous"), "{e}");
    let e = airsim::dispatch::call(&shared, "hover", &["S3".into()])
        .await
        .unwrap_err();
    assert!(e.contains("autonomous"), "{e}");
    assert!(
        airsim::dispatch::call(&shared, "getMultirotorState", &["S3".into()])
            .await
            .is_ok()
    );
    assert!(
        airsim::dispatch::call(&shared, "enableApiControl", &[true.into(), "Pilot".into()])
            .await
            .is_ok()
    );
}
