//! The WebSocket side of the live view: a `foxglove.websocket.v1` server on
//! its own thread (one single-threaded tokio runtime, a task per client).
//!
//! The DDS side hands it [`Event`]s ([`Server::publish`], a plain call from
//! any thread). Every client reads them from one `tokio::sync::broadcast`
//! ring of `send_buffer` events: a client that reads slower than the graph
//! publishes loses the oldest events it has not read (counted in
//! [`ServerStats::dropped`] and told to the client in a Status message at
//! most once a second); it never holds the graph or the other clients back.
//! The server is read-only: client publishing, parameters and services are
//! not offered (the graph's protected topics move the arm; see issue 15's
//! permissions), and a client that tries gets a Status error.

use crate::protocol::{self, Channel, ClientOp, Level};
use futures::{SinkExt, StreamExt};
use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::TcpStream;
use tokio::sync::{broadcast, watch};
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{header::SEC_WEBSOCKET_PROTOCOL, HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::WebSocketStream;

/// A client that has not finished its WebSocket handshake by then is dropped.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Clients still connected at shutdown get this long to take the close frame.
const CLOSE_GRACE: Duration = Duration::from_secs(2);
/// Least time between two "messages dropped" Status messages to one client.
const DROP_REPORT_PERIOD: Duration = Duration::from_secs(1);

/// What the server offers.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Where to listen (port 0: any free port, see [`Server::local_addr`]).
    pub address: SocketAddr,
    /// Server Info's `name`.
    pub name: String,
    /// Server Info's `metadata`.
    pub metadata: BTreeMap<String, String>,
    /// Every channel, advertised to each client as it connects.
    pub channels: Vec<Channel>,
    /// Declare the `time` capability and forward [`Event::Time`].
    pub time: bool,
    /// Events held for clients that have not read them yet (per server, shared by all clients).
    pub send_buffer: usize,
}

/// Something to send to the clients that want it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A sample of `channel`: CDR with its encapsulation header, received at `receive_nanos`.
    Message { channel: u32, receive_nanos: u64, cdr: Vec<u8> },
    /// The graph's time (from `/clock`), for servers with the `time` capability.
    Time(u64),
}

/// What the server did, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct ServerStats {
    /// Clients that completed the handshake.
    pub clients: u64,
    /// Connections refused: no `foxglove.websocket.v1` offered, not a
    /// WebSocket handshake, or none within 5 s.
    pub refused: u64,
    /// Message Data frames sent, and their bytes.
    pub messages_sent: u64,
    pub bytes_sent: u64,
    /// Events slow clients did not get (the ring moved past them).
    pub dropped: u64,
    /// Client operations answered with a Status error (malformed, unknown
    /// channel, a reused subscription id, publishing to a read-only server, ...).
    pub client_errors: u64,
}

#[derive(Debug, Default)]
struct Counters {
    clients: AtomicU64,
    connected: AtomicU64,
    refused: AtomicU64,
    messages_sent: AtomicU64,
    bytes_sent: AtomicU64,
    dropped: AtomicU64,
    client_errors: AtomicU64,
}

impl Counters {
    fn stats(&self) -> ServerStats {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        ServerStats {
            clients: g(&self.clients),
            refused: g(&self.refused),
            messages_sent: g(&self.messages_sent),
            bytes_sent: g(&self.bytes_sent),
            dropped: g(&self.dropped),
            client_errors: g(&self.client_errors),
        }
    }
}

/// What every client task reads.
struct Shared {
    server_info: String,
    advertise: String,
    channels: std::collections::HashSet<u32>,
    time: bool,
    events: broadcast::Sender<Arc<Event>>,
    counters: Arc<Counters>,
}

/// A running server; [`Server::stop`] ends it.
#[derive(Debug)]
pub struct Server {
    events: broadcast::Sender<Arc<Event>>,
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
    addr: SocketAddr,
    counters: Arc<Counters>,
}

impl Server {
    /// Binds `config.address` (an error here, e.g. the port in use, is the
    /// caller's to report) and starts serving on a thread of its own.
    pub fn start(config: ServerConfig) -> std::io::Result<Self> {
        let listener = std::net::TcpListener::bind(config.address)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let (events, _) = broadcast::channel(config.send_buffer.max(1));
        let (stop, stop_rx) = watch::channel(false);
        let counters = Arc::new(Counters::default());
        let session_id = format!(
            "{}",
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_millis()
        );
        let info = protocol::ServerInfo::new(&config.name, config.time, config.metadata.clone(), session_id);
        let shared = Arc::new(Shared {
            server_info: serde_json::to_string(&info).map_err(std::io::Error::other)?,
            advertise: protocol::advertise(&config.channels),
            channels: config.channels.iter().map(|c| c.id).collect(),
            time: config.time,
            events: events.clone(),
            counters: counters.clone(),
        });
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let thread = std::thread::Builder::new()
            .name("foxglove-ws".into())
            .spawn(move || runtime.block_on(accept_loop(listener, shared, stop_rx)))?;
        Ok(Server { events, stop, thread: Some(thread), addr, counters })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Clients connected now.
    pub fn connected(&self) -> u64 {
        self.counters.connected.load(Ordering::Relaxed)
    }

    /// Hands `event` to the clients (nothing is kept when none is connected).
    pub fn publish(&self, event: Event) {
        // An error only means no client is connected.
        let _ = self.events.send(Arc::new(event));
    }

    /// Closes every connection and the listener; what it did.
    pub fn stop(mut self) -> ServerStats {
        self.shut_down();
        self.counters.stats()
    }

    fn shut_down(&mut self) {
        let _ = self.stop.send(true);
        if let Some(t) = self.thread.take() {
            if t.join().is_err() {
                tracing::error!("the WebSocket server thread panicked");
            }
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shut_down();
    }
}

async fn accept_loop(listener: std::net::TcpListener, shared: Arc<Shared>, mut stop: watch::Receiver<bool>) {
    let listener = match tokio::net::TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(error = %e, "the WebSocket listener cannot be used");
            return;
        }
    };
    let mut clients = tokio::task::JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    clients.spawn(client(stream, peer, shared.clone(), stop.clone()));
                }
                Err(e) => {
                    // Out of file descriptors and the like: the listener itself stays usable.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            _ = stop.changed() => break,
        }
        // Reap the tasks of clients that left.
        while clients.try_join_next().is_some() {}
    }
    drop(listener);
    let _ = tokio::time::timeout(CLOSE_GRACE, async { while clients.join_next().await.is_some() {} }).await;
}

/// The handshake's answer: `foxglove.websocket.v1` selected, or 400 when the
/// client did not offer it.
#[allow(clippy::result_large_err)] // tungstenite's callback signature
fn select_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all(SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == protocol::SUBPROTOCOL);
    if offered {
        resp.headers_mut().insert(SEC_WEBSOCKET_PROTOCOL, HeaderValue::from_static(protocol::SUBPROTOCOL));
        Ok(resp)
    } else {
        let mut r = ErrorResponse::new(Some(format!(
            "this server speaks the WebSocket subprotocol {}: offer it in Sec-WebSocket-Protocol",
            protocol::SUBPROTOCOL
        )));
        *r.status_mut() = StatusCode::BAD_REQUEST;
        Err(r)
    }
}

/// Decrements the connected count when a client task ends, however it ends.
struct Connected(Arc<Counters>);

impl Drop for Connected {
    fn drop(&mut self) {
        self.0.connected.fetch_sub(1, Ordering::Relaxed);
    }
}

/// One client's subscriptions: channel -> subscription id and back.
#[derive(Debug, Default)]
struct Subscriptions {
    by_channel: HashMap<u32, u32>,
    by_id: HashMap<u32, u32>,
}

impl Subscriptions {
    /// Applies one client operation; the Status errors to send back.
    fn apply(&mut self, op: ClientOp, channels: &std::collections::HashSet<u32>) -> Vec<String> {
        let mut errors = Vec::new();
        match op {
            ClientOp::Subscribe(subs) => {
                for s in subs {
                    if !channels.contains(&s.channel_id) {
                        errors.push(format!("subscribe: no channel {} is advertised", s.channel_id));
                    } else if self.by_id.contains_key(&s.id) {
                        errors.push(format!("subscribe: subscription id {} is already in use", s.id));
                    } else if let Some(old) = self.by_channel.get(&s.channel_id) {
                        errors.push(format!(
                            "subscribe: channel {} is already subscribed (subscription {old})",
                            s.channel_id
                        ));
                    } else {
                        self.by_id.insert(s.id, s.channel_id);
                        self.by_channel.insert(s.channel_id, s.id);
                    }
                }
            }
            ClientOp::Unsubscribe(ids) => {
                for id in ids {
                    match self.by_id.remove(&id) {
                        Some(channel) => {
                            self.by_channel.remove(&channel);
                        }
                        None => errors.push(format!("unsubscribe: no subscription {id}")),
                    }
                }
            }
            ClientOp::Unsupported(op) => {
                errors.push(format!("`{op}` is not offered: this server is a read-only live view"));
            }
        }
        errors
    }
}

async fn send(ws: &mut WebSocketStream<TcpStream>, m: Message) -> bool {
    ws.send(m).await.is_ok()
}

async fn client(stream: TcpStream, peer: SocketAddr, shared: Arc<Shared>, mut stop: watch::Receiver<bool>) {
    let counters = shared.counters.clone();
    let _ = stream.set_nodelay(true);
    let mut ws =
        match tokio::time::timeout(HANDSHAKE_TIMEOUT, tokio_tungstenite::accept_hdr_async(stream, select_subprotocol))
            .await
        {
            Ok(Ok(ws)) => ws,
            Ok(Err(e)) => {
                counters.refused.fetch_add(1, Ordering::Relaxed);
                tracing::info!(%peer, error = %e, "WebSocket connection refused");
                return;
            }
            Err(_) => {
                counters.refused.fetch_add(1, Ordering::Relaxed);
                tracing::info!(%peer, "WebSocket handshake timed out");
                return;
            }
        };
    // Subscribed to the ring before anything is advertised, so a Subscribe
    // sees every event from then on.
    let mut events = shared.events.subscribe();
    counters.clients.fetch_add(1, Ordering::Relaxed);
    counters.connected.fetch_add(1, Ordering::Relaxed);
    let _connected = Connected(counters.clone());
    tracing::info!(%peer, "live view client connected");
    if !send(&mut ws, Message::text(shared.server_info.clone())).await
        || !send(&mut ws, Message::text(shared.advertise.clone())).await
    {
        return;
    }
    let mut subs = Subscriptions::default();
    let (mut unreported, mut last_report) = (0u64, None::<Instant>);
    loop {
        tokio::select! {
            incoming = ws.next() => match incoming {
                Some(Ok(Message::Text(text))) => {
                    let errors = match protocol::parse_client_op(&text) {
                        Ok(op) => subs.apply(op, &shared.channels),
                        Err(e) => vec![format!("malformed message: {e}")],
                    };
                    for e in errors {
                        counters.client_errors.fetch_add(1, Ordering::Relaxed);
                        tracing::debug!(%peer, error = %e, "client operation refused");
                        if !send(&mut ws, Message::text(protocol::status(Level::Error, &e))).await {
                            return;
                        }
                    }
                }
                Some(Ok(Message::Binary(_))) => {
                    counters.client_errors.fetch_add(1, Ordering::Relaxed);
                    let e = "binary client messages (publishing, service calls) are not offered: this server is a read-only live view";
                    if !send(&mut ws, Message::text(protocol::status(Level::Error, e))).await {
                        return;
                    }
                }
                Some(Ok(Message::Ping(_))) => {
                    // tungstenite queued the Pong; send it now, not with the next message.
                    if ws.flush().await.is_err() {
                        return;
                    }
                }
                Some(Ok(Message::Close(_))) | None => break,
                Some(Ok(_)) => {}
                Some(Err(e)) => {
                    tracing::debug!(%peer, error = %e, "client connection failed");
                    break;
                }
            },
            event = events.recv() => match event {
                Ok(event) => match &*event {
                    Event::Message { channel, receive_nanos, cdr } => {
                        if let Some(&sub) = subs.by_channel.get(channel) {
                            let frame = protocol::message_data(sub, *receive_nanos, cdr);
                            let n = frame.len() as u64;
                            if !send(&mut ws, Message::binary(frame)).await {
                                break;
                            }
                            counters.messages_sent.fetch_add(1, Ordering::Relaxed);
                            counters.bytes_sent.fetch_add(n, Ordering::Relaxed);
                        }
                    }
                    Event::Time(nanos) => {
                        if shared.time && !send(&mut ws, Message::binary(protocol::time(*nanos))).await {
                            break;
                        }
                    }
                },
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    counters.dropped.fetch_add(n, Ordering::Relaxed);
                    unreported += n;
                    if last_report.is_none_or(|t| t.elapsed() >= DROP_REPORT_PERIOD) {
                        let m = format!("{unreported} messages dropped: this client reads slower than the graph publishes");
                        tracing::warn!(%peer, dropped = unreported, "live view client too slow; messages dropped");
                        if !send(&mut ws, Message::text(protocol::status(Level::Warning, &m))).await {
                            break;
                        }
                        unreported = 0;
                        last_report = Some(Instant::now());
                    }
                }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            _ = stop.changed() => {
                let _ = ws.close(None).await;
                break;
            }
        }
    }
    tracing::info!(%peer, "live view client disconnected");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Subscription;

    #[test]
    fn subscriptions_refuse_unknown_channels_reused_ids_and_double_subscriptions() {
        let channels: std::collections::HashSet<u32> = [0, 1, 2].into_iter().collect();
        let mut s = Subscriptions::default();
        let sub = |id, channel_id| Subscription { id, channel_id };
        let e = s.apply(ClientOp::Subscribe(vec![sub(10, 0), sub(11, 9), sub(10, 1), sub(12, 0)]), &channels);
        assert_eq!(e.len(), 3, "{e:?}");
        assert!(e[0].contains("no channel 9") && e[1].contains("id 10") && e[2].contains("already subscribed"));
        assert_eq!(s.by_channel.get(&0), Some(&10));
        assert!(s.apply(ClientOp::Unsubscribe(vec![10]), &channels).is_empty());
        assert!(s.by_channel.is_empty() && s.by_id.is_empty());
        assert_eq!(s.apply(ClientOp::Unsubscribe(vec![10]), &channels).len(), 1);
        // After unsubscribing, the id may be used again.
        assert!(s.apply(ClientOp::Subscribe(vec![sub(10, 2)]), &channels).is_empty());
        assert!(s.apply(ClientOp::Unsupported("clientAdvertise".into()), &channels)[0].contains("read-only"));
    }
}
