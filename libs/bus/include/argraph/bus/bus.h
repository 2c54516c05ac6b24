#pragma once
// argraph::bus — daemonless shared-memory topics: loan / publish / take, wake-ups, waitsets.
//
// One POSIX shared-memory segment per topic, named after the graph (environment
// ARGRAPH_GRAPH, default "default") and the topic, created by whichever participant comes
// first with file mode 0600 (TopicOptions::mode). A segment holds a fixed ring of slots of
// `slot_bytes` each; a publisher loans a slot, writes the message in place and publishes; a
// subscriber takes a read-only view of the slot in place (zero copy) that stays valid until
// the Sample is destroyed. The segment records the message type name and schema hash; a
// mismatched participant gets Error::kTypeMismatch naming both types.
//
// Crash safety: a publisher killed mid-write never exposes a torn message (a slot becomes
// visible only by publish()); subscriber leases of dead processes are reclaimed; segments
// disappear when their last participant closes cleanly; clean_dead_segments() removes those
// whose participants all died.
//
// Thread-safety: Publisher, Subscriber and WaitSet objects are not thread-safe (use one per
// thread); different objects may be used from different threads and processes freely.
// Errors: every fallible call returns Result<T, Error> with a message naming the topic.
//
// Design notes (libs/bus/README.md has the full protocol; src/layout.h the versioned layout):
// - Segment file: /dev/shm/argraph.<graph>.<topic percent-escaped>, e.g.
//   argraph.default.%2Fcamera%2Fleft%2Fimage. Graph: [A-Za-z0-9_-]{1,64}; topic: starts with
//   '/', [A-Za-z0-9_./-], no empty component, <= 200 bytes (else kInvalidArgument).
// - Options: a publisher's TopicOptions must match an existing segment (kOptionsMismatch)
//   unless TopicOptions::adopt_existing; subscribers adopt. A subscriber that comes first
//   creates the topic provisionally with default options; the first publisher wanting other
//   options replaces that segment, carrying its subscribers (and their reliability) over, and
//   they follow it transparently without missing a message published before they noticed.
// - Types: fixed by the first participant with a non-empty TypeId name; schema_hash 0 = any.
// - Reliable back-pressure happens in loan() (and publish_copy()): it waits up to
//   PublisherOptions::reliable_timeout for reliable subscribers, then fails with kNoSlot.
//   publish() itself never waits.
// - Lifetime: the last participant closing cleanly unlinks the segment (also with history:
//   latched messages live as long as a participant, normally the publisher). Objects
//   inherited through fork() never deregister in the child.
// - Memory: the creator reserves slots x slot_bytes of /dev/shm up front (posix_fallocate), so
//   a full /dev/shm fails create() with kSystem instead of a SIGBUS later.
// - Segments of processes that were killed stay until clean_dead_segments() (`argraph clean`)
//   or until a new participant of that topic reclaims them.
// - Limits: 64 participants per topic, slots in [2, 4096], slots >= history_depth + 2.

#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <argraph/core/expected.h>

namespace argraph::bus {

enum class Error {
  kInvalidArgument,  // bad topic name, bad options
  kSystem,           // shm_open/mmap/futex failed (message has errno text)
  kTypeMismatch,     // segment holds another type or schema hash
  kOptionsMismatch,  // an existing segment has incompatible slot size / count
  kTooLarge,         // message larger than the topic's slot size
  kNoSlot,           // every slot is loaned or leased (best effort) / reliable timeout
  kTimeout,          // a wait ran out of time
  kPublisherExists,  // a second publisher on a topic created with single_publisher
  kCorrupt,          // segment header has a wrong magic or layout version
  kNotFound,         // topic does not exist (for lookups that do not create)
};

template <class T>
using BusResult = Result<T, Error>;

/// The message type carried on a topic: its name (e.g. "foxglove.RawImage") and the hash of
/// its binary schema (see argraph::msgs::TypeInfo). An empty name means "raw bytes".
struct TypeId {
  std::string name;
  std::uint64_t schema_hash = 0;
};

enum class Reliability {
  kBestEffort,  // a slow subscriber loses the oldest messages (counted as drops)
  kReliable,    // the publisher waits (up to reliable_timeout) for reliable subscribers
};

enum class WaitMode {
  kFutex,          // sleep on a futex (default: no CPU burnt while idle)
  kSpinThenFutex,  // spin up to spin_ns before sleeping (lowest latency, burns a core)
};

/// Properties of a topic, fixed by whoever creates its segment.
struct TopicOptions {
  /// Largest message in bytes (a 4K RGB8 image needs 8,294,400 + headers: use 8 MiB+).
  /// Slots start 64-byte aligned; keep slot_bytes a multiple of 8 so that a FlatBuffer built
  /// back to front from the slot's end stays aligned.
  std::size_t slot_bytes = 1 << 20;
  /// Slots in the ring; must exceed history_depth + concurrent loans + leases held.
  std::uint32_t slots = 16;
  /// Messages kept for late joiners (1 = latched last message; 0 = none).
  std::uint32_t history_depth = 0;
  /// Permission bits of the segment file (0600: same user only; 0660 to grant a group).
  mode_t mode = 0600;
  /// Refuse a second publisher with Error::kPublisherExists instead of allowing it.
  bool single_publisher = false;
  /// (Added.) A publisher opening an existing segment with other slot_bytes / slots /
  /// history_depth gets Error::kOptionsMismatch; with adopt_existing it uses the existing
  /// segment's options instead (e.g. `argraph topic pub`). Ignored when it creates the topic.
  bool adopt_existing = false;
  /// Checks the options; on failure writes the reason to *error.
  bool IsValid(std::string* error) const;
};

struct SubscriberOptions {
  Reliability reliability = Reliability::kBestEffort;
  /// On joining, also deliver up to this many of the most recent messages still in history.
  std::uint32_t history = 0;
  WaitMode wait_mode = WaitMode::kFutex;
  std::chrono::nanoseconds spin = std::chrono::microseconds(50);
};

struct PublisherOptions {
  /// How long publish() on a topic with reliable subscribers waits for them before it
  /// returns Error::kNoSlot (the message is then not published).
  std::chrono::nanoseconds reliable_timeout = std::chrono::seconds(5);
};

/// Where segments live: the graph name (ARGRAPH_GRAPH or "default").
struct Graph {
  std::string name;
  /// The graph named by the environment (ARGRAPH_GRAPH), or "default".
  static Graph from_environment();
};

/// A message being written into a loaned slot. Destroying it without publish() returns the
/// slot. Movable, not copyable.
class Loan {
 public:
  Loan();
  ~Loan();
  Loan(Loan&&) noexcept;
  Loan& operator=(Loan&&) noexcept;
  /// The whole slot, writable: slot_bytes bytes.
  std::span<std::byte> buffer();
  struct Impl;

 private:
  friend class Publisher;
  std::unique_ptr<Impl> impl_;
};

class Publisher {
 public:
  /// Opens (or creates) the topic and registers as its publisher.
  static BusResult<Publisher> create(const Graph& graph, std::string_view topic,
                                     const TypeId& type, const TopicOptions& topic_options = {},
                                     const PublisherOptions& options = {});
  Publisher();
  ~Publisher();
  Publisher(Publisher&&) noexcept;
  Publisher& operator=(Publisher&&) noexcept;

  /// Loans a free slot. Fails with kNoSlot when every slot is taken.
  BusResult<Loan> loan();
  /// Publishes the first `size` bytes of the loaned slot with the given capture stamp.
  /// Returns the sequence number given to the message (1, 2, ...).
  BusResult<std::uint64_t> publish(Loan&& loan, std::size_t size, std::int64_t stamp_ns);
  /// Publishes bytes [offset, offset + size) of the loaned slot (a FlatBufferBuilder whose
  /// allocator is the slot builds back to front, so its message ends at the slot's end).
  BusResult<std::uint64_t> publish(Loan&& loan, std::size_t offset, std::size_t size,
                                   std::int64_t stamp_ns);
  /// Convenience: loan, copy `bytes`, publish.
  BusResult<std::uint64_t> publish_copy(std::span<const std::byte> bytes, std::int64_t stamp_ns);

  const std::string& topic() const;
  std::size_t slot_bytes() const;
  /// Subscribers currently attached (all kinds) and reliable ones.
  std::uint32_t subscriber_count() const;
  std::uint32_t reliable_subscriber_count() const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// A read-only view of a published message, valid until destroyed (it holds a lease on
/// the slot, so the slot is not reused under it). Movable, not copyable.
class Sample {
 public:
  Sample();
  ~Sample();
  Sample(Sample&&) noexcept;
  Sample& operator=(Sample&&) noexcept;
  std::span<const std::byte> data() const;
  std::uint64_t sequence() const;
  std::int64_t stamp_ns() const;    // capture stamp given to publish()
  std::int64_t publish_ns() const;  // wall time of publish()
  std::uint32_t publisher_pid() const;
  struct Impl;

 private:
  friend class Subscriber;
  std::unique_ptr<Impl> impl_;
};

class Subscriber {
 public:
  /// Opens (or creates, with default TopicOptions) the topic and registers as subscriber.
  /// Pass an empty TypeId name to accept any type (the CLI and the recorder do this).
  static BusResult<Subscriber> create(const Graph& graph, std::string_view topic,
                                      const TypeId& type, const SubscriberOptions& options = {});
  Subscriber();
  ~Subscriber();
  Subscriber(Subscriber&&) noexcept;
  Subscriber& operator=(Subscriber&&) noexcept;

  /// The next unread message, or nullopt when there is none. Never blocks.
  BusResult<std::optional<Sample>> take();
  /// Blocks until a message is available or the timeout expires (returns false then).
  BusResult<bool> wait(std::chrono::nanoseconds timeout);

  const std::string& topic() const;
  /// The type recorded in the segment (useful when subscribed with an empty TypeId).
  TypeId type() const;
  /// Messages lost because this subscriber was too slow (best effort only).
  std::uint64_t drops() const;
  struct Impl;

 private:
  friend class WaitSet;
  std::unique_ptr<Impl> impl_;
};

/// Waits on several subscribers at once (one futex_waitv over their topics).
class WaitSet {
 public:
  WaitSet();
  ~WaitSet();
  /// Adds a subscriber; it must outlive the WaitSet or be removed first. Returns its index.
  std::size_t add(Subscriber& subscriber);
  void remove(Subscriber& subscriber);
  /// Blocks until at least one attached subscriber has an unread message, or the timeout.
  /// Returns the indices of the ready subscribers (empty on timeout).
  BusResult<std::vector<std::size_t>> wait(std::chrono::nanoseconds timeout);
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// What `argraph topic list` shows about one topic segment of a graph.
struct TopicInfo {
  std::string topic;
  TypeId type;
  std::size_t slot_bytes = 0;
  std::uint32_t slots = 0;
  std::uint32_t history_depth = 0;
  std::uint32_t publishers = 0;   // live publisher processes
  std::uint32_t subscribers = 0;  // live subscribers
  std::uint64_t last_sequence = 0;
  std::int64_t last_publish_ns = 0;
  std::vector<std::uint32_t> pids;  // live participant pids
};

/// Every topic segment of the graph.
BusResult<std::vector<TopicInfo>> list_topics(const Graph& graph);

/// Removes the segments of the graph whose participants are all dead; returns their topics.
BusResult<std::vector<std::string>> clean_dead_segments(const Graph& graph);

}  // namespace argraph::bus
