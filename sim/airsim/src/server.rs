//! The tokio server: one listener, per connection a reader (streaming frames) and one writer (each response whole,
//! in completion order), one task per request, and the sim clock task that steps the world.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio::task::JoinSet;

use crate::dispatch;
use crate::shared::Shared;
use crate::wire::{self, Frame, Message};

pub struct Server {
    pub shared: Arc<Shared>,
    listener: TcpListener,
}

impl Server {
    /// Bind (listening from here on, before any client starts) and start the clock.
    pub async fn bind(addr: SocketAddr, shared: Arc<Shared>) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr).await?;
        tokio::spawn(run_clock(shared.clone()));
        Ok(Self { shared, listener })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serve until the process ends.
    pub async fn serve(self) {
        loop {
            match self.listener.accept().await {
                Ok((stream, peer)) => {
                    let _ = stream.set_nodelay(true);
                    tokio::spawn(connection(stream, peer, self.shared.clone()));
                }
                Err(e) => {
                    tracing::warn!("accept failed: {e}");
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
        }
    }
}

/// The sim clock: every wall tick advances the world by `ClockSpeed` × the tick, unless paused.
async fn run_clock(shared: Arc<Shared>) {
    let wall_tick = Duration::from_millis(5);
    let mut interval = tokio::time::interval(wall_tick);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut owed = 0.0f64;
    loop {
        interval.tick().await;
        let t = {
            let mut w = shared.world();
            let running = !w.paused || w.run_until.is_some();
            if running {
                owed += wall_tick.as_secs_f64() * w.clock_speed;
                // At most a second of sim time per wall tick (a slow machine falls behind, never floods).
                let mut steps = 0;
                while owed >= w.cfg.dt && steps < 1000 {
                    w.step();
                    owed -= w.cfg.dt;
                    steps += 1;
                    if let Some(until) = w.run_until
                        && w.t >= until - 1e-9
                    {
                        w.run_until = None;
                        w.paused = true;
                        owed = 0.0;
                        break;
                    }
                }
            } else {
                owed = 0.0;
            }
            w.t
        };
        shared.clock.send_replace(t);
    }
}

async fn connection(mut stream: TcpStream, peer: SocketAddr, shared: Arc<Shared>) {
    let (mut rd, mut wr) = stream.split();
    let (tx, mut rx) = mpsc::unbounded_channel::<Vec<u8>>();
    let mut tasks = JoinSet::new();
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = vec![0u8; 64 * 1024];
    let result: Result<(), String> = async {
        loop {
            tokio::select! {
                n = rd.read(&mut chunk) => {
                    let n = n.map_err(|e| e.to_string())?;
                    if n == 0 {
                        return Ok(());
                    }
                    buf.extend_from_slice(&chunk[..n]);
                    loop {
                        match wire::frame_len(&buf).map_err(|e| e.to_string())? {
                            Frame::Incomplete => break,
                            Frame::Complete(len) => {
                                let frame: Vec<u8> = buf.drain(..len).collect();
                                match wire::decode(&frame).map_err(|e| e.to_string())? {
                                    Message::Request { msgid, method, params } => {
                                        let (shared, tx) = (shared.clone(), tx.clone());
                                        let reserved = dispatch::reserve(&shared, &method, &params);
                                        tasks.spawn(async move {
                                            let r = dispatch::call_reserved(&shared, &method, &params, reserved).await;
                                            let _ = tx.send(wire::encode_response(msgid, r));
                                        });
                                    }
                                    Message::Notification { method, params } => {
                                        let shared = shared.clone();
                                        tasks.spawn(async move {
                                            let _ = dispatch::call(&shared, &method, &params).await;
                                        });
                                    }
                                }
                            }
                        }
                    }
                    // Reap finished request tasks.
                    while tasks.try_join_next().is_some() {}
                }
                Some(bytes) = rx.recv() => {
                    wr.write_all(&bytes).await.map_err(|e| e.to_string())?;
                }
            }
        }
    }
    .await;
    if let Err(e) = result {
        tracing::warn!("client {peer}: {e}; closing its connection");
    }
    // A client that went away: its calls in flight end here.
    tasks.abort_all();
}
