//! Zenoh endpoints as the bench's flags and scenario keys take them: `PROTOCOL/ADDRESS`
//! of a transport this build has, `HOST:PORT` for tcp and udp (checked here, before Zenoh,
//! whose own error for a bad one is a debug dump).

/// Transports this build of Zenoh has.
pub const TRANSPORTS: [&str; 3] = ["tcp", "udp", "unixsock-stream"];

/// Checks `endpoint`; the error says what is wrong with it.
pub fn check(endpoint: &str) -> Result<(), String> {
    let bad = |why: &str| {
        format!("`{endpoint}` is not a Zenoh endpoint ({why}; expected PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447)")
    };
    let (proto, addr) = endpoint.split_once('/').ok_or_else(|| bad("no protocol"))?;
    if !TRANSPORTS.contains(&proto) {
        return Err(bad(&format!("protocol `{proto}` is not one of {}", TRANSPORTS.join(", "))));
    }
    let addr = addr.split(['?', '#']).next().unwrap_or_default();
    if proto != "unixsock-stream" {
        let (host, port) = addr.rsplit_once(':').ok_or_else(|| bad("no port"))?;
        if host.is_empty() || port.parse::<u16>().is_err() {
            return Err(bad("the address must be HOST:PORT with a port of 0-65535"));
        }
    } else if addr.is_empty() {
        return Err(bad("no socket path"));
    }
    Ok(())
}
