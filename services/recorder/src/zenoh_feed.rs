//! The recorder's input from Zenoh: a run on another host, as its bridge exports it
//! (`recorder attach --zenoh`, `recorder live --zenoh`). Built with the `zenoh` feature.

use crate::feed::Feed;
use anyhow::Result;
use ipc_types::{Payload, Topic};
use std::time::{Duration, Instant};
use zenoh::Wait as _;

/// A topic of a run on another host, as its bridge exports it.
struct ZenohFeed<T> {
    topic: Topic,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    /// When the last sample came.
    last: Option<Instant>,
    /// Samples refused (another type or size than this build's).
    refused: u64,
    _t: std::marker::PhantomData<T>,
}

/// How long a Zenoh topic counts as published after its last sample.
const ZENOH_SILENCE: Duration = Duration::from_secs(1);

impl<T: Payload> Feed<T> for ZenohFeed<T> {
    fn next(&mut self, f: &mut dyn FnMut(&T) -> Result<()>) -> Result<bool> {
        while let Ok(Some(sample)) = self.sub.try_recv() {
            let payload = sample.payload().to_bytes();
            let attachment = sample.attachment().map(|a| a.to_bytes());
            match bridge::accept::<T>(self.topic, &payload, attachment.as_deref()) {
                Ok((m, _)) => {
                    self.last = Some(Instant::now());
                    f(&m)?;
                    return Ok(true);
                }
                Err(r) => {
                    if self.refused == 0 {
                        tracing::warn!("recorder: refused from zenoh: {r}");
                    }
                    self.refused += 1;
                }
            }
        }
        Ok(false)
    }

    fn publishers(&self) -> usize {
        usize::from(self.last.is_some_and(|t| t.elapsed() < ZENOH_SILENCE))
    }
}

/// The feed of `topic` of run `run` from the session.
pub(crate) fn subscribe<T: Payload + 'static>(
    session: &zenoh::Session,
    run: &str,
    topic: Topic,
) -> Result<Box<dyn Feed<T>>> {
    let key = bridge::key(run, topic);
    let sub = session
        .declare_subscriber(key.clone())
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
    Ok(Box::new(ZenohFeed::<T> {
        topic,
        sub,
        last: None,
        refused: 0,
        _t: std::marker::PhantomData,
    }))
}

/// A session connected to `endpoints`.
pub(crate) fn open(endpoints: &[String]) -> Result<zenoh::Session> {
    link(endpoints).open()
}

fn link(endpoints: &[String]) -> bridge::Link {
    bridge::Link {
        listen: Vec::new(),
        connect: endpoints.to_vec(),
    }
}

/// The run whose truth arrives first on Zenoh at `endpoints` (within 10 s).
pub(crate) fn find_run(endpoints: &[String]) -> Result<String> {
    let link = link(endpoints);
    let session = link.open()?;
    let sub = session
        .declare_subscriber("flightstack/*/plant/truth")
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing on zenoh: {e}"))?;
    let sample = sub
        .recv_timeout(Duration::from_secs(10))
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?
        .ok_or_else(|| anyhow::anyhow!("no run's plant/truth on zenoh within 10 s ({link:?})"))?;
    let key = sample.key_expr().as_str().to_string();
    let _ = session.close().wait();
    key.strip_prefix("flightstack/")
        .and_then(|k| k.strip_suffix("/plant/truth"))
        .map(str::to_string)
        .ok_or_else(|| anyhow::anyhow!("zenoh key {key} is not a flightstack one"))
}
