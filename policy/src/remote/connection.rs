//! One websocket connection to a policy server: connect with a timeout, read the server's
//! metadata, then request and reply, each read bounded by the request timeout.

use std::io::ErrorKind;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use tungstenite::client::IntoClientRequest;
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use super::wire;
use super::RemoteOptions;

/// Why a request got no reply.
#[derive(Debug)]
pub enum Failure {
    /// The connection failed (refused, closed, no reply in time): worth reconnecting.
    Transport(String),
    /// The server answered something that is not the protocol, or reported an error.
    Protocol(String),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Transport(s) | Failure::Protocol(s) => f.write_str(s),
        }
    }
}

/// An open connection and the metadata the server sent on it.
pub struct Connection {
    ws: WebSocket<TcpStream>,
    metadata: String,
    timeout: Duration,
}

impl std::fmt::Debug for Connection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Connection")
            .field("metadata", &self.metadata)
            .finish_non_exhaustive()
    }
}

fn io_failure(what: &str, e: &std::io::Error, timeout: Duration) -> Failure {
    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) {
        Failure::Transport(format!(
            "{what}: no answer within {:.1} s",
            timeout.as_secs_f64()
        ))
    } else {
        Failure::Transport(format!("{what}: {e}"))
    }
}

fn ws_failure(what: &str, e: tungstenite::Error, timeout: Duration) -> Failure {
    match e {
        tungstenite::Error::Io(io) => io_failure(what, &io, timeout),
        tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed => {
            Failure::Transport(format!("{what}: the server closed the connection"))
        }
        tungstenite::Error::Protocol(p) => {
            Failure::Transport(format!("{what}: websocket protocol error ({p})"))
        }
        other => Failure::Protocol(format!("{what}: {other}")),
    }
}

impl Connection {
    /// Connects to `options.url` and reads the server's metadata, all within the connect
    /// timeout.
    pub fn open(options: &RemoteOptions, api_key: Option<&str>) -> Result<Connection, Failure> {
        let url = &options.url;
        let t = options.connect_timeout;
        let mut request = url
            .as_str()
            .into_client_request()
            .map_err(|e| Failure::Protocol(format!("not a websocket URL ({e})")))?;
        if request.uri().scheme_str() != Some("ws") {
            return Err(Failure::Protocol(
                "only ws:// is spoken (for wss://, put a TLS-terminating proxy in front)".into(),
            ));
        }
        let host = request
            .uri()
            .host()
            .ok_or_else(|| Failure::Protocol("the URL has no host".into()))?
            .trim_matches(|c| c == '[' || c == ']')
            .to_string();
        let port = request.uri().port_u16().unwrap_or(80);
        if let Some(key) = api_key {
            let value = format!("Api-Key {key}")
                .parse()
                .map_err(|_| Failure::Protocol("the API key is not a valid header value".into()))?;
            request.headers_mut().insert("Authorization", value);
        }
        let addrs: Vec<_> = (host.as_str(), port)
            .to_socket_addrs()
            .map_err(|e| Failure::Transport(format!("cannot resolve {host}: {e}")))?
            .collect();
        let mut last = None;
        let mut stream = None;
        for addr in &addrs {
            match TcpStream::connect_timeout(addr, t) {
                Ok(s) => {
                    stream = Some(s);
                    break;
                }
                Err(e) => last = Some(io_failure("connecting", &e, t)),
            }
        }
        let stream = stream.ok_or_else(|| {
            last.unwrap_or_else(|| Failure::Transport(format!("{host} has no address")))
        })?;
        let setup = |e: std::io::Error| io_failure("connecting", &e, t);
        stream.set_read_timeout(Some(t)).map_err(setup)?;
        stream.set_write_timeout(Some(t)).map_err(setup)?;
        stream.set_nodelay(true).map_err(setup)?;
        let config = WebSocketConfig::default().max_message_size(Some(256 << 20));
        let (mut ws, _) = tungstenite::client::client_with_config(request, stream, Some(config))
            .map_err(|e| match e {
                tungstenite::HandshakeError::Failure(e) => ws_failure("the handshake", e, t),
                tungstenite::HandshakeError::Interrupted(_) => Failure::Transport(format!(
                    "the handshake: no answer within {:.1} s",
                    t.as_secs_f64()
                )),
            })?;
        let bytes = read_binary(&mut ws, "the server's metadata", t)?;
        let metadata = wire::decode(&bytes)
            .map_err(|e| Failure::Protocol(format!("the server's metadata: {e}")))?
            .to_string();
        let rt = options.timeout;
        ws.get_mut()
            .set_read_timeout(Some(rt))
            .map_err(|e| io_failure("connecting", &e, rt))?;
        ws.get_mut()
            .set_write_timeout(Some(rt))
            .map_err(|e| io_failure("connecting", &e, rt))?;
        Ok(Connection {
            ws,
            metadata,
            timeout: rt,
        })
    }

    /// The metadata the server sent when the connection opened.
    pub fn metadata(&self) -> &str {
        &self.metadata
    }

    /// Sends one request and reads its reply.
    pub fn infer(&mut self, request: &[u8]) -> Result<rmpv::Value, Failure> {
        let t = self.timeout;
        self.ws
            .send(Message::Binary(request.to_vec().into()))
            .map_err(|e| ws_failure("sending the observation", e, t))?;
        let bytes = read_binary(&mut self.ws, "the reply", t)?;
        wire::decode(&bytes).map_err(|e| Failure::Protocol(format!("the reply: {e}")))
    }
}

/// The next binary message; a text message is the server's error report.
fn read_binary(ws: &mut WebSocket<TcpStream>, what: &str, t: Duration) -> Result<Vec<u8>, Failure> {
    loop {
        match ws.read().map_err(|e| ws_failure(what, e, t))? {
            Message::Binary(b) => return Ok(b.to_vec()),
            Message::Text(text) => {
                let text = text.as_str();
                let shown: String = text.chars().take(2000).collect();
                return Err(Failure::Protocol(format!(
                    "the server reported an error instead of {what}:\n{shown}"
                )));
            }
            Message::Close(frame) => {
                let why = frame
                    .map(|f| format!(" ({})", f.reason))
                    .unwrap_or_default();
                return Err(Failure::Transport(format!(
                    "{what}: the server closed the connection{why}"
                )));
            }
            // Pings are answered by tungstenite on the next write; frames are never returned.
            Message::Ping(_) | Message::Pong(_) | Message::Frame(_) => {}
        }
    }
}
