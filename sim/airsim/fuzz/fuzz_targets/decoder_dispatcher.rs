//! Any bytes through the frame scanner and the decoder, and every decoded request through the dispatcher (with a
//! short time budget: motion calls wait for a clock that does not run here). Nothing may panic.
#![no_main]

use std::time::Duration;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut buf = data;
    let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
    let shared = airsim::Shared::open_world(&airsim::Settings::default_single());
    while let Ok(airsim::wire::Frame::Complete(n)) = airsim::wire::frame_len(buf) {
        let (frame, rest) = buf.split_at(n);
        buf = rest;
        if let Ok(airsim::wire::Message::Request { method, params, .. }) = airsim::wire::decode(frame) {
            rt.block_on(async {
                let _ = tokio::time::timeout(
                    Duration::from_millis(5),
                    airsim::dispatch::call(&shared, &method, &params),
                )
                .await;
            });
        }
    }
});
