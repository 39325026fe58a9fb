//! Who may open a dashboard connection: at most `max_connections` at once, HTTP and WebSocket
//! together, and at most `max_connections_per_ip` from one client. A plain book with no I/O:
//! the server asks it on every accept, tells it when a request begins and ends, and when a
//! connection closes.
//!
//! When the server is full, a new connection takes the place of the one that has waited
//! longest without a request in progress (a half-sent header, a keep-alive connection gone
//! idle), and is refused only when every connection is busy. So connections that are held
//! open without being used cannot lock out a client that sends a request, such as an e-stop.
//! A WebSocket, once upgraded, is busy for good.
//!
//! A client is its IPv4 address, or the /64 prefix of its IPv6 address: one host on an IPv6
//! network can pick any address of its /64, so counting single addresses would not hold it.

use std::collections::HashMap;
use std::fmt;
use std::net::{IpAddr, Ipv6Addr};

/// One admitted connection.
pub type ConnId = u64;

/// Why a connection was closed at once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The server has all the connections it may have, and every one is busy.
    ServerFull { max: u32 },
    /// This client has its share.
    ClientFull { client: IpAddr, max: u32 },
}

impl Refusal {
    /// The counter kind in `TelemetryHealth::connections_refused`: the config key at its limit.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::ServerFull { .. } => "max_connections",
            Self::ClientFull { .. } => "max_connections_per_ip",
        }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ServerFull { max } => write!(
                f,
                "the dashboard has {max} connections open, the most allowed \
                 (telemetry.max_connections), and each is busy with a request or a WebSocket"
            ),
            Self::ClientFull { client, max } => write!(
                f,
                "{client} has {max} dashboard connections open, the most one client may have \
                 (telemetry.max_connections_per_ip)"
            ),
        }
    }
}

/// A new connection's place: its id, and the connection it displaced, which must be closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Admitted {
    pub id: ConnId,
    pub displaced: Option<ConnId>,
}

/// The client a peer address counts as.
pub fn client_of(ip: IpAddr) -> IpAddr {
    match ip.to_canonical() {
        IpAddr::V6(v6) => {
            let prefix = u128::from(v6) & !((1u128 << 64) - 1);
            IpAddr::V6(Ipv6Addr::from(prefix))
        }
        v4 => v4,
    }
}

#[derive(Debug, Clone)]
struct Entry {
    client: IpAddr,
    /// When the connection last had no request in progress (an order, not a time); `None`
    /// while it is busy.
    idle_since: Option<u64>,
}

/// The open connections, in total and by client.
#[derive(Debug, Clone)]
pub struct Admission {
    max_total: u32,
    max_per_client: u32,
    next_id: ConnId,
    /// Orders events, so "waited longest" needs no clock.
    tick: u64,
    entries: HashMap<ConnId, Entry>,
    /// Only clients with open connections: an entry goes when its last connection does, so
    /// both maps hold at most `max_total` entries.
    by_client: HashMap<IpAddr, u32>,
}

impl Admission {
    /// A book that admits up to `max_total` connections, `max_per_client` per client (both at
    /// least one).
    pub fn new(max_total: u32, max_per_client: u32) -> Self {
        Self {
            max_total: max_total.max(1),
            max_per_client: max_per_client.max(1),
            next_id: 0,
            tick: 0,
            entries: HashMap::new(),
            by_client: HashMap::new(),
        }
    }

    fn tick(&mut self) -> u64 {
        self.tick += 1;
        self.tick
    }

    /// Counts a new connection from `peer` (idle until its first request), or says why it
    /// must be closed. When full, it takes the place of the connection idle longest.
    pub fn admit(&mut self, peer: IpAddr) -> Result<Admitted, Refusal> {
        let client = client_of(peer);
        if self.open_from(peer) >= self.max_per_client {
            return Err(Refusal::ClientFull {
                client,
                max: self.max_per_client,
            });
        }
        let displaced = if self.open() >= self.max_total {
            let oldest = self
                .entries
                .iter()
                .filter_map(|(id, e)| e.idle_since.map(|t| (t, *id)))
                .min()
                .map(|(_, id)| id);
            let Some(victim) = oldest else {
                return Err(Refusal::ServerFull {
                    max: self.max_total,
                });
            };
            self.release(victim);
            Some(victim)
        } else {
            None
        };
        let id = self.next_id;
        self.next_id += 1;
        let idle_since = Some(self.tick());
        self.entries.insert(id, Entry { client, idle_since });
        *self.by_client.entry(client).or_insert(0) += 1;
        Ok(Admitted { id, displaced })
    }

    /// Connection `id` has a request in progress (or became a WebSocket): it keeps its place.
    pub fn busy(&mut self, id: ConnId) {
        if let Some(e) = self.entries.get_mut(&id) {
            e.idle_since = None;
        }
    }

    /// Connection `id` answered its request and waits for the next.
    pub fn idle(&mut self, id: ConnId) {
        let t = self.tick();
        if let Some(e) = self.entries.get_mut(&id) {
            e.idle_since = Some(t);
        }
    }

    /// Forgets connection `id` (closed, or displaced already: then nothing changes).
    pub fn release(&mut self, id: ConnId) {
        let Some(e) = self.entries.remove(&id) else {
            return;
        };
        if let Some(n) = self.by_client.get_mut(&e.client) {
            *n -= 1;
            if *n == 0 {
                self.by_client.remove(&e.client);
            }
        }
    }

    /// Connections open now.
    pub fn open(&self) -> u32 {
        u32::try_from(self.entries.len()).unwrap_or(u32::MAX)
    }

    /// Connections open now from `peer`'s client.
    pub fn open_from(&self, peer: IpAddr) -> u32 {
        self.by_client.get(&client_of(peer)).copied().unwrap_or(0)
    }

    /// Clients with connections open now.
    pub fn clients(&self) -> usize {
        self.by_client.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ip(s: &str) -> IpAddr {
        s.parse().unwrap()
    }

    #[test]
    fn a_client_gets_its_share() {
        let mut book = Admission::new(100, 3);
        let ids: Vec<_> = (0..3)
            .map(|_| book.admit(ip("10.0.0.1")).unwrap().id)
            .collect();
        let e = book.admit(ip("10.0.0.1")).unwrap_err();
        assert_eq!(e.kind(), "max_connections_per_ip");
        assert!(e.to_string().contains("10.0.0.1 has 3"), "{e}");
        book.admit(ip("10.0.0.2")).unwrap();
        book.release(ids[1]);
        assert_eq!(book.open_from(ip("10.0.0.1")), 2);
        assert_eq!(book.admit(ip("10.0.0.1")).unwrap().displaced, None);
    }

    #[test]
    fn when_full_the_connection_idle_longest_makes_room() {
        let mut book = Admission::new(3, 10);
        let a = book.admit(ip("10.0.0.1")).unwrap().id;
        let b = book.admit(ip("10.0.0.2")).unwrap().id;
        let c = book.admit(ip("10.0.0.3")).unwrap().id;
        book.busy(a);
        // b waited longest without a request.
        let d = book.admit(ip("10.0.0.4")).unwrap();
        assert_eq!(d.displaced, Some(b));
        assert_eq!((book.open(), book.open_from(ip("10.0.0.2"))), (3, 0));
        // a answered and went idle after c: c goes next.
        book.idle(a);
        assert_eq!(book.admit(ip("10.0.0.5")).unwrap().displaced, Some(c));
        // The displaced connection's own release later changes nothing.
        book.release(b);
        assert_eq!(book.open(), 3);
    }

    #[test]
    fn when_every_connection_is_busy_the_next_is_refused() {
        let mut book = Admission::new(2, 10);
        for peer in ["10.0.0.1", "10.0.0.2"] {
            let id = book.admit(ip(peer)).unwrap().id;
            book.busy(id);
        }
        let e = book.admit(ip("10.0.0.3")).unwrap_err();
        assert_eq!(e, Refusal::ServerFull { max: 2 });
        assert!(e.to_string().contains("telemetry.max_connections"), "{e}");
    }

    #[test]
    fn released_clients_leave_no_entry() {
        let mut book = Admission::new(100, 100);
        let ids: Vec<_> = (0..50u8)
            .map(|i| book.admit(IpAddr::from([10, 0, 0, i])).unwrap().id)
            .collect();
        for id in ids {
            book.release(id);
        }
        assert_eq!((book.open(), book.clients()), (0, 0));
        book.release(12345);
        assert_eq!(book.open(), 0);
    }

    #[test]
    fn an_ipv6_host_counts_once_for_its_whole_prefix() {
        let mut book = Admission::new(100, 2);
        book.admit(ip("2001:db8:1:2::1")).unwrap();
        book.admit(ip("2001:db8:1:2:ffff::9")).unwrap();
        assert_eq!(
            book.admit(ip("2001:db8:1:2:abcd::1")).unwrap_err().kind(),
            "max_connections_per_ip"
        );
        book.admit(ip("2001:db8:1:3::1")).unwrap();
        // An IPv4 client seen through an IPv6 socket is the same client.
        book.admit(ip("192.0.2.7")).unwrap();
        book.admit(ip("::ffff:192.0.2.7")).unwrap();
        assert!(book.admit(ip("192.0.2.7")).is_err());
    }

    #[test]
    fn zero_limits_still_admit_one() {
        let mut book = Admission::new(0, 0);
        book.admit(ip("127.0.0.1")).unwrap();
        assert!(book.admit(ip("127.0.0.1")).is_err());
    }
}
