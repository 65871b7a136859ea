//! The Foxglove live view (`[telemetry] foxglove_ws`): the recording's
//! JSON channels over the Foxglove WebSocket protocol
//! (`foxglove.websocket.v1`: `serverInfo`, `advertise`, `subscribe`,
//! `unsubscribe`, binary message data).
//!
//! Algorithm: a thread of its own runs a current-thread tokio runtime with
//! the listener; each client gets the handshake, `serverInfo` and one
//! `advertise` of every JSON channel (channel id = index in
//! [`super::channels::CHANNELS`] + 1), then receives, for each channel it
//! subscribed to, every message the recorder thread encodes (a
//! `tokio::sync::broadcast`, so a slow client loses messages, never slows
//! the recorder). `/audio` (a binary encoding Foxglove does not know) is
//! not advertised.
//!
//! Invariants: the recorder thread only calls `broadcast::Sender::send`
//! (never blocks); at most [`MAX_CLIENTS`] clients; bad client frames close
//! that client only.

use super::RecordError;
use super::channels::CHANNELS;
use super::ws::{self, opcode};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};

/// Most clients at once.
pub(crate) const MAX_CLIENTS: usize = 4;
/// Messages buffered per client before it starts losing them.
const BACKLOG: usize = 4096;

/// One encoded message for the live view.
#[derive(Debug)]
pub struct LiveMsg {
    /// Index in [`CHANNELS`].
    pub channel: usize,
    /// Log time, ns.
    pub t_ns: u64,
    /// The payload (the same bytes as in the file).
    pub data: Vec<u8>,
}

/// What the recorder thread sends on.
pub(crate) type LiveTx = tokio::sync::broadcast::Sender<Arc<LiveMsg>>;

/// The running server.
#[derive(Debug)]
pub struct LiveServer {
    /// Give this to the recorder.
    pub tx: LiveTx,
    /// The address it listens on.
    pub addr: SocketAddr,
    stop: Option<tokio::sync::watch::Sender<bool>>,
    join: Option<std::thread::JoinHandle<()>>,
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(true);
        }
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

fn advertised() -> Vec<Value> {
    CHANNELS
        .iter()
        .enumerate()
        .filter(|(_, c)| c.2 == "json")
        .map(|(i, &(topic, schema, enc))| {
            json!({"id": i + 1, "topic": topic, "encoding": enc, "schemaName": schema,
                "schema": super::channels::schema_text(schema), "schemaEncoding": "jsonschema"})
        })
        .collect()
}

/// Binds `addr` and starts serving.
pub fn spawn_live(addr: SocketAddr) -> Result<LiveServer, RecordError> {
    let err = |e: std::io::Error| RecordError::Io {
        path: format!("foxglove_ws {addr}"),
        error: e.to_string(),
    };
    let std_listener = std::net::TcpListener::bind(addr).map_err(err)?;
    std_listener.set_nonblocking(true).map_err(err)?;
    let local = std_listener.local_addr().map_err(err)?;
    let (tx, _) = tokio::sync::broadcast::channel(BACKLOG);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let tx2 = tx.clone();
    let join = std::thread::Builder::new()
        .name("foxglove".into())
        .stack_size(crate::daemon::run::THREAD_STACK_BYTES)
        .spawn(move || {
            let Ok(rt) = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            else {
                return;
            };
            rt.block_on(serve(std_listener, tx2, stop_rx));
        })
        .map_err(err)?;
    Ok(LiveServer {
        tx,
        addr: local,
        stop: Some(stop_tx),
        join: Some(join),
    })
}

async fn serve(l: std::net::TcpListener, tx: LiveTx, mut stop: tokio::sync::watch::Receiver<bool>) {
    let Ok(listener) = tokio::net::TcpListener::from_std(l) else {
        return;
    };
    let clients = Arc::new(AtomicUsize::new(0));
    loop {
        tokio::select! {
            _ = stop.changed() => return,
            a = listener.accept() => {
                let Ok((sock, _)) = a else { continue };
                if clients.load(Ordering::SeqCst) >= MAX_CLIENTS {
                    continue; // dropped: closes the connection
                }
                clients.fetch_add(1, Ordering::SeqCst);
                let (rx, n) = (tx.subscribe(), Arc::clone(&clients));
                let stop = stop.clone();
                tokio::spawn(async move {
                    let _ = client(sock, rx, stop).await;
                    n.fetch_sub(1, Ordering::SeqCst);
                });
            }
        }
    }
}

/// Reads the HTTP upgrade request; answers 101 with the subprotocol.
async fn handshake(sock: &mut tokio::net::TcpStream) -> std::io::Result<bool> {
    let mut req = Vec::new();
    let mut b = [0u8; 1024];
    while !req.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = sock.read(&mut b).await?;
        if n == 0 || req.len() > 16 * 1024 {
            return Ok(false);
        }
        req.extend_from_slice(&b[..n]);
    }
    let text = String::from_utf8_lossy(&req);
    let header = |name: &str| {
        text.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.trim()
                .eq_ignore_ascii_case(name)
                .then(|| v.trim().to_owned())
        })
    };
    let Some(key) = header("sec-websocket-key") else {
        sock.write_all(b"HTTP/1.1 400 Bad Request\r\n\r\n").await?;
        return Ok(false);
    };
    let resp = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Accept: {}\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n",
        ws::accept_key(&key)
    );
    sock.write_all(resp.as_bytes()).await?;
    Ok(true)
}

async fn client(
    mut sock: tokio::net::TcpStream,
    mut rx: tokio::sync::broadcast::Receiver<Arc<LiveMsg>>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> std::io::Result<()> {
    if !handshake(&mut sock).await? {
        return Ok(());
    }
    let (mut rd, mut wr) = sock.into_split();
    let info = json!({"op": "serverInfo", "name": "phonotaxis", "capabilities": [],
        "supportedEncodings": [], "metadata": {}, "sessionId": format!("{}", std::process::id())});
    wr.write_all(&ws::frame(opcode::TEXT, info.to_string().as_bytes()))
        .await?;
    let adv = json!({"op": "advertise", "channels": advertised()});
    wr.write_all(&ws::frame(opcode::TEXT, adv.to_string().as_bytes()))
        .await?;
    // Client frames arrive through a task of their own (reads are not
    // cancel-safe inside `select!`).
    let (ftx, mut frx) = tokio::sync::mpsc::channel::<(u8, Vec<u8>)>(16);
    let reader = tokio::spawn(async move {
        while let Ok((_, op, p)) = ws::read_frame(&mut rd, true).await {
            if ftx.send((op, p)).await.is_err() {
                break;
            }
        }
    });
    let mut subs: HashMap<u64, u32> = HashMap::new(); // channel id → subscription id
    let result = loop {
        tokio::select! {
            _ = stop.changed() => break Ok(()),
            f = frx.recv() => match f {
                None | Some((opcode::CLOSE, _)) => break Ok(()),
                Some((opcode::PING, p)) => wr.write_all(&ws::frame(opcode::PONG, &p)).await?,
                Some((opcode::TEXT, p)) => on_request(&p, &mut subs),
                Some(_) => {}
            },
            m = rx.recv() => match m {
                Ok(m) => {
                    if let Some(&sub) = subs.get(&(m.channel as u64 + 1)) {
                        let mut b = Vec::with_capacity(13 + m.data.len());
                        b.push(1);
                        b.extend_from_slice(&sub.to_le_bytes());
                        b.extend_from_slice(&m.t_ns.to_le_bytes());
                        b.extend_from_slice(&m.data);
                        wr.write_all(&ws::frame(opcode::BINARY, &b)).await?;
                    }
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => break Ok(()),
            },
        }
    };
    reader.abort();
    result
}

/// `subscribe` / `unsubscribe`; anything else is ignored.
fn on_request(p: &[u8], subs: &mut HashMap<u64, u32>) {
    let Ok(v) = serde_json::from_slice::<Value>(p) else {
        return;
    };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) {
                    if let Ok(id) = u32::try_from(id) {
                        subs.insert(ch, id);
                    }
                }
            }
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> = v["subscriptionIds"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_u64)
                .collect();
            subs.retain(|_, s| !ids.contains(&u64::from(*s)));
        }
        _ => {}
    }
}
