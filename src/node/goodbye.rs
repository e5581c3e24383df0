//! The participant's farewell that Fast DDS understands.
//!
//! On shutdown RustDDS 0.15 sends SPDP/SEDP disposes whose inline QoS carries only
//! `PID_STATUS_INFO`; the key travels in the key-only payload. Fast DDS takes the
//! instance of a key-only builtin sample from `PID_KEY_HASH` alone, finds none, and
//! ignores the dispose, so every rclpy peer keeps this node's endpoints matched until the
//! 50 s lease expires (a stopped node still "subscribed", a restarted one listed twice).
//! After the participant is gone, the node therefore sends one more SPDP
//! `DATA(p[UD])`, as Fast DDS itself writes it: key hash = the participant GUID, status
//! disposed + unregistered, payload = `PID_PARTICIPANT_GUID`. A peer that gets it drops
//! the participant and all its endpoints at once. It goes where RustDDS sends SPDP: the
//! domain's SPDP multicast group and the well-known unicast ports of the first
//! participant ids on 127.0.0.1 (RTPS 2.3 §9.6.1.1 port mapping).

use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};

/// RTPS 2.3 port mapping (§9.6.1.1): PB, DG, PG, d0, d1.
const PORT_BASE: u16 = 7400;
const DOMAIN_GAIN: u16 = 250;
const PARTICIPANT_GAIN: u16 = 2;
const D0: u16 = 0;
const D1: u16 = 10;
/// The default SPDP multicast group.
const SPDP_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 1);
/// Same-host participant ids probed by unicast (RustDDS probes 0..12).
const LOCAL_PARTICIPANTS: u16 = 12;

/// Entity ids of the SPDP builtin participant reader and writer.
const SPDP_READER: [u8; 4] = [0x00, 0x01, 0x00, 0xc7];
const SPDP_WRITER: [u8; 4] = [0x00, 0x01, 0x00, 0xc2];
/// RustDDS's vendor id (the farewell speaks for a RustDDS participant).
const VENDOR_RUSTDDS: [u8; 2] = [0x01, 0x12];
/// A sequence number above any the participant's own SPDP writer used, so a best-effort
/// reader that remembers the highest one still takes it.
const SEQUENCE_NUMBER: (i32, u32) = (0, 0x7fff_ffff);

const PID_SENTINEL: u16 = 0x0001;
const PID_PARTICIPANT_GUID: u16 = 0x0050;
const PID_KEY_HASH: u16 = 0x0070;
const PID_STATUS_INFO: u16 = 0x0071;

fn parameter(out: &mut Vec<u8>, pid: u16, value: &[u8]) {
    out.extend_from_slice(&pid.to_le_bytes());
    out.extend_from_slice(&(value.len() as u16).to_le_bytes());
    out.extend_from_slice(value);
}

/// The RTPS message: header, then one little-endian DATA submessage (flags E, Q, K).
pub fn participant_dispose(participant_guid: [u8; 16]) -> Vec<u8> {
    let mut body = Vec::with_capacity(100);
    body.extend_from_slice(&0u16.to_le_bytes()); // extraFlags
    body.extend_from_slice(&16u16.to_le_bytes()); // octetsToInlineQos
    body.extend_from_slice(&SPDP_READER);
    body.extend_from_slice(&SPDP_WRITER);
    body.extend_from_slice(&SEQUENCE_NUMBER.0.to_le_bytes());
    body.extend_from_slice(&SEQUENCE_NUMBER.1.to_le_bytes());
    parameter(&mut body, PID_KEY_HASH, &participant_guid);
    parameter(&mut body, PID_STATUS_INFO, &[0, 0, 0, 0b11]); // disposed | unregistered
    parameter(&mut body, PID_SENTINEL, &[]);
    body.extend_from_slice(&[0x00, 0x03, 0x00, 0x00]); // PL_CDR_LE, no options
    parameter(&mut body, PID_PARTICIPANT_GUID, &participant_guid);
    parameter(&mut body, PID_SENTINEL, &[]);

    let mut msg = Vec::with_capacity(24 + body.len());
    msg.extend_from_slice(b"RTPS");
    msg.extend_from_slice(&[2, 3]);
    msg.extend_from_slice(&VENDOR_RUSTDDS);
    msg.extend_from_slice(&participant_guid[..12]);
    msg.push(0x15); // DATA
    msg.push(0x01 | 0x02 | 0x08); // little-endian, inline QoS, key
    msg.extend_from_slice(&(body.len() as u16).to_le_bytes());
    msg.extend_from_slice(&body);
    msg
}

/// Where the farewell goes for `domain`, leaving out the participant's own port.
pub fn destinations(domain: u16, own_participant_id: u16) -> Vec<SocketAddrV4> {
    let base = PORT_BASE + DOMAIN_GAIN * domain;
    let mut to = vec![SocketAddrV4::new(SPDP_GROUP, base + D0)];
    to.extend(
        (0..LOCAL_PARTICIPANTS)
            .filter(|p| *p != own_participant_id)
            .map(|p| SocketAddrV4::new(Ipv4Addr::LOCALHOST, base + D1 + PARTICIPANT_GAIN * p)),
    );
    to
}

/// Sends the farewell; best effort (a peer that misses it waits for the lease).
pub fn send(domain: u16, own_participant_id: u16, participant_guid: [u8; 16]) {
    let msg = participant_dispose(participant_guid);
    // Any local address and port: the OS picks the interface for each destination.
    let socket = match UdpSocket::bind((Ipv4Addr::from([0, 0, 0, 0]), 0)) {
        Ok(s) => s,
        Err(e) => {
            tracing::debug!("participant farewell not sent: {e}");
            return;
        }
    };
    let _ = socket.set_multicast_loop_v4(true);
    let _ = socket.set_multicast_ttl_v4(1);
    for to in destinations(domain, own_participant_id) {
        if let Err(e) = socket.send_to(&msg, to) {
            tracing::debug!("participant farewell to {to}: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dispose_is_laid_out_as_rtps_2_3_says() {
        let guid: [u8; 16] = [
            0x01, 0x12, 0xaa, 0xbb, 0xcc, 0xdd, 0xee, 0xff, 0x10, 0x20, 0x30, 0x40, 0x00, 0x00,
            0x01, 0xc1,
        ];
        let g = guid.to_vec();
        // Written out by hand from RTPS 2.3 §8.3.3 (header), §9.4.5.3 (DATA), §9.6.2.2
        // (parameter lists) and §9.6.3.9 (status info).
        let mut want: Vec<u8> = b"RTPS".to_vec();
        want.extend([2, 3, 0x01, 0x12]);
        want.extend(&g[..12]);
        want.extend([0x15, 0x0b, 80, 0]); // DATA, E|Q|K, 80 octets follow
        want.extend([0, 0, 16, 0]); // extraFlags, octetsToInlineQos
        want.extend([0x00, 0x01, 0x00, 0xc7, 0x00, 0x01, 0x00, 0xc2]);
        want.extend([0, 0, 0, 0, 0xff, 0xff, 0xff, 0x7f]); // SN high, low
        want.extend([0x70, 0x00, 16, 0]);
        want.extend(&g);
        want.extend([0x71, 0x00, 4, 0, 0, 0, 0, 3]);
        want.extend([0x01, 0x00, 0, 0]);
        want.extend([0x00, 0x03, 0x00, 0x00]);
        want.extend([0x50, 0x00, 16, 0]);
        want.extend(&g);
        want.extend([0x01, 0x00, 0, 0]);
        assert_eq!(participant_dispose(guid), want);
    }

    #[test]
    fn it_goes_to_the_spdp_group_and_the_local_participant_ports() {
        let to = destinations(149, 1);
        // Domain 149: 7400 + 250*149 = 44650; participant p: 44660 + 2p.
        assert_eq!(to[0], "239.255.0.1:44650".parse().unwrap());
        assert_eq!(to[1], "127.0.0.1:44660".parse().unwrap());
        assert_eq!(to[2], "127.0.0.1:44664".parse().unwrap());
        assert_eq!(to.len(), 12);
        assert!(!to.contains(&"127.0.0.1:44662".parse().unwrap()));
    }
}
