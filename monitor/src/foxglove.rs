//! A Foxglove WebSocket server (protocol `foxglove.websocket.v1`, written from its
//! specification: github.com/foxglove/ws-protocol, docs/spec.md) for the monitor's
//! streams: the same topics, JSON payloads and JSON Schemas as run.mcap, with the run's
//! simulated time as each message's timestamp, so a layout made for one opens the other.
//!
//! Inputs: the monitor's handled messages ([`FoxgloveServer::publish`], never blocking:
//! each client has a bounded queue; what a slow client cannot take is dropped and
//! counted). State: the connected clients and their subscriptions. Outputs: `serverInfo`
//! and `advertise` on connection, then binary message frames (opcode 1, subscription id
//! u32 LE, timestamp u64 LE ns, payload) for what each client subscribed to.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tungstenite::Message;
use tungstenite::protocol::CloseFrame;
use tungstenite::protocol::frame::coding::CloseCode;

/// The WebSocket subprotocol of Foxglove's live connections.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// What the monitor's line announcing the server holds before the address (a launcher
/// shows lines holding it to the user).
pub const ANNOUNCE: &str = " live at ws://";
/// Default address of `--foxglove` (Foxglove's default connection string).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// Messages queued for one client before the server drops what it cannot take.
pub const CLIENT_QUEUE: usize = 65_536;
/// How often a client's thread looks for its requests between messages.
const POLL: Duration = Duration::from_millis(5);
/// Viewers served at once; one more is refused (HTTP 503) at once: each costs a thread
/// that wakes every [`POLL`] and a queue of [`CLIENT_QUEUE`], and hundreds of them took
/// the cores from the trial's own threads.
pub const MAX_CLIENTS: usize = 8;
/// How long a connection may take to finish its WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// The largest message (and frame) a client may send: its requests are small JSON.
const MAX_REQUEST_BYTES: usize = 1 << 20;
/// Subscriptions one client may hold (a few per channel is all a viewer needs).
pub const MAX_SUBSCRIPTIONS: usize = 256;
/// How long the server's end waits for its clients' connections to close, and a write of
/// a closing connection may take.
const CLOSE_WAIT: Duration = Duration::from_millis(300);
/// How long a closing connection reads what the client still sends, to its close.
const CLOSE_DRAIN: Duration = Duration::from_secs(1);
/// The reason of a close frame fits its 125 bytes with the code's two.
const MAX_CLOSE_REASON: usize = 123;

/// One advertised channel: a topic of run.mcap.
#[derive(Debug, Clone)]
pub struct Channel {
    pub id: u32,
    pub topic: &'static str,
    pub schema_name: String,
    /// A JSON Schema (text).
    pub schema: String,
}

type Outgoing = (u32, u64, Arc<[u8]>);

/// Each client's queue; None once the server ended (a client joining then is closed).
type Clients = Mutex<Option<Vec<SyncSender<Outgoing>>>>;

/// A client's connection.
type Ws = tungstenite::WebSocket<TcpStream>;

/// The server; dropping it stops accepting clients and closes each connection ("going
/// away": the trial ended), waiting a little ([`CLOSE_WAIT`]) for them.
pub struct FoxgloveServer {
    channels: Arc<Vec<Channel>>,
    clients: Arc<Clients>,
    addr: SocketAddr,
    /// Messages a slow client could not take.
    pub dropped: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    /// Connections being served.
    serving: Arc<AtomicUsize>,
}

impl FoxgloveServer {
    /// Listens on `addr` (port 0: any) and serves `channels`.
    pub fn start(addr: &str, channels: Vec<Channel>) -> std::io::Result<FoxgloveServer> {
        let listener = TcpListener::bind(addr)?;
        let local = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let server = FoxgloveServer {
            channels: Arc::new(channels),
            clients: Arc::new(Mutex::new(Some(Vec::new()))),
            addr: local,
            dropped: Arc::default(),
            stop: Arc::default(),
            serving: Arc::default(),
        };
        let (channels, clients, stop) = (server.channels.clone(), server.clients.clone(), server.stop.clone());
        let serving = server.serving.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((mut stream, _)) => {
                        if serving.load(Ordering::SeqCst) >= MAX_CLIENTS {
                            refuse(
                                &mut stream,
                                "503 Service Unavailable",
                                "the monitor serves at most 8 viewers at once",
                            );
                            continue;
                        }
                        serving.fetch_add(1, Ordering::SeqCst);
                        let (channels, clients, serving) = (channels.clone(), clients.clone(), serving.clone());
                        std::thread::spawn(move || {
                            serve_client(stream, &channels, &clients);
                            serving.fetch_sub(1, Ordering::SeqCst);
                        });
                    }
                    Err(_) => std::thread::sleep(POLL),
                }
            }
        });
        Ok(server)
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The id of `topic`'s channel.
    pub fn channel_of(&self, topic: &str) -> Option<u32> {
        self.channels.iter().find(|c| c.topic == topic).map(|c| c.id)
    }

    /// Hands one message to every client (subscribed or not; each keeps what it wants).
    pub fn publish(&self, topic: &str, time_ns: u64, payload: &[u8]) {
        let Some(id) = self.channel_of(topic) else { return };
        let payload: Arc<[u8]> = payload.into();
        let Ok(mut clients) = self.clients.lock() else { return };
        let Some(clients) = clients.as_mut() else { return };
        clients.retain(|c| match c.try_send((id, time_ns, payload.clone())) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
    }
}

impl Drop for FoxgloveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // each client's queue ends: its connection closes (and one joining now is closed)
        let mut c = self.clients.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        *c = None;
        drop(c);
        let until = Instant::now() + CLOSE_WAIT;
        while self.serving.load(Ordering::SeqCst) > 0 && Instant::now() < until {
            std::thread::sleep(POLL);
        }
    }
}

fn server_info() -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": "hilbench monitor",
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": format!("{}", std::process::id()),
    })
    .to_string()
}

fn advertise(channels: &[Channel]) -> String {
    let list: Vec<serde_json::Value> = channels
        .iter()
        .map(|c| {
            serde_json::json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": "json",
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    serde_json::json!({ "op": "advertise", "channels": list }).to_string()
}

/// A binary message frame: opcode 1, subscription id, timestamp, payload.
fn message_frame(subscription: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(1);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// Applies a client's text request to its subscriptions (subscription id -> channel id):
/// what it cannot take (not JSON, an id that is no u32, a channel not advertised, more
/// than [`MAX_SUBSCRIPTIONS`]) is said back, as the protocol's `status` message of level
/// error.
fn handle_request(text: &str, subs: &mut std::collections::BTreeMap<u32, u32>, channels: &[Channel]) -> Option<String> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return Some("a request that is not JSON".into());
    };
    let id_of = |x: &serde_json::Value| x.as_u64().and_then(|i| u32::try_from(i).ok());
    let mut refused = Vec::new();
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                match (id_of(&s["id"]), id_of(&s["channelId"])) {
                    (Some(id), Some(ch)) if channels.iter().any(|c| c.id == ch) => {
                        if subs.len() >= MAX_SUBSCRIPTIONS && !subs.contains_key(&id) {
                            refused.push(format!("subscription {id}: more than {MAX_SUBSCRIPTIONS}"));
                        } else {
                            subs.insert(id, ch);
                        }
                    }
                    (Some(id), Some(ch)) => refused.push(format!("subscription {id}: no channel {ch}")),
                    _ => refused.push(format!("a subscription that is not two u32 ids: {s}")),
                }
            }
        }
        Some("unsubscribe") => {
            for x in v["subscriptionIds"].as_array().into_iter().flatten() {
                if id_of(x).and_then(|id| subs.remove(&id)).is_none() {
                    refused.push(format!("no subscription {x}"));
                }
            }
        }
        other => refused.push(format!("op {other:?}: the monitor takes subscribe and unsubscribe")),
    }
    (!refused.is_empty()).then(|| {
        let mut said = refused.into_iter().take(8).collect::<Vec<_>>().join("; ");
        said.truncate(1000);
        said
    })
}

/// The protocol's status message of level error (2).
fn status_error(message: &str) -> String {
    serde_json::json!({ "op": "status", "level": 2, "message": message }).to_string()
}

/// Answers a connection the server does not take with an HTTP error, and closes it.
fn refuse(stream: &mut TcpStream, status: &str, why: &str) {
    use std::io::Write;
    let _ = stream.set_write_timeout(Some(HANDSHAKE_TIMEOUT));
    let _ = write!(stream, "HTTP/1.1 {status}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{why}", why.len());
}

fn serve_client(stream: TcpStream, channels: &[Channel], clients: &Clients) {
    use tungstenite::handshake::server::{ErrorResponse, Request, Response};
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT));
    let accept = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req.headers().get_all("Sec-WebSocket-Protocol").iter().filter_map(|v| v.to_str().ok());
        if !offered.flat_map(|v| v.split(',')).any(|p| p.trim() == SUBPROTOCOL) {
            let mut refused = ErrorResponse::new(Some(format!("offer the subprotocol {SUBPROTOCOL}")));
            *refused.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            return Err(refused);
        }
        if let Ok(v) = SUBPROTOCOL.parse() {
            resp.headers_mut().insert("Sec-WebSocket-Protocol", v);
        }
        Ok(resp)
    };
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_REQUEST_BYTES))
        .max_frame_size(Some(MAX_REQUEST_BYTES));
    let Ok(mut ws) = tungstenite::accept_hdr_with_config(stream, accept, Some(config)) else { return };
    let _ = ws.get_ref().set_read_timeout(Some(POLL));
    if ws.send(Message::text(server_info())).and_then(|()| ws.send(Message::text(advertise(channels)))).is_err() {
        return;
    }
    // the queue once the client is one: a connection that never finishes its handshake
    // holds none
    let (tx, rx) = std::sync::mpsc::sync_channel::<Outgoing>(CLIENT_QUEUE);
    let joined = match clients.lock() {
        Ok(mut c) => c.as_mut().map(|queues| queues.push(tx)).is_some(),
        Err(_) => false,
    };
    if !joined {
        return close_with(&mut ws, CloseCode::Away, "the trial ended");
    }
    let mut subs = std::collections::BTreeMap::new();
    loop {
        let mut wrote = false;
        loop {
            let (channel, time_ns, payload) = match rx.try_recv() {
                Ok(m) => m,
                Err(TryRecvError::Empty) => break,
                // the server's end: the trial is over
                Err(TryRecvError::Disconnected) => return close_with(&mut ws, CloseCode::Away, "the trial ended"),
            };
            for (sid, _) in subs.iter().filter(|(_, ch)| **ch == channel) {
                if ws.write(Message::binary(message_frame(*sid, time_ns, &payload))).is_err() {
                    return;
                }
                wrote = true;
            }
        }
        if wrote && ws.flush().is_err() {
            return;
        }
        if !take_request(&mut ws, &mut subs, channels) {
            return;
        }
    }
}

/// The client's next message, if one came within [`POLL`]: a request applied (and what
/// it cannot take said back), a close answered, a violation closed with the code that
/// says what it was. False: the connection is over.
fn take_request(ws: &mut Ws, subs: &mut std::collections::BTreeMap<u32, u32>, channels: &[Channel]) -> bool {
    match ws.read() {
        Ok(Message::Text(t)) => match handle_request(t.as_str(), subs, channels) {
            Some(why) => ws.send(Message::text(status_error(&why))).is_ok(),
            None => true,
        },
        // the client closes: the reply tungstenite queued goes out
        Ok(Message::Close(_)) => {
            let _ = ws.get_ref().set_write_timeout(Some(CLOSE_WAIT));
            let _ = ws.flush();
            false
        }
        Ok(_) => true,
        Err(tungstenite::Error::Io(e))
            if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
        {
            true
        }
        Err(tungstenite::Error::Capacity(e)) => {
            let why = format!("{e} (a request is at most {MAX_REQUEST_BYTES} bytes)");
            close_with(ws, CloseCode::Size, &why);
            false
        }
        Err(tungstenite::Error::Protocol(e)) => {
            close_with(ws, CloseCode::Protocol, &e.to_string());
            false
        }
        Err(tungstenite::Error::Utf8(_)) => {
            close_with(ws, CloseCode::Invalid, "a text that is not UTF-8");
            false
        }
        Err(_) => false,
    }
}

/// Ends a connection as RFC 6455 (section 7) does: a close frame with its code and
/// reason, then the client's close frame and whatever it still sends read and let go
/// until it closes, for [`CLOSE_DRAIN`] at most (a socket closed with bytes unread resets
/// the connection, and the close frame may be lost with it).
fn close_with(ws: &mut Ws, code: CloseCode, reason: &str) {
    let mut end = reason.len().min(MAX_CLOSE_REASON);
    while !reason.is_char_boundary(end) {
        end -= 1;
    }
    let frame = CloseFrame { code, reason: reason[..end].to_owned().into() };
    // a client that reads nothing does not hold the server's end
    let _ = ws.get_ref().set_write_timeout(Some(CLOSE_WAIT));
    if ws.close(Some(frame)).is_err() {
        return;
    }
    let stream = ws.get_mut();
    let _ = stream.shutdown(std::net::Shutdown::Write);
    let mut buf = [0u8; 16 * 1024];
    let until = Instant::now() + CLOSE_DRAIN;
    while Instant::now() < until {
        match std::io::Read::read(stream, &mut buf) {
            Ok(0) => return,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channels() -> Vec<Channel> {
        (1..=2).map(|id| Channel { id, topic: "/t", schema_name: "s".into(), schema: "{}".into() }).collect()
    }

    /// A viewer whose handshake ends after the server's end (the trial over while it
    /// connected) is closed at once, "going away", not left open with no messages.
    #[test]
    fn a_viewer_joining_after_the_end_is_closed() {
        use std::io::{Read, Write};
        let server = FoxgloveServer::start("127.0.0.1:0", channels()).unwrap();
        let mut s = TcpStream::connect(server.local_addr()).unwrap();
        // accepted, its thread in the handshake, when the server ends
        std::thread::sleep(Duration::from_millis(100));
        drop(server);
        s.write_all(
            b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
              Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
              Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n",
        )
        .unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut got = Vec::new();
        let _ = s.read_to_end(&mut got);
        let head = got.windows(4).position(|w| w == b"\r\n\r\n").expect("a handshake answer") + 4;
        assert!(got.starts_with(b"HTTP/1.1 101"));
        // the server's frames (unmasked, short): the last is the close, code 1001
        let (mut at, mut last) = (head, None);
        while at + 2 <= got.len() {
            let (op, mut len, mut body) = (got[at] & 0x0f, usize::from(got[at + 1] & 0x7f), at + 2);
            if len == 126 {
                len = usize::from(u16::from_be_bytes([got[at + 2], got[at + 3]]));
                body += 2;
            }
            last = Some((op, got[body..body + len].to_vec()));
            at = body + len;
        }
        let (op, payload) = last.expect("frames");
        assert_eq!((op, u16::from_be_bytes([payload[0], payload[1]])), (8, 1001));
        assert_eq!(&payload[2..], b"the trial ended");
    }

    #[test]
    fn subscriptions_follow_the_requests() {
        let (mut subs, ch) = (std::collections::BTreeMap::new(), channels());
        let said = handle_request(
            r#"{"op":"subscribe","subscriptions":[{"id":3,"channelId":1},{"id":4,"channelId":2}]}"#,
            &mut subs,
            &ch,
        );
        assert_eq!((subs.clone().into_iter().collect::<Vec<_>>(), said), (vec![(3, 1), (4, 2)], None));
        assert_eq!(handle_request(r#"{"op":"unsubscribe","subscriptionIds":[3]}"#, &mut subs, &ch), None);
        assert_eq!(subs.clone().into_iter().collect::<Vec<_>>(), vec![(4, 2)]);
        // what it cannot take is said back, and changes nothing
        assert!(handle_request("not json", &mut subs, &ch).is_some_and(|w| w.contains("not JSON")));
        let wide = r#"{"op":"subscribe","subscriptions":[{"id":4294967297,"channelId":1},{"id":5,"channelId":4294967298},{"id":6,"channelId":9},{"id":"7","channelId":1}]}"#;
        let said = handle_request(wide, &mut subs, &ch).unwrap();
        assert!(said.contains("not two u32 ids") && said.contains("no channel 9"), "{said}");
        assert!(handle_request(r#"{"op":"unsubscribe","subscriptionIds":[99]}"#, &mut subs, &ch).is_some());
        assert_eq!(subs.clone().into_iter().collect::<Vec<_>>(), vec![(4, 2)]);
        // at most MAX_SUBSCRIPTIONS, however many one request asks for
        let many: Vec<String> = (0..100_000).map(|i| format!(r#"{{"id":{i},"channelId":1}}"#)).collect();
        let req = format!(r#"{{"op":"subscribe","subscriptions":[{}]}}"#, many.join(","));
        assert!(handle_request(&req, &mut subs, &ch).is_some_and(|w| w.contains("more than 256")));
        assert_eq!(subs.len(), MAX_SUBSCRIPTIONS);
    }

    #[test]
    fn a_message_frame_is_opcode_subscription_time_payload() {
        let f = message_frame(7, 2_500_000, b"{}");
        assert_eq!(f[0], 1);
        assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 7);
        assert_eq!(u64::from_le_bytes(f[5..13].try_into().unwrap()), 2_500_000);
        assert_eq!(&f[13..], b"{}");
    }
}
