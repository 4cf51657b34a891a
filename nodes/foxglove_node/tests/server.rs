//! The WebSocket server alone (no DDS), from a tokio-tungstenite client:
//! a client slower than the events loses the oldest, and every event is
//! either delivered (in order) or counted as dropped; the other channel's
//! events are never sent to a client that did not subscribe; the server
//! stops with clients connected.

use crl_msgs::RosMessage;
use foxglove_node::protocol::{self, Channel};
use foxglove_node::{Event, Server, ServerConfig};
use futures::{SinkExt, StreamExt};
use std::time::Duration;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

fn server(send_buffer: usize) -> Server {
    let t = crl_msgs::crl_msgs::msg::Progress::TYPE_NAME;
    let channels = vec![
        Channel::ros2(0, "/crl/learner/progress", t).expect("definition"),
        Channel::ros2(1, "/crl/distiller/progress", t).expect("definition"),
    ];
    let config = ServerConfig {
        address: "127.0.0.1:0".parse().expect("address"),
        name: "test".into(),
        metadata: Default::default(),
        channels,
        time: false,
        send_buffer,
    };
    Server::start(config).expect("server starts")
}

#[tokio::test(flavor = "current_thread")]
async fn a_slow_client_loses_the_oldest_events_and_every_event_is_delivered_or_counted() {
    let server = server(16);
    let mut req = format!("ws://{}", server.local_addr()).into_client_request().expect("request");
    req.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static(protocol::SUBPROTOCOL));
    let (mut ws, _) = tokio_tungstenite::connect_async(req).await.expect("connects");
    let text = |m: Option<Result<Message, _>>| match m {
        Some(Ok(Message::Text(t))) => serde_json::from_str::<serde_json::Value>(&t).expect("json"),
        other => panic!("expected a text message, got {other:?}"),
    };
    assert_eq!(text(ws.next().await)["op"], "serverInfo");
    let adv = text(ws.next().await);
    assert_eq!(adv["channels"].as_array().map(Vec::len), Some(2));
    ws.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":0}]}"#)).await.expect("send");
    // Let the subscription land before the burst.
    tokio::time::sleep(Duration::from_millis(200)).await;

    // A burst far larger than the 16-event ring, published from another thread
    // while this client does not read: the channel-0 events are numbered.
    const N: u64 = 20_000;
    let server = std::thread::spawn(move || {
        for i in 0..N {
            server.publish(Event::Message { channel: 0, receive_nanos: i, cdr: vec![0, 1, 0, 0, (i % 251) as u8] });
            server.publish(Event::Message { channel: 1, receive_nanos: i, cdr: vec![9] });
        }
        server
    })
    .join()
    .expect("publisher");
    tokio::time::sleep(Duration::from_millis(300)).await;

    let (mut got, mut warned) = (Vec::new(), Vec::new());
    while let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_millis(500), ws.next()).await {
        match m {
            Message::Binary(b) => {
                assert_eq!(b[0], protocol::OP_MESSAGE_DATA);
                assert_eq!(u32::from_le_bytes([b[1], b[2], b[3], b[4]]), 7, "only the subscribed channel, by its id");
                let i = u64::from_le_bytes(b[5..13].try_into().expect("8 bytes"));
                assert_eq!(&b[13..], &[0, 1, 0, 0, (i % 251) as u8]);
                got.push(i);
            }
            Message::Text(t) => warned.push(t.to_string()),
            _ => {}
        }
    }
    let stats = server.stop();
    assert!(got.windows(2).all(|w| w[1] > w[0]), "in order, no duplicates");
    // Channel 1's events passed through the same ring: what this client
    // did not get of either channel is the ring's drop count.
    let ch1_seen = 2 * N - stats.dropped - got.len() as u64;
    assert!(ch1_seen <= N, "{stats:?}, got {}", got.len());
    assert!(stats.dropped > 0, "the burst overran the 16-event ring: {stats:?}");
    assert_eq!(stats.messages_sent, got.len() as u64, "{stats:?}");
    assert!(warned.iter().any(|w| w.contains("dropped") && w.contains("\"level\":1")), "{warned:?}");
    assert_eq!((stats.clients, stats.refused, stats.client_errors), (1, 0, 0), "{stats:?}");
}

#[test]
fn the_server_stops_with_a_client_connected_and_frees_its_port() {
    let s = server(8);
    let addr = s.local_addr();
    let client = std::net::TcpStream::connect(addr).expect("tcp connect");
    let t0 = std::time::Instant::now();
    let stats = s.stop();
    assert!(t0.elapsed() < Duration::from_secs(8), "bounded: {:?}", t0.elapsed());
    drop(client);
    // The handshake never came: refused (or not yet counted when the stop won the race).
    assert!(stats.refused <= 1 && stats.clients == 0, "{stats:?}");
    std::net::TcpListener::bind(addr).expect("the port is free again");
}
