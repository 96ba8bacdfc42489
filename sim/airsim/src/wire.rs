//! msgpack-rpc framing (`shared/design/airsim-rpc.md` §1): requests `[0, msgid, method, params]`, notifications
//! `[2, method, params]`, responses `[1, msgid, error, result]`, concatenated on the stream with no length prefix.
//!
//! [`frame_len`] walks the msgpack structure of the buffered bytes without allocating, so that a frame split over
//! reads waits for the rest, several frames in one read are taken one by one, and a frame that declares more than
//! the size limit (a "huge payload") is refused before anything is allocated for it.

use rmpv::Value;

/// Largest frame a client may send (a long `moveOnPath` is a few kB; images only go the other way).
pub const MAX_FRAME: usize = 16 << 20;
/// Deepest nesting accepted in a frame.
const MAX_DEPTH: usize = 64;

#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// The buffer holds no complete frame yet.
    Incomplete,
    /// The first frame is this many bytes long.
    Complete(usize),
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WireError {
    #[error("frame larger than {MAX_FRAME} bytes")]
    TooLarge,
    #[error("nesting deeper than {MAX_DEPTH}")]
    TooDeep,
    #[error("reserved msgpack marker 0xc1")]
    Reserved,
    #[error("not a msgpack-rpc message: {0}")]
    Protocol(String),
}

/// Length of the first msgpack object in `buf`.
pub fn frame_len(buf: &[u8]) -> Result<Frame, WireError> {
    let mut pos = 0usize;
    // Objects still to read, per nesting level.
    let mut pending: Vec<u64> = vec![1];
    while let Some(top) = pending.last_mut() {
        if *top == 0 {
            pending.pop();
            continue;
        }
        *top -= 1;
        let Some(&m) = buf.get(pos) else {
            return Ok(Frame::Incomplete);
        };
        pos += 1;
        let be = |n: usize, pos: usize| -> Option<u64> {
            buf.get(pos..pos + n)
                .map(|b| b.iter().fold(0u64, |a, &x| (a << 8) | x as u64))
        };
        // (extra header bytes, payload length, child objects)
        let (skip, children): (u64, u64) = match m {
            0x00..=0x7f | 0xe0..=0xff | 0xc0 | 0xc2 | 0xc3 => (0, 0),
            0x80..=0x8f => (0, 2 * (m & 0x0f) as u64),
            0x90..=0x9f => (0, (m & 0x0f) as u64),
            0xa0..=0xbf => ((m & 0x1f) as u64, 0),
            0xc1 => return Err(WireError::Reserved),
            0xc4 | 0xd9 => match be(1, pos) {
                Some(n) => (1 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xc5 | 0xda => match be(2, pos) {
                Some(n) => (2 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xc6 | 0xdb => match be(4, pos) {
                Some(n) => (4 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xc7 => match be(1, pos) {
                Some(n) => (2 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xc8 => match be(2, pos) {
                Some(n) => (3 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xc9 => match be(4, pos) {
                Some(n) => (5 + n, 0),
                None => return Ok(Frame::Incomplete),
            },
            0xca => (4, 0),
            0xcb => (8, 0),
            0xcc | 0xd0 => (1, 0),
            0xcd | 0xd1 => (2, 0),
            0xce | 0xd2 => (4, 0),
            0xcf | 0xd3 => (8, 0),
            0xd4 => (2, 0),
            0xd5 => (3, 0),
            0xd6 => (5, 0),
            0xd7 => (9, 0),
            0xd8 => (17, 0),
            0xdc => match be(2, pos) {
                Some(n) => (2, n),
                None => return Ok(Frame::Incomplete),
            },
            0xdd => match be(4, pos) {
                Some(n) => (4, n),
                None => return Ok(Frame::Incomplete),
            },
            0xde => match be(2, pos) {
                Some(n) => (2, 2 * n),
                None => return Ok(Frame::Incomplete),
            },
            0xdf => match be(4, pos) {
                Some(n) => (4, 2 * n),
                None => return Ok(Frame::Incomplete),
            },
        };
        let next = pos as u64 + skip;
        if next > MAX_FRAME as u64 || children > MAX_FRAME as u64 {
            return Err(WireError::TooLarge);
        }
        pos = next as usize;
        if children > 0 {
            if pending.len() >= MAX_DEPTH {
                return Err(WireError::TooDeep);
            }
            pending.push(children);
        }
        if pos > buf.len() {
            return Ok(Frame::Incomplete);
        }
    }
    Ok(Frame::Complete(pos))
}

/// What a client sent.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Request {
        msgid: u32,
        method: String,
        params: Vec<Value>,
    },
    Notification {
        method: String,
        params: Vec<Value>,
    },
}

/// A string from str or bin (the two clients differ, §2).
pub fn string_of(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(String::from_utf8_lossy(s.as_bytes()).into_owned()),
        Value::Binary(b) => Some(String::from_utf8_lossy(b).into_owned()),
        _ => None,
    }
}

/// Decode one complete frame.
pub fn decode(frame: &[u8]) -> Result<Message, WireError> {
    let mut r = frame;
    let v = rmpv::decode::read_value(&mut r).map_err(|e| WireError::Protocol(e.to_string()))?;
    let Value::Array(a) = v else {
        return Err(WireError::Protocol("a message must be an array".into()));
    };
    let params = |p: &Value| match p {
        Value::Array(p) => Ok(p.clone()),
        _ => Err(WireError::Protocol("params must be an array".into())),
    };
    match a.as_slice() {
        [kind, id, method, p] if kind.as_u64() == Some(0) => {
            let msgid = id
                .as_u64()
                .and_then(|i| u32::try_from(i).ok())
                .ok_or_else(|| WireError::Protocol("msgid must be a uint32".into()))?;
            let method = string_of(method)
                .ok_or_else(|| WireError::Protocol("method must be a string".into()))?;
            Ok(Message::Request {
                msgid,
                method,
                params: params(p)?,
            })
        }
        [kind, method, p] if kind.as_u64() == Some(2) => Ok(Message::Notification {
            method: string_of(method)
                .ok_or_else(|| WireError::Protocol("method must be a string".into()))?,
            params: params(p)?,
        }),
        _ => Err(WireError::Protocol(
            "expected [0, msgid, method, params] or [2, method, params]".into(),
        )),
    }
}

/// One msgpack value as bytes.
pub fn encode(v: &Value) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    rmpv::encode::write_value(&mut out, v).expect("writing to a Vec cannot fail");
    out
}

/// `[1, msgid, error, result]`, encoded whole.
pub fn encode_response(msgid: u32, result: Result<Value, String>) -> Vec<u8> {
    let (err, res) = match result {
        Ok(v) => (Value::Nil, v),
        Err(e) => (Value::from(e), Value::Nil),
    };
    encode(&Value::Array(vec![
        Value::from(1u8),
        Value::from(msgid),
        err,
        res,
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::encode as enc;

    #[test]
    fn ping_on_the_wire() {
        // airsim 1.8.1: ping() with msgid 0.
        let req = [0x94, 0x00, 0x00, 0xa4, b'p', b'i', b'n', b'g', 0x90];
        assert_eq!(frame_len(&req), Ok(Frame::Complete(req.len())));
        assert_eq!(
            decode(&req).unwrap(),
            Message::Request {
                msgid: 0,
                method: "ping".into(),
                params: vec![]
            }
        );
        assert_eq!(
            encode_response(0, Ok(Value::Boolean(true))),
            [0x94, 0x01, 0x00, 0xc0, 0xc3]
        );
    }

    #[test]
    fn split_and_pipelined_frames() {
        let a = enc(&Value::Array(vec![
            0.into(),
            7.into(),
            "moveOnPath".into(),
            Value::Array(vec![Value::Array(
                (0..100).map(|i| Value::F64(i as f64)).collect(),
            )]),
        ]));
        for cut in 0..a.len() {
            assert_eq!(frame_len(&a[..cut]), Ok(Frame::Incomplete), "cut {cut}");
        }
        let mut two = a.clone();
        two.extend(&a);
        assert_eq!(frame_len(&two), Ok(Frame::Complete(a.len())));
        // raw16 strings (airsim 1.8.1) and bin strings (cosysairsim) both read as strings.
        let mut raw16 = vec![0x94, 0x00, 0x01, 0xda, 0x00, 0x04];
        raw16.extend(b"ping");
        raw16.push(0x90);
        assert!(matches!(decode(&raw16), Ok(Message::Request { method, .. }) if method == "ping"));
    }

    #[test]
    fn hostile_frames_are_refused_without_allocating() {
        // A str32 declaring 4 GiB, an array declaring 4 G elements, deep nesting, the reserved marker.
        assert_eq!(
            frame_len(&[0xdb, 0xff, 0xff, 0xff, 0xff]),
            Err(WireError::TooLarge)
        );
        assert_eq!(
            frame_len(&[0xdd, 0xff, 0xff, 0xff, 0xff]),
            Err(WireError::TooLarge)
        );
        assert_eq!(frame_len(&[0x91; 100]), Err(WireError::TooDeep));
        assert_eq!(frame_len(&[0xc1]), Err(WireError::Reserved));
        assert!(decode(&enc(&Value::from(3))).is_err());
        assert!(
            decode(&enc(&Value::Array(vec![
                0.into(),
                (-1).into(),
                "x".into(),
                Value::Array(vec![])
            ])))
            .is_err()
        );
        assert!(matches!(
            decode(&enc(&Value::Array(vec![
                2.into(),
                "ping".into(),
                Value::Array(vec![])
            ]))),
            Ok(Message::Notification { .. })
        ));
    }
}
