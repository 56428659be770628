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
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tungstenite::Message;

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

/// The server; dropping it stops accepting clients.
pub struct FoxgloveServer {
    channels: Arc<Vec<Channel>>,
    clients: Arc<Mutex<Vec<SyncSender<Outgoing>>>>,
    addr: SocketAddr,
    /// Messages a slow client could not take.
    pub dropped: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
}

impl FoxgloveServer {
    /// Listens on `addr` (port 0: any) and serves `channels`.
    pub fn start(addr: &str, channels: Vec<Channel>) -> std::io::Result<FoxgloveServer> {
        let listener = TcpListener::bind(addr)?;
        let local = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let server = FoxgloveServer {
            channels: Arc::new(channels),
            clients: Arc::default(),
            addr: local,
            dropped: Arc::default(),
            stop: Arc::default(),
        };
        let (channels, clients, stop) = (server.channels.clone(), server.clients.clone(), server.stop.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((stream, _)) => {
                        let (tx, rx) = std::sync::mpsc::sync_channel(CLIENT_QUEUE);
                        if let Ok(mut c) = clients.lock() {
                            c.push(tx);
                        }
                        let channels = channels.clone();
                        std::thread::spawn(move || serve_client(stream, &channels, &rx));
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

/// Applies a client's text request to its subscriptions (subscription id -> channel id).
fn handle_request(text: &str, subs: &mut Vec<(u32, u32)>) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else { return };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) {
                    subs.retain(|(sid, _)| u64::from(*sid) != id);
                    subs.push((id as u32, ch as u32));
                }
            }
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> =
                v["subscriptionIds"].as_array().into_iter().flatten().filter_map(|x| x.as_u64()).collect();
            subs.retain(|(sid, _)| !ids.contains(&u64::from(*sid)));
        }
        _ => {}
    }
}

fn serve_client(stream: TcpStream, channels: &[Channel], rx: &Receiver<Outgoing>) {
    use tungstenite::handshake::server::{ErrorResponse, Request, Response};
    let _ = stream.set_nonblocking(false);
    let accept = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req.headers().get_all("Sec-WebSocket-Protocol").iter().filter_map(|v| v.to_str().ok());
        if offered.flat_map(|v| v.split(',')).any(|p| p.trim() == SUBPROTOCOL)
            && let Ok(v) = SUBPROTOCOL.parse()
        {
            resp.headers_mut().insert("Sec-WebSocket-Protocol", v);
        }
        Ok(resp)
    };
    let Ok(mut ws) = tungstenite::accept_hdr(stream, accept) else { return };
    let _ = ws.get_ref().set_read_timeout(Some(POLL));
    if ws.send(Message::text(server_info())).and_then(|()| ws.send(Message::text(advertise(channels)))).is_err() {
        return;
    }
    let mut subs: Vec<(u32, u32)> = Vec::new();
    loop {
        let mut wrote = false;
        while let Ok((channel, time_ns, payload)) = rx.try_recv() {
            for (sid, _) in subs.iter().filter(|(_, ch)| *ch == channel) {
                if ws.write(Message::binary(message_frame(*sid, time_ns, &payload))).is_err() {
                    return;
                }
                wrote = true;
            }
        }
        if wrote && ws.flush().is_err() {
            return;
        }
        match ws.read() {
            Ok(Message::Text(t)) => handle_request(t.as_str(), &mut subs),
            Ok(Message::Close(_)) => return,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscriptions_follow_the_requests() {
        let mut subs = Vec::new();
        handle_request(
            r#"{"op":"subscribe","subscriptions":[{"id":3,"channelId":1},{"id":4,"channelId":2}]}"#,
            &mut subs,
        );
        assert_eq!(subs, vec![(3, 1), (4, 2)]);
        handle_request(r#"{"op":"unsubscribe","subscriptionIds":[3]}"#, &mut subs);
        assert_eq!(subs, vec![(4, 2)]);
        handle_request("not json", &mut subs);
        assert_eq!(subs, vec![(4, 2)]);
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
