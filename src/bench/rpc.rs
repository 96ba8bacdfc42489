//! The AirSim server's round trips (`bench rpc`).

use anyhow::Result;

use super::args::Args;

/// The AirSim server under load from in-process Rust clients over loopback TCP: each client calls, waits for the
/// answer, calls again; requests/s over all clients and the latency percentiles of single calls.
pub(super) fn bench_rpc(a: &Args) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let settings = airsim::Settings::parse(
            r#"{"SettingsVersion": 1.2, "Vehicles": {"Drone1": {"VehicleType": "SimpleFlight"}}}"#,
            "bench",
        )?;
        let shared = airsim::Shared::open_world(&settings);
        let server = airsim::Server::bind("127.0.0.1:0".parse()?, shared).await?;
        let addr = server.local_addr()?;
        tokio::spawn(server.serve());
        for (method, params) in [
            ("ping", vec![]),
            ("getMultirotorState", vec![rmpv::Value::from("Drone1")]),
        ] {
            for &clients in &a.clients {
                let secs = a.min_seconds;
                let tasks: Vec<_> = (0..clients)
                    .map(|_| {
                        let params = params.clone();
                        tokio::spawn(async move {
                            let mut c = airsim::client::Client::connect(addr).await?;
                            let mut lat = Vec::new();
                            let t0 = std::time::Instant::now();
                            while t0.elapsed().as_secs_f64() < secs {
                                let t = std::time::Instant::now();
                                if !c.call_unparsed(method, params.clone()).await? {
                                    return Err(std::io::Error::other(format!("{method}: an error response")));
                                }
                                lat.push(t.elapsed().as_secs_f64());
                            }
                            Ok::<_, std::io::Error>(lat)
                        })
                    })
                    .collect();
                let t0 = std::time::Instant::now();
                let mut all = Vec::new();
                for t in tasks {
                    all.extend(t.await??);
                }
                let wall = t0.elapsed().as_secs_f64();
                all.sort_by(f64::total_cmp);
                let pct = |q: f64| all[((all.len() - 1) as f64 * q) as usize] * 1e3;
                let row = serde_json::json!({
                    "bench": "rpc", "method": method, "clients": clients, "requests": all.len(),
                    "requests_per_second": all.len() as f64 / wall, "p50_ms": pct(0.5), "p99_ms": pct(0.99),
                });
                if a.json {
                    println!("{row}");
                } else {
                    println!(
                        "{method:>20} {clients:>4} clients: {:>9.0} requests/s, p50 {:.3} ms, p99 {:.3} ms",
                        all.len() as f64 / wall,
                        pct(0.5),
                        pct(0.99)
                    );
                }
            }
        }
        Ok(())
    })
}
