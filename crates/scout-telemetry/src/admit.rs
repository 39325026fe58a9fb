//! Who may open a dashboard connection: at most `max_connections` at once, HTTP and WebSocket
//! together, and at most `max_connections_per_ip` from one client. A plain book of counts with
//! no I/O: the server asks it on every accept and tells it when a connection ends.
//!
//! A client is its IPv4 address, or the /64 prefix of its IPv6 address: one host on an IPv6
//! network can pick any address of its /64, so counting single addresses would not hold it.

use std::collections::HashMap;
use std::fmt;
use std::net::{IpAddr, Ipv6Addr};

/// Why a connection was closed at once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The server has all the connections it may have.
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
                 (telemetry.max_connections)"
            ),
            Self::ClientFull { client, max } => write!(
                f,
                "{client} has {max} dashboard connections open, the most one client may have \
                 (telemetry.max_connections_per_ip)"
            ),
        }
    }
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

/// The open connections, in total and by client.
#[derive(Debug, Clone)]
pub struct Admission {
    max_total: u32,
    max_per_client: u32,
    total: u32,
    /// Only clients with open connections: an entry goes when its last connection does, so
    /// the map holds at most `max_total` entries.
    by_client: HashMap<IpAddr, u32>,
}

impl Admission {
    /// A book that admits up to `max_total` connections, `max_per_client` per client (both at
    /// least one).
    pub fn new(max_total: u32, max_per_client: u32) -> Self {
        Self {
            max_total: max_total.max(1),
            max_per_client: max_per_client.max(1),
            total: 0,
            by_client: HashMap::new(),
        }
    }

    /// Counts a new connection from `peer`, or says why it must be closed.
    pub fn admit(&mut self, peer: IpAddr) -> Result<(), Refusal> {
        let client = client_of(peer);
        let of_client = self.by_client.get(&client).copied().unwrap_or(0);
        if of_client >= self.max_per_client {
            return Err(Refusal::ClientFull {
                client,
                max: self.max_per_client,
            });
        }
        if self.total >= self.max_total {
            return Err(Refusal::ServerFull {
                max: self.max_total,
            });
        }
        self.total += 1;
        self.by_client.insert(client, of_client + 1);
        Ok(())
    }

    /// Forgets one connection of `peer` (admitted before).
    pub fn release(&mut self, peer: IpAddr) {
        let client = client_of(peer);
        if let Some(n) = self.by_client.get_mut(&client) {
            *n -= 1;
            if *n == 0 {
                self.by_client.remove(&client);
            }
            self.total = self.total.saturating_sub(1);
        }
    }

    /// Connections open now.
    pub fn open(&self) -> u32 {
        self.total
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
    fn a_client_gets_its_share_and_the_server_its_total() {
        let mut book = Admission::new(5, 3);
        for _ in 0..3 {
            book.admit(ip("10.0.0.1")).unwrap();
        }
        let e = book.admit(ip("10.0.0.1")).unwrap_err();
        assert_eq!(e.kind(), "max_connections_per_ip");
        assert!(e.to_string().contains("10.0.0.1 has 3"), "{e}");
        book.admit(ip("10.0.0.2")).unwrap();
        book.admit(ip("10.0.0.3")).unwrap();
        let e = book.admit(ip("10.0.0.4")).unwrap_err();
        assert_eq!(e, Refusal::ServerFull { max: 5 });
        assert!(e.to_string().contains("telemetry.max_connections"), "{e}");
        assert_eq!((book.open(), book.clients()), (5, 3));
        book.release(ip("10.0.0.1"));
        assert_eq!(book.open_from(ip("10.0.0.1")), 2);
        book.admit(ip("10.0.0.4")).unwrap();
    }

    #[test]
    fn released_clients_leave_no_entry() {
        let mut book = Admission::new(100, 100);
        for i in 0..50u8 {
            book.admit(IpAddr::from([10, 0, 0, i])).unwrap();
        }
        for i in 0..50u8 {
            book.release(IpAddr::from([10, 0, 0, i]));
        }
        assert_eq!((book.open(), book.clients()), (0, 0));
        // A release without an admission changes nothing.
        book.release(ip("10.9.9.9"));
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
        assert!(book.admit(ip("127.0.0.2")).is_err());
    }
}
