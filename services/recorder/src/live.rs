//! The live view: every channel of the recording served over the Foxglove WebSocket protocol
//! (v1), so a live stream and a recording of the same run look the same in Foxglove.
//!
//! The protocol's messages are the `foxglove` crate's; the server loop is ours, because a
//! viewer must never slow the flight or the recording and each client's losses must be
//! counted: the crate's server drops a slow client's oldest messages without counting them.
//! Here every client has a bounded queue ([`QUEUE_MESSAGES`]); the recorder's thread only
//! appends to the queues of the clients subscribed to a channel (never waits), and when a
//! queue is full its oldest message is dropped for that client alone and counted. A tokio
//! runtime of one worker thread, in the recorder's process, accepts clients and writes each
//! one's queue to its socket.

use anyhow::{Context, Result};
use foxglove::websocket::ws_protocol::client::ClientMessage;
use foxglove::websocket::ws_protocol::schema::Schema;
use foxglove::websocket::ws_protocol::server::{Advertise, Channel, MessageData, ServerInfo, Time};
use foxglove::websocket::ws_protocol::{BinaryMessage, JsonMessage};
use futures_util::{SinkExt, StreamExt};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::Notify;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::protocol::Message;

/// The live view's default address: local clients only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages a client's queue holds: about half a second of every topic of a paper-a-sensors
/// run in real time (about 7,000 messages/s), 2 MB at most at its largest messages.
pub const QUEUE_MESSAGES: usize = 4096;

/// The subprotocols a client may ask for: the published protocol's name (the
/// `@foxglove/ws-protocol` client, older Foxglove releases) and the SDK's (the app today).
const SUBPROTOCOLS: [&str; 3] = [
    "foxglove.websocket.v1",
    "foxglove.sdk.v1",
    "foxglove.sdk.v1.1",
];

/// How long a finishing server gives its clients to take what is queued for them.
const CLOSE_GRACE: Duration = Duration::from_secs(1);

/// One channel as advertised.
struct ChannelDesc {
    topic: String,
    advertise: Channel<'static>,
}

/// One connected client.
struct Client {
    id: u32,
    addr: SocketAddr,
    since: Instant,
    /// Per channel: the client's subscription id plus one (0: not subscribed).
    subs: Vec<AtomicU32>,
    queue: Mutex<VecDeque<Vec<u8>>>,
    /// Wakes the client's writer when its queue goes from empty to not.
    wake: Notify,
    /// Messages put in the queue.
    queued: AtomicU64,
    /// Messages written to the socket.
    sent: AtomicU64,
    /// Messages dropped from a full queue (the oldest first).
    dropped: AtomicU64,
    /// The channels it advertised (client publish): id, topic, encoding, schema name.
    advertised: Mutex<Vec<(u32, String, String, String)>>,
}

/// A message a client published on a channel it advertised (a goal from Foxglove's 3D panel).
#[derive(Debug, Clone, PartialEq)]
pub struct Published {
    /// The client.
    pub client: u32,
    /// The channel's topic.
    pub topic: String,
    /// Its encoding (`json`, `cdr`).
    pub encoding: String,
    /// Its schema name (`geometry_msgs/msg/PoseStamped`).
    pub schema: String,
    /// The message.
    pub data: Vec<u8>,
}

impl Client {
    fn queue(&self) -> MutexGuard<'_, VecDeque<Vec<u8>>> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Appends one message; drops the oldest when the queue is full. Never waits on the
    /// client.
    fn push(&self, frame: Vec<u8>) {
        let was_empty = {
            let mut q = self.queue();
            let was_empty = q.is_empty();
            if q.len() >= QUEUE_MESSAGES {
                q.pop_front();
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(frame);
            was_empty
        };
        self.queued.fetch_add(1, Ordering::Relaxed);
        if was_empty {
            self.wake.notify_one();
        }
    }

    fn report(&self, channels: &[ChannelDesc]) -> ClientReport {
        let (queued, sent, dropped) = (
            self.queued.load(Ordering::Relaxed),
            self.sent.load(Ordering::Relaxed),
            self.dropped.load(Ordering::Relaxed),
        );
        ClientReport {
            id: self.id,
            address: self.addr.to_string(),
            connected_s: self.since.elapsed().as_secs_f64(),
            topics: channels
                .iter()
                .zip(&self.subs)
                .filter(|(_, s)| s.load(Ordering::Relaxed) != 0)
                .map(|(c, _)| c.topic.clone())
                .collect(),
            queued,
            sent,
            dropped,
            // In the queue, or taken from it by a writer the socket holds up.
            unsent: queued.saturating_sub(sent + dropped),
        }
    }
}

/// What one client was served.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct ClientReport {
    /// The server's number for the client, from 1 in connection order.
    pub id: u32,
    /// Its address.
    pub address: String,
    /// Seconds from its connection to the report (or to its disconnection).
    pub connected_s: f64,
    /// The topics it was subscribed to at the end.
    pub topics: Vec<String>,
    /// Messages put in its queue.
    pub queued: u64,
    /// Messages handed to its socket.
    pub sent: u64,
    /// Messages dropped from its full queue: it did not keep up.
    pub dropped: u64,
    /// Messages neither sent nor dropped: still queued when the client or the server closed
    /// (a client that stopped reading). `queued = sent + dropped + unsent`.
    pub unsent: u64,
}

/// A goal refused, with its reason.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Refused {
    /// Simulated time (s).
    pub t_s: f64,
    /// The client.
    pub client: u32,
    /// Why.
    pub reason: String,
}

/// What the live view's goals came to.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoalsReport {
    /// Goals passed to the commander.
    pub passed: u64,
    /// Goals refused before it.
    pub refused: Vec<Refused>,
}

/// What the live view served, over its life.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq, Default)]
pub struct LiveReport {
    /// The address it listened on.
    pub address: String,
    /// Every client, in connection order.
    pub clients: Vec<ClientReport>,
    /// Messages dropped over every client.
    pub dropped: u64,
    /// The goals clients published (client publish only).
    #[serde(default)]
    pub goals: Option<GoalsReport>,
}

struct Shared {
    channels: Vec<ChannelDesc>,
    clients: Mutex<Vec<Arc<Client>>>,
    /// Clients connected now (read without the lock on every message).
    connected: AtomicUsize,
    /// Every client served, the closed ones included.
    served: Mutex<Vec<Arc<Client>>>,
    next_id: AtomicU32,
    closing: AtomicBool,
    /// Wakes the accept loop to stop.
    stop: Notify,
    info: String,
    /// Clients may publish; what they published, not yet taken.
    publish: bool,
    published: Mutex<Vec<Published>>,
}

impl Shared {
    fn clients(&self) -> MutexGuard<'_, Vec<Arc<Client>>> {
        self.clients.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The live view being set up (channels are added before it serves).
pub struct LiveBuilder {
    listener: std::net::TcpListener,
    channels: Vec<ChannelDesc>,
    /// Clients may publish.
    publish: bool,
}

impl LiveBuilder {
    /// Binds `addr` now, so a taken or bad address fails before the run starts.
    pub fn bind(addr: &str) -> Result<Self> {
        let listener = std::net::TcpListener::bind(addr)
            .with_context(|| format!("the live view cannot listen on {addr}"))?;
        listener.set_nonblocking(true)?;
        Ok(Self {
            listener,
            channels: Vec::new(),
            publish: false,
        })
    }

    /// Lets clients publish (Foxglove's client-publish capability, JSON or CDR): what they
    /// publish is taken with [`Live::take_published`].
    pub fn with_client_publish(mut self) -> Self {
        self.publish = true;
        self
    }

    /// Adds a channel: its topic, message encoding (`cdr`, `json`), schema name, schema
    /// encoding (`ros2msg`, `jsonschema`) and schema; returns its index (from 0, in order).
    pub fn add_channel(
        &mut self,
        topic: &str,
        encoding: &str,
        schema: (&str, &str, &[u8]),
        metadata: BTreeMap<String, String>,
    ) -> Result<usize> {
        let id = self.channels.len();
        let (name, schema_encoding, data) = schema;
        let advertise = Channel::builder(id as u64, topic.to_string(), encoding.to_string())
            .with_schema(Schema::new(
                name.to_string(),
                schema_encoding.to_string(),
                data.to_vec(),
            ))
            .with_metadata(metadata)
            .build()
            .map_err(|e| anyhow::anyhow!("the live view's channel {topic}: {e}"))?
            .into_owned();
        self.channels.push(ChannelDesc {
            topic: topic.into(),
            advertise,
        });
        Ok(id)
    }

    /// Starts serving; `run_id` names the session.
    pub fn serve(self, run_id: &str) -> Result<Live> {
        let addr = self.listener.local_addr()?;
        use foxglove::websocket::ws_protocol::server::server_info::Capability;
        let capabilities = match self.publish {
            true => vec![Capability::Time, Capability::ClientPublish],
            false => vec![Capability::Time],
        };
        let mut info = ServerInfo::new(format!("flightstack {}", env!("CARGO_PKG_VERSION")))
            .with_capabilities(capabilities)
            .with_session_id(run_id.to_string());
        if self.publish {
            info = info.with_supported_encodings(["json", "cdr"]);
        }
        info.metadata.insert("run_id".into(), run_id.into());
        let shared = Arc::new(Shared {
            channels: self.channels,
            clients: Mutex::new(Vec::new()),
            connected: AtomicUsize::new(0),
            served: Mutex::new(Vec::new()),
            next_id: AtomicU32::new(1),
            closing: AtomicBool::new(false),
            stop: Notify::new(),
            info: info.to_string(),
            publish: self.publish,
            published: Mutex::new(Vec::new()),
        });
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-view")
            .enable_io()
            .enable_time()
            .build()
            .context("starting the live view's runtime")?;
        let listener = {
            let _guard = rt.enter();
            tokio::net::TcpListener::from_std(self.listener)?
        };
        let tasks = Arc::new(AtomicUsize::new(0));
        rt.spawn(accept(listener, shared.clone(), tasks.clone()));
        tracing::info!("live view: ws://{addr} (Foxglove: open connection, Foxglove WebSocket)");
        Ok(Live {
            shared,
            rt: Some(rt),
            addr,
            tasks,
            time_ns: None,
        })
    }
}

/// The live view, serving.
pub struct Live {
    shared: Arc<Shared>,
    rt: Option<tokio::runtime::Runtime>,
    addr: SocketAddr,
    /// Client tasks still running.
    tasks: Arc<AtomicUsize>,
    /// The last simulated time broadcast.
    time_ns: Option<u64>,
}

impl Live {
    /// What clients published since the last call (client publish only).
    pub fn take_published(&self) -> Vec<Published> {
        std::mem::take(
            &mut *self
                .shared
                .published
                .lock()
                .unwrap_or_else(|p| p.into_inner()),
        )
    }

    /// Clients connected now that advertise a channel on `topic` (a ground station there).
    pub fn publishers_of(&self, topic: &str) -> usize {
        self.shared
            .clients()
            .iter()
            .filter(|c| {
                c.advertised
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .iter()
                    .any(|a| a.1 == topic)
            })
            .count()
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.shared.connected.load(Ordering::Relaxed)
    }

    /// Clients subscribed to at least one channel.
    pub fn subscribed(&self) -> usize {
        if self.clients() == 0 {
            return 0;
        }
        self.shared
            .clients()
            .iter()
            .filter(|c| c.subs.iter().any(|s| s.load(Ordering::Relaxed) != 0))
            .count()
    }

    /// Offers one message of channel `ch`, stamped `time_ns`, to every client subscribed to
    /// it: `head` then `body` (the CDR encapsulation header and the payload, or the JSON).
    pub fn log(&self, ch: usize, time_ns: u64, head: &[u8], body: &[u8]) {
        if self.clients() == 0 {
            return;
        }
        for c in self.shared.clients().iter() {
            let sub = c.subs[ch].load(Ordering::Relaxed);
            if sub == 0 {
                continue;
            }
            c.push(message_data(sub - 1, time_ns, head, body));
        }
    }

    /// Tells the clients the simulated time (the protocol's `time` message), when it moved.
    pub fn time(&mut self, time_ns: u64) {
        if self.time_ns == Some(time_ns) || self.clients() == 0 {
            return;
        }
        self.time_ns = Some(time_ns);
        let frame = Time::new(time_ns).to_bytes();
        for c in self.shared.clients().iter() {
            c.push(frame.clone());
        }
    }

    /// What every client was served so far.
    pub fn report(&self) -> LiveReport {
        let served = self.shared.served.lock().unwrap_or_else(|p| p.into_inner());
        let clients: Vec<ClientReport> = served
            .iter()
            .map(|c| c.report(&self.shared.channels))
            .collect();
        LiveReport {
            address: self.addr.to_string(),
            dropped: clients.iter().map(|c| c.dropped).sum(),
            clients,
            goals: None,
        }
    }

    /// Stops accepting, gives each client [`CLOSE_GRACE`] to take what is queued for it,
    /// closes every connection and reports.
    pub fn finish(mut self) -> LiveReport {
        self.shared.closing.store(true, Ordering::SeqCst);
        self.shared.stop.notify_one();
        for c in self.shared.clients().iter() {
            c.wake.notify_one();
        }
        let deadline = Instant::now() + CLOSE_GRACE;
        while self.tasks.load(Ordering::SeqCst) > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        let report = self.report();
        if let Some(rt) = self.rt.take() {
            rt.shutdown_timeout(Duration::from_millis(100));
        }
        report
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(rt) = self.rt.take() {
            rt.shutdown_background();
        }
    }
}

/// The protocol's binary `messageData` (opcode, subscription id, log time, payload), the
/// payload in two parts so it is copied once.
fn message_data(sub: u32, time_ns: u64, head: &[u8], body: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(13 + head.len() + body.len());
    frame.push(MessageData::OPCODE);
    frame.extend_from_slice(&sub.to_le_bytes());
    frame.extend_from_slice(&time_ns.to_le_bytes());
    frame.extend_from_slice(head);
    frame.extend_from_slice(body);
    frame
}

async fn accept(listener: tokio::net::TcpListener, shared: Arc<Shared>, tasks: Arc<AtomicUsize>) {
    loop {
        let (stream, addr) = tokio::select! {
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => {
                    tracing::warn!("live view: accept: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = shared.stop.notified() => return,
        };
        if shared.closing.load(Ordering::SeqCst) {
            return;
        }
        let _ = stream.set_nodelay(true);
        tasks.fetch_add(1, Ordering::SeqCst);
        let (shared, tasks) = (shared.clone(), tasks.clone());
        tokio::spawn(async move {
            if let Err(e) = serve_client(stream, addr, &shared).await {
                tracing::info!("live view: client {addr}: {e}");
            }
            tasks.fetch_sub(1, Ordering::SeqCst);
        });
    }
}

/// Accepts the client's WebSocket with one of [`SUBPROTOCOLS`].
#[allow(clippy::result_large_err)]
fn choose_subprotocol(req: &Request, mut res: Response) -> Result<Response, ErrorResponse> {
    let offered: Vec<String> = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .flat_map(|h| h.to_str().unwrap_or_default().split(','))
        .map(|s| s.trim().to_string())
        .collect();
    match SUBPROTOCOLS
        .iter()
        .find(|p| offered.iter().any(|o| o == *p))
    {
        Some(p) => {
            res.headers_mut()
                .insert("sec-websocket-protocol", HeaderValue::from_static(p));
            Ok(res)
        }
        None => {
            let mut e = ErrorResponse::new(Some(format!(
                "a Foxglove WebSocket client is expected: sec-websocket-protocol {}",
                SUBPROTOCOLS.join(" or ")
            )));
            *e.status_mut() = tokio_tungstenite::tungstenite::http::StatusCode::BAD_REQUEST;
            Err(e)
        }
    }
}

async fn serve_client(
    stream: tokio::net::TcpStream,
    addr: SocketAddr,
    shared: &Arc<Shared>,
) -> Result<()> {
    let ws = tokio_tungstenite::accept_hdr_async(stream, choose_subprotocol).await?;
    let (mut tx, mut rx) = ws.split();
    tx.send(Message::text(shared.info.clone())).await?;
    let advertise = Advertise::new(shared.channels.iter().map(|c| c.advertise.clone()));
    tx.send(Message::text(advertise.to_string())).await?;
    let client = Arc::new(Client {
        id: shared.next_id.fetch_add(1, Ordering::Relaxed),
        addr,
        since: Instant::now(),
        subs: shared.channels.iter().map(|_| AtomicU32::new(0)).collect(),
        queue: Mutex::new(VecDeque::with_capacity(256)),
        wake: Notify::new(),
        queued: AtomicU64::new(0),
        sent: AtomicU64::new(0),
        dropped: AtomicU64::new(0),
        advertised: Mutex::new(Vec::new()),
    });
    shared.clients().push(client.clone());
    shared
        .served
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .push(client.clone());
    shared.connected.fetch_add(1, Ordering::Relaxed);
    tracing::info!("live view: client {} connected from {addr}", client.id);

    let writer = {
        let (client, shared) = (client.clone(), shared.clone());
        async move {
            loop {
                let batch: Vec<Vec<u8>> = {
                    let mut q = client.queue();
                    let n = q.len().min(64);
                    q.drain(..n).collect()
                };
                if batch.is_empty() {
                    if shared.closing.load(Ordering::SeqCst) {
                        break;
                    }
                    client.wake.notified().await;
                    continue;
                }
                for frame in batch {
                    tx.feed(Message::binary(frame)).await?;
                    client.sent.fetch_add(1, Ordering::Relaxed);
                }
                tx.flush().await?;
            }
            tx.send(Message::Close(None)).await?;
            anyhow::Ok(())
        }
    };
    let reader = {
        let (client, shared) = (client.clone(), shared.clone());
        async move {
            while let Some(msg) = rx.next().await {
                match msg? {
                    Message::Text(text) => on_request(&client, &shared, text.as_str()),
                    Message::Binary(b) => on_binary(&client, &shared, &b),
                    Message::Close(_) => break,
                    _ => {}
                }
            }
            anyhow::Ok(())
        }
    };
    // Either end ends the client: its socket closed, or the server finished.
    let r = tokio::select! {
        r = writer => r,
        r = reader => r,
    };
    shared.clients().retain(|c| c.id != client.id);
    shared.connected.fetch_sub(1, Ordering::Relaxed);
    tracing::info!("live view: client {} gone", client.id);
    r
}

/// A client's message on a channel it advertised, kept for the recorder to take (client
/// publish only; a channel it did not advertise is said and dropped).
fn on_binary(client: &Client, shared: &Shared, b: &[u8]) {
    if !shared.publish {
        return;
    }
    match ClientMessage::parse_binary(b) {
        Ok(ClientMessage::MessageData(m)) => {
            let channel = client
                .advertised
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .iter()
                .find(|a| a.0 == m.channel_id)
                .cloned();
            match channel {
                Some((_, topic, encoding, schema)) => shared
                    .published
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(Published {
                        client: client.id,
                        topic,
                        encoding,
                        schema,
                        data: m.data.to_vec(),
                    }),
                None => tracing::info!(
                    "live view: client {} published on channel {} it did not advertise",
                    client.id,
                    m.channel_id
                ),
            }
        }
        Ok(_) => {}
        Err(e) => tracing::info!("live view: client {}: {e}", client.id),
    }
}

/// A client's subscribe or unsubscribe, and (client publish) its advertise and
/// unadvertise; anything else is not offered and ignored.
fn on_request(client: &Client, shared: &Shared, text: &str) {
    match ClientMessage::parse_json(text) {
        Ok(ClientMessage::Advertise(a)) if shared.publish => {
            let mut adv = client.advertised.lock().unwrap_or_else(|p| p.into_inner());
            for c in a.channels {
                tracing::info!(
                    "live view: client {} advertises {} ({}, {})",
                    client.id,
                    c.topic,
                    c.encoding,
                    c.schema_name
                );
                adv.retain(|x| x.0 != c.id);
                adv.push((
                    c.id,
                    c.topic.to_string(),
                    c.encoding.to_string(),
                    c.schema_name.to_string(),
                ));
            }
        }
        Ok(ClientMessage::Unadvertise(u)) => {
            client
                .advertised
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .retain(|x| !u.channel_ids.contains(&x.0));
        }
        Ok(ClientMessage::Subscribe(s)) => {
            for sub in s.subscriptions {
                match client.subs.get(sub.channel_id as usize) {
                    Some(slot) => slot.store(sub.id.saturating_add(1), Ordering::Relaxed),
                    None => tracing::info!(
                        "live view: client {} subscribed to unknown channel {}",
                        client.id,
                        sub.channel_id
                    ),
                }
            }
        }
        Ok(ClientMessage::Unsubscribe(u)) => {
            for id in u.subscription_ids {
                for slot in &client.subs {
                    let _ = slot.compare_exchange(
                        id.saturating_add(1),
                        0,
                        Ordering::Relaxed,
                        Ordering::Relaxed,
                    );
                }
            }
        }
        Ok(_) => {}
        Err(e) => tracing::info!("live view: client {}: {e}", client.id),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The frame is the crate's own encoding of the message.
    #[test]
    fn message_data_is_the_protocols() {
        let (head, body) = ([0u8, 1, 0, 0], [7u8, 8, 9]);
        let crate_frame =
            MessageData::new(42, 1_234_567, [&head[..], &body[..]].concat()).to_bytes();
        assert_eq!(message_data(42, 1_234_567, &head, &body), crate_frame);
    }

    /// A full queue drops its oldest message, counted; the newest stays.
    #[test]
    fn a_full_queue_drops_the_oldest_and_counts() {
        let c = Client {
            id: 1,
            addr: "127.0.0.1:1".parse().expect("an address"),
            since: Instant::now(),
            subs: Vec::new(),
            queue: Mutex::new(VecDeque::new()),
            wake: Notify::new(),
            queued: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            advertised: Mutex::new(Vec::new()),
        };
        for k in 0..QUEUE_MESSAGES + 5 {
            c.push(vec![k as u8, (k >> 8) as u8]);
        }
        assert_eq!(c.dropped.load(Ordering::Relaxed), 5);
        let q = c.queue();
        assert_eq!(q.len(), QUEUE_MESSAGES);
        assert_eq!(q.front(), Some(&vec![5u8, 0]));
        let r = {
            drop(q);
            c.report(&[])
        };
        assert_eq!(r.queued, (QUEUE_MESSAGES + 5) as u64);
        assert_eq!(r.unsent, QUEUE_MESSAGES as u64);
    }
}
