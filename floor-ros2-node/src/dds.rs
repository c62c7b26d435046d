//! The wire: ROS 2 topics over DDS (RTPS, the protocol of the default `rmw_fastrtps_cpp` and
//! of `rmw_cyclonedds_cpp`) through RustDDS, carrying floor-ros2's messages in floor-ros2's
//! own CDR.
//!
//! [`Participant`] is one DDS domain participant; [`Participant::publisher`] and
//! [`Participant::subscription`] open a ROS 2 topic as `rmw` names it on the wire
//! (`/floor/pose` is the DDS topic `rt/floor/pose` of type
//! `geometry_msgs::msg::dds_::PoseWithCovarianceStamped_`). [`Network`] says where the
//! participant may talk; [`Network::Loopback`] keeps every packet on `127.0.0.1`.

use core::{fmt, marker::PhantomData};
use std::{
    convert::Infallible,
    net::{IpAddr, Ipv4Addr, SocketAddr},
    sync::atomic::{AtomicUsize, Ordering},
    time::Duration,
};

use floor_ros2::{CdrError, Message, cdr::HEADER_LE};
use rustdds::{
    DataWriterStatus, DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder,
    RepresentationIdentifier, StatusEvented, TopicDescription, TopicKind,
    bytes::Bytes,
    mio1::{Events, Interest, Poll, Registry, Token},
    no_key::{self, Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter},
    policy,
};

/// Which network interfaces a participant uses.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Network {
    /// Only `127.0.0.1`, and no multicast at all: peers on this host are found by unicast
    /// SPDP to the well-known discovery ports of participants 0 to 11 of the domain on
    /// `127.0.0.1`, and only `127.0.0.1` locators are announced. What `ROS_LOCALHOST_ONLY=1`
    /// (Humble) and `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy) ask of a ROS 2 node.
    /// The default: nothing leaves the machine unless asked for.
    ///
    /// [`Participant::new`] refuses it where the interface holding `127.0.0.1` is
    /// multicast-capable (`ip link set lo multicast on` on Linux; macOS's `lo0`), since
    /// RustDDS would join the SPDP multicast group and send on it there.
    #[default]
    Loopback,
    /// Standard DDS discovery on every interface: SPDP multicast to `239.255.0.1`, unicast
    /// locators of every IPv4 interface. What a ROS 2 node does by default
    /// (`ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`).
    AllInterfaces,
    /// Standard DDS discovery restricted to the interfaces with these addresses: multicast
    /// joined and sent on those interfaces only, and only their addresses announced.
    Interfaces(Vec<IpAddr>),
}

/// Delivery guarantee of an endpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reliability {
    /// Send once, no acknowledgement: what sensor streams use. A best-effort reader also
    /// matches reliable writers.
    BestEffort,
    /// Acknowledged and repaired; a reliable reader matches only reliable writers.
    Reliable,
}

/// Whether late joiners get old samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Only samples written after the reader matched.
    Volatile,
    /// The writer keeps its last `depth` samples for readers that join later (`/tf_static`,
    /// maps).
    TransientLocal,
}

/// The QoS of one endpoint, in ROS 2's terms (history is always keep-last).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Best effort or reliable.
    pub reliability: Reliability,
    /// Volatile or transient-local.
    pub durability: Durability,
    /// Keep-last depth.
    pub depth: u16,
}

impl Qos {
    /// rclcpp's `SensorDataQoS`: best effort, volatile, keep last `depth` (rclcpp uses 5).
    pub const fn sensor_data(depth: u16) -> Self {
        Self {
            reliability: Reliability::BestEffort,
            durability: Durability::Volatile,
            depth,
        }
    }

    /// rclcpp's default QoS: reliable, volatile, keep last `depth` (rclcpp uses 10).
    pub const fn reliable(depth: u16) -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth,
        }
    }

    /// How long a reliable write may block on a full send window (rmw's default, 100 ms).
    pub const MAX_BLOCKING: Duration = Duration::from_millis(100);

    fn policies(&self) -> QosPolicies {
        let builder = QosPolicyBuilder::new()
            .history(policy::History::KeepLast {
                depth: i32::from(self.depth.max(1)),
            })
            .durability(match self.durability {
                Durability::Volatile => policy::Durability::Volatile,
                Durability::TransientLocal => policy::Durability::TransientLocal,
            });
        match self.reliability {
            Reliability::BestEffort => builder.best_effort(),
            Reliability::Reliable => builder.reliable(rustdds::Duration::from_millis(
                Self::MAX_BLOCKING.as_millis() as i64,
            )),
        }
        .build()
    }
}

/// Why the transport failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum TransportError {
    /// A topic name ROS 2 would not accept.
    BadTopicName(String),
    /// [`Network::Loopback`] on a host whose loopback interface (named here) is
    /// multicast-capable: RustDDS would join the SPDP multicast group on it.
    LoopbackMulticast(String),
    /// RustDDS could not create an entity (sockets, ports, its threads).
    Create(String),
    /// RustDDS could not write or read a sample.
    Io(String),
}

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadTopicName(name) => write!(f, "`{name}` is not a valid ROS 2 topic name"),
            Self::LoopbackMulticast(iface) => write!(
                f,
                "loopback-only networking asked for, but the loopback interface `{iface}` is \
                 multicast-capable and DDS discovery would multicast on it"
            ),
            Self::Create(e) => write!(f, "cannot create the DDS entity: {e}"),
            Self::Io(e) => write!(f, "DDS transfer failed: {e}"),
        }
    }
}

impl std::error::Error for TransportError {}

/// Why a received sample is not a message.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReceiveError {
    /// The payload is not a valid CDR encoding of the topic's type.
    Malformed(CdrError),
    /// RustDDS could not read the sample.
    Transport(TransportError),
}

impl fmt::Display for ReceiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Malformed(e) => write!(f, "malformed message: {e}"),
            Self::Transport(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ReceiveError {}

/// The DDS topic of a ROS 2 topic name: `rt` and the absolute name (a relative name is
/// taken relative to `/`, the node's namespace).
///
/// # Errors
/// [`TransportError::BadTopicName`] for an empty name, a character other than ASCII
/// letters, digits, `_` and `/`, a token starting with a digit, an empty token (`//`) or a
/// trailing `/`.
pub fn dds_topic_name(ros_name: &str) -> Result<String, TransportError> {
    let bad = || TransportError::BadTopicName(ros_name.to_owned());
    let absolute = ros_name.strip_prefix('/').unwrap_or(ros_name);
    if absolute.is_empty() {
        return Err(bad());
    }
    for token in absolute.split('/') {
        let valid = token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && token.chars().next().is_some_and(|c| !c.is_ascii_digit());
        if !valid {
            return Err(bad());
        }
    }
    Ok(format!("rt/{absolute}"))
}

/// The DDS type name `rmw` gives a ROS 2 message type: `package::msg::dds_::Type_`.
pub fn dds_type_name<M: Message>() -> String {
    let name = M::DEFINITION.name;
    match name.split_once('/') {
        Some((package, ty)) => format!("{package}::msg::dds_::{ty}_"),
        None => format!("{name}_"),
    }
}

/// One DDS domain participant, the part of a ROS 2 process that speaks on the network.
pub struct Participant {
    dp: DomainParticipant,
    publisher: rustdds::Publisher,
    subscriber: rustdds::Subscriber,
}

impl fmt::Debug for Participant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Participant")
            .field("domain_id", &self.dp.domain_id())
            .field("participant_id", &self.dp.participant_id())
            .finish()
    }
}

impl Participant {
    /// Joins DDS domain `domain_id` (`ROS_DOMAIN_ID`; 0 to 232, ROS 2 recommends 0 to 101
    /// on Linux so that the ports stay below the ephemeral range) on `network`.
    ///
    /// # Errors
    /// [`TransportError::LoopbackMulticast`] (see [`Network::Loopback`]);
    /// [`TransportError::Create`] if the sockets or RustDDS's threads cannot be had.
    pub fn new(domain_id: u16, network: &Network) -> Result<Self, TransportError> {
        let builder = DomainParticipantBuilder::new(domain_id);
        let builder = match network {
            Network::Loopback => {
                if let Some(iface) = multicast_loopback_interface() {
                    return Err(TransportError::LoopbackMulticast(iface));
                }
                // Multicast is joined and sent only on multicast-capable interfaces whose
                // address is in this list; Linux's `lo` is not multicast-capable, so none.
                // Unicast locators are announced for these addresses only, and
                // `same_host_loopback` (RustDDS's default) sends SPDP to 127.0.0.1.
                builder
                    .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
                    .same_host_loopback(true)
            }
            Network::AllInterfaces => builder,
            Network::Interfaces(addrs) => builder.with_only_networks(addrs.iter().copied()),
        };
        let dp = builder.build().map_err(create_error)?;
        let qos = QosPolicyBuilder::new().build();
        let publisher = dp.create_publisher(&qos).map_err(create_error)?;
        let subscriber = dp.create_subscriber(&qos).map_err(create_error)?;
        log::info!(
            "DDS participant {} in domain {domain_id}, network {network:?}",
            dp.participant_id()
        );
        Ok(Self {
            dp,
            publisher,
            subscriber,
        })
    }

    /// The DDS domain.
    pub fn domain_id(&self) -> u16 {
        self.dp.domain_id()
    }

    /// The DDS topic of the ROS 2 topic `topic` carrying `M`.
    fn topic<M: Message>(
        &self,
        topic: &str,
        policies: &QosPolicies,
    ) -> Result<rustdds::Topic, TransportError> {
        self.dp
            .create_topic(
                dds_topic_name(topic)?,
                dds_type_name::<M>(),
                policies,
                TopicKind::NoKey,
            )
            .map_err(create_error)
    }

    /// A writer of `M` on the ROS 2 topic `topic`.
    ///
    /// # Errors
    /// [`TransportError::BadTopicName`], [`TransportError::Create`].
    pub fn publisher<M: Message>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Publisher<M>, TransportError> {
        let policies = qos.policies();
        let topic = self.topic::<M>(topic, &policies)?;
        let writer = self
            .publisher
            .create_datawriter_no_key::<M, CdrAdapter<M>>(&topic, Some(policies))
            .map_err(create_error)?;
        Ok(Publisher {
            writer,
            matched: AtomicUsize::new(0),
        })
    }

    /// A reader of `M` on the ROS 2 topic `topic`.
    ///
    /// # Errors
    /// [`TransportError::BadTopicName`], [`TransportError::Create`].
    pub fn subscription<M: Message + 'static>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Subscription<M>, TransportError> {
        let policies = qos.policies();
        let topic = self.topic::<M>(topic, &policies)?;
        let reader = self
            .subscriber
            .create_simple_datareader_no_key::<Decoded<M>, CdrAdapter<M>>(&topic, Some(policies))
            .map_err(create_error)?;
        Ok(Subscription { reader, poll: None })
    }

    /// Every locator (address and port) the readers and writers this participant has
    /// discovered, its own included, announce, unicast and multicast: under
    /// [`Network::Loopback`] all of them are `127.0.0.1` unicast unless a peer that is not
    /// loopback-only joined the domain.
    pub fn discovered_locators(&self) -> Vec<Locator> {
        let mut out = Vec::new();
        let mut push = |addrs: Vec<SocketAddr>, multicast: bool| {
            out.extend(addrs.into_iter().map(|addr| Locator { addr, multicast }));
        };
        // RustDDS's locator type is not public: go through its conversion to `SocketAddr`.
        for r in self.dp.discovered_readers() {
            let p = r.reader_proxy;
            push(
                p.unicast_locator_list
                    .into_iter()
                    .map(SocketAddr::from)
                    .collect(),
                false,
            );
            push(
                p.multicast_locator_list
                    .into_iter()
                    .map(SocketAddr::from)
                    .collect(),
                true,
            );
        }
        for w in self.dp.discovered_writers() {
            let p = w.writer_proxy;
            push(
                p.unicast_locator_list
                    .into_iter()
                    .map(SocketAddr::from)
                    .collect(),
                false,
            );
            push(
                p.multicast_locator_list
                    .into_iter()
                    .map(SocketAddr::from)
                    .collect(),
                true,
            );
        }
        out
    }
}

/// An announced locator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Locator {
    /// Address and port.
    pub addr: SocketAddr,
    /// Announced as a multicast locator.
    pub multicast: bool,
}

fn create_error(e: impl fmt::Display) -> TransportError {
    TransportError::Create(e.to_string())
}

/// The name of an interface RustDDS would join and send multicast on under
/// `with_only_networks([127.0.0.1])`: multicast-capable and holding `127.0.0.1`. From the
/// same interface list RustDDS reads (netdev), in this process's network namespace.
fn multicast_loopback_interface() -> Option<String> {
    netdev::get_interfaces()
        .into_iter()
        .find(|iface| {
            iface.is_multicast()
                && iface
                    .ipv4
                    .iter()
                    .any(|net| net.addr() == Ipv4Addr::LOCALHOST)
        })
        .map(|iface| iface.name)
}

/// A writer of one topic.
pub struct Publisher<M: Message> {
    writer: no_key::DataWriter<M, CdrAdapter<M>>,
    /// Matched readers, from the writer's `PublicationMatched` events.
    matched: AtomicUsize,
}

impl<M: Message> fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.writer.topic().name())
            .field("matched", &self.matched)
            .finish()
    }
}

impl<M: Message> Publisher<M> {
    /// Sends one message (a reliable writer blocks for at most [`Qos::MAX_BLOCKING`] on a
    /// full send window).
    ///
    /// # Errors
    /// [`TransportError::Io`] if RustDDS refuses the sample (send window still full, its
    /// thread gone).
    pub fn publish(&self, message: M) -> Result<(), TransportError> {
        self.writer
            .write(message, None)
            .map_err(|e| TransportError::Io(e.to_string()))
    }

    /// How many readers this writer has matched (as of the writer's last status event).
    pub fn matched_subscriptions(&self) -> usize {
        while let Some(status) = self.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = status {
                let count = usize::try_from(current.count()).unwrap_or(0);
                self.matched.store(count, Ordering::Relaxed);
            }
        }
        self.matched.load(Ordering::Relaxed)
    }
}

/// A reader of one topic.
pub struct Subscription<M: Message + 'static> {
    reader: no_key::SimpleDataReader<Decoded<M>, CdrAdapter<M>>,
    poll: Option<Poll>,
}

impl<M: Message + 'static> fmt::Debug for Subscription<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscription")
            .field("guid", &self.reader.guid())
            .finish()
    }
}

impl<M: Message + 'static> Subscription<M> {
    /// The next received sample, if one is waiting.
    pub fn take(&self) -> Option<Result<M, ReceiveError>> {
        self.reader.drain_read_notifications();
        match self.reader.try_take_one() {
            Ok(Some(change)) => Some(change.into_value().map_err(ReceiveError::Malformed)),
            Ok(None) => None,
            Err(e) => Some(Err(ReceiveError::Transport(TransportError::Io(
                e.to_string(),
            )))),
        }
    }

    /// The next sample, waiting up to `timeout` for one; `None` if none came.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Option<Result<M, ReceiveError>> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(sample) = self.take() {
                return Some(sample);
            }
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return None;
            }
            if self.poll.is_none() {
                let poll = match Poll::new() {
                    Ok(poll) => poll,
                    Err(e) => {
                        return Some(Err(ReceiveError::Transport(TransportError::Io(
                            e.to_string(),
                        ))));
                    }
                };
                if let Err(e) =
                    poll.registry()
                        .register(&mut self.reader, Token(0), Interest::READABLE)
                {
                    return Some(Err(ReceiveError::Transport(TransportError::Io(
                        e.to_string(),
                    ))));
                }
                self.poll = Some(poll);
            }
            if let Some(poll) = self.poll.as_mut() {
                let mut events = Events::with_capacity(4);
                // An error (EINTR) just loops.
                let _ = poll.poll(&mut events, Some(left));
            }
        }
    }

    /// Registers the reader with a node's poll.
    pub(crate) fn register(&mut self, registry: &Registry, token: Token) -> std::io::Result<()> {
        registry.register(&mut self.reader, token, Interest::READABLE)
    }
}

/// What a reader stores: the message, or why its bytes are not one. Decoding never fails
/// towards RustDDS, so a malformed sample is taken out of the reader like any other and
/// reported.
type Decoded<M> = Result<M, CdrError>;

/// Connects floor-ros2's CDR to RustDDS's readers and writers.
struct CdrAdapter<M>(PhantomData<fn() -> M>);

impl<M: Message> SerializerAdapter<M> for CdrAdapter<M> {
    type Error = Infallible;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &M) -> Result<Bytes, Infallible> {
        // RustDDS writes the encapsulation header itself; the body's alignment counts from
        // after the header on both sides, so the bytes go out unchanged.
        Ok(Bytes::from(value.to_cdr()).slice(HEADER_LE.len()..))
    }
}

impl<M: Message> DeserializerAdapter<Decoded<M>> for CdrAdapter<M> {
    type Error = Infallible;
    type Decoded = Decoded<M>;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: Decoded<M>) -> Decoded<M> {
        decoded
    }
}

impl<M: Message> DefaultDecoder<Decoded<M>> for CdrAdapter<M> {
    type Decoder = CdrDecoder<M>;
    const DECODER: CdrDecoder<M> = CdrDecoder(PhantomData);
}

/// Decodes one payload (without its encapsulation header) with floor-ros2's reader.
struct CdrDecoder<M>(PhantomData<fn() -> M>);

impl<M> Clone for CdrDecoder<M> {
    fn clone(&self) -> Self {
        Self(PhantomData)
    }
}

impl<'de, M: Message> Decode<'de, Decoded<M>> for CdrDecoder<M> {
    type Error = Infallible;

    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<Decoded<M>, Infallible> {
        // floor-ros2 reads a whole serialized message, header first: put it back.
        let header = if encoding == RepresentationIdentifier::CDR_BE {
            [0x00, 0x00, 0x00, 0x00]
        } else {
            HEADER_LE
        };
        let mut bytes = Vec::with_capacity(header.len() + input.len());
        bytes.extend_from_slice(&header);
        bytes.extend_from_slice(input);
        Ok(M::from_cdr(&bytes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use floor_ros2::msg::{Image, PoseWithCovarianceStamped, TfMessage};

    #[test]
    fn names_as_rmw_puts_them_on_the_wire() {
        assert_eq!(dds_topic_name("/floor/pose").unwrap(), "rt/floor/pose");
        assert_eq!(dds_topic_name("tf").unwrap(), "rt/tf");
        for bad in ["", "/", "/a//b", "/a/", "/1a", "/a b", "/a-b"] {
            assert!(dds_topic_name(bad).is_err(), "{bad:?}");
        }
        assert_eq!(
            dds_type_name::<PoseWithCovarianceStamped>(),
            "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"
        );
        assert_eq!(
            dds_type_name::<TfMessage>(),
            "tf2_msgs::msg::dds_::TFMessage_"
        );
        assert_eq!(dds_type_name::<Image>(), "sensor_msgs::msg::dds_::Image_");
    }

    #[test]
    fn adapter_round_trip_and_malformed_input() {
        let msg = Image {
            width: 2,
            height: 1,
            step: 2,
            encoding: "mono8".into(),
            data: vec![1, 2],
            ..Image::default()
        };
        let body = CdrAdapter::<Image>::to_bytes(&msg).unwrap();
        assert_eq!(&body[..], &msg.to_cdr()[4..]);
        let back = CdrDecoder::<Image>(PhantomData)
            .decode_bytes(&body, RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(back.unwrap(), msg);
        let cut = CdrDecoder::<Image>(PhantomData)
            .decode_bytes(&body[..body.len() - 1], RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert!(cut.is_err());
    }
}
