//! A minimal msgpack-rpc client (pipelined, responses matched by msgid): the load generator of `bench rpc` and the
//! robustness tests. Not a replacement for the Python clients users run.

use std::collections::HashMap;
use std::net::SocketAddr;

use rmpv::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::wire::{self, Frame};

pub struct Client {
    stream: TcpStream,
    buf: Vec<u8>,
    next: u32,
    /// Responses that arrived for other msgids.
    early: HashMap<u32, Result<Value, Value>>,
}

pub fn request(msgid: u32, method: &str, params: Vec<Value>) -> Vec<u8> {
    let msg = Value::Array(vec![
        0.into(),
        msgid.into(),
        method.into(),
        Value::Array(params),
    ]);
    let mut out = Vec::new();
    rmpv::encode::write_value(&mut out, &msg).expect("writing to a Vec cannot fail");
    out
}

impl Client {
    pub async fn connect(addr: SocketAddr) -> std::io::Result<Self> {
        let stream = TcpStream::connect(addr).await?;
        stream.set_nodelay(true)?;
        Ok(Self {
            stream,
            buf: Vec::new(),
            next: 0,
            early: HashMap::new(),
        })
    }

    /// Send a request; returns its msgid.
    pub async fn send(&mut self, method: &str, params: Vec<Value>) -> std::io::Result<u32> {
        let id = self.next;
        self.next = self.next.wrapping_add(1);
        self.stream.write_all(&request(id, method, params)).await?;
        Ok(id)
    }

    /// Raw bytes (for malformed-input tests).
    pub async fn send_raw(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.stream.write_all(bytes).await
    }

    /// The next response off the wire: (msgid, result or error value). None when the server closed.
    pub async fn next_response(&mut self) -> std::io::Result<Option<(u32, Result<Value, Value>)>> {
        loop {
            if let Ok(Frame::Complete(n)) = wire::frame_len(&self.buf) {
                let frame: Vec<u8> = self.buf.drain(..n).collect();
                let v = rmpv::decode::read_value(&mut frame.as_slice())
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let Value::Array(a) = v else {
                    return Err(std::io::Error::other("response is not an array"));
                };
                let id = a.get(1).and_then(Value::as_u64).unwrap_or(u64::MAX) as u32;
                let err = a.get(2).cloned().unwrap_or(Value::Nil);
                let res = a.get(3).cloned().unwrap_or(Value::Nil);
                return Ok(Some((id, if err.is_nil() { Ok(res) } else { Err(err) })));
            }
            let mut chunk = [0u8; 64 * 1024];
            let n = self.stream.read(&mut chunk).await?;
            if n == 0 {
                return Ok(None);
            }
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }

    /// Call and wait for the response, reading only its envelope (msgid and whether it is an error): the load
    /// generator's path, so that the measurement is the server's work and not the client's decoding.
    pub async fn call_unparsed(
        &mut self,
        method: &str,
        params: Vec<Value>,
    ) -> std::io::Result<bool> {
        let id = self.send(method, params).await?;
        loop {
            if let Ok(Frame::Complete(n)) = wire::frame_len(&self.buf) {
                let frame: Vec<u8> = self.buf.drain(..n).collect();
                let mut r = frame.as_slice();
                let bad = |_| std::io::Error::other("malformed response envelope");
                rmp::decode::read_array_len(&mut r).map_err(bad)?;
                let _kind: u8 =
                    rmp::decode::read_int(&mut r).map_err(|_| std::io::Error::other("kind"))?;
                let rid: u32 =
                    rmp::decode::read_int(&mut r).map_err(|_| std::io::Error::other("msgid"))?;
                let ok = r.first() == Some(&0xc0);
                if rid == id {
                    return Ok(ok);
                }
                continue;
            }
            let mut chunk = [0u8; 64 * 1024];
            let n = self.stream.read(&mut chunk).await?;
            if n == 0 {
                return Err(std::io::Error::other("the server closed the connection"));
            }
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }

    /// Call and wait for this call's response (others that arrive first are kept).
    pub async fn call(
        &mut self,
        method: &str,
        params: Vec<Value>,
    ) -> std::io::Result<Result<Value, Value>> {
        let id = self.send(method, params).await?;
        if let Some(r) = self.early.remove(&id) {
            return Ok(r);
        }
        loop {
            match self.next_response().await? {
                Some((rid, r)) if rid == id => return Ok(r),
                Some((rid, r)) => {
                    self.early.insert(rid, r);
                }
                None => return Err(std::io::Error::other("the server closed the connection")),
            }
        }
    }
}
