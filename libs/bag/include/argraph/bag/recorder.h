#pragma once
// argraph::bag::Recorder — the core of `argraph bag record`: subscribes to bus topics
// reliably and writes every message to an MCAP file (McapWriter).
//
// Per topic one Channel: topic, message encoding "flatbuffer", schema = the binary schema of
// the segment's type from the msgs registry (encoding "flatbuffer"; schemaless when the type
// is not registered), metadata {type, schema_hash, qos, slot_bytes, slots, history_depth}.
// Message log_time = wall time when the recorder took it (receive time, ns since the epoch);
// publish_time = the capture stamp given to publish(); sequence = the bus sequence (low 32 bits).
//
// Reliability: subscriptions are bus::Reliability::kReliable, so publishers wait for the
// recorder instead of overwriting what it has not read; what is lost anyway (a publisher's
// reliable timeout, a subscriber created after messages were published) is counted per topic
// in RecorderStats::dropped from the bus sequence numbers (gaps), plus Subscriber::drops().
// With `all`, new topics are discovered every discovery_period (bus::list_topics) and their
// history (latched messages) is recorded too, and so is what was published between the
// listing and the subscription (caught up from the ring). Topics under /argraph/lockstep are never
// recorded.
//
// Lockstep: with `lockstep`, after writing each message the recorder publishes an
// argraph.LockstepAck{node_name, topic, sequence, stamp_ns} on /argraph/lockstep, like a node
// in ARGRAPH_LOCKSTEP=1 mode, so `argraph bag play --lockstep` waits for it too.
//
// Thread-safety: run() blocks its thread; request_stop() may be called from any thread or a
// signal handler (it stores an atomic). Failure: BagResult with kBus / kIo / kInvalidArgument.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <argraph/bag/mcap_writer.h>
#include <argraph/bus/bus.h>

namespace argraph::bag {

struct RecorderOptions {
  /// Output file (created or truncated).
  std::string output_path;
  /// Topics to record; empty with all = true records every topic of the graph.
  std::vector<std::string> topics;
  bool all = false;
  /// MCAP options; lz4 by default (fastest for camera frames), chunks written with O_DIRECT
  /// where the file system allows it (through the page cache otherwise), streaming
  /// write-back every 16 MiB of what goes through the page cache, and the data on the disk
  /// when the recording closes.
  WriterOptions writer = [] {
    WriterOptions w;
    w.compression = Compression::kLz4;
    w.background_thread = true;
    w.direct_io = true;
    w.direct_io_fallback = true;
    w.writeback_bytes = 16u << 20;
    w.sync_on_close = true;
    return w;
  }();
  /// Hand messages of 64 KiB and more to the writer in their bus slots
  /// (McapWriter::write_message_lent: compressed where they lie, not copied into the chunk),
  /// each slot leased until its chunk is compressed; at most half of a topic's slots (beyond
  /// its history depth) are held at a time (the other messages are copied), so that a reliable
  /// publisher always finds slots. false: copy every message.
  bool lend_samples = true;
  /// How often `all` looks for new topics.
  std::chrono::milliseconds discovery_period{100};
  /// Publish lockstep acks (see above); node_name names the recorder in them.
  bool lockstep = false;
  std::string node_name = "/argraph_bag_record";
  /// The graph whose topics are recorded.
  bus::Graph graph = bus::Graph::from_environment();
  bool IsValid(std::string* error) const;
};

struct TopicStats {
  std::string type;
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  std::uint64_t dropped = 0;  // sequence gaps + bus drops: messages published but not recorded
};

struct RecorderStats {
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  std::uint64_t dropped = 0;
  std::uint64_t lent = 0;  // messages handed to the writer in their bus slots (lend_samples)
  std::map<std::string, TopicStats> topics;
  WriterStats writer;
};

class Recorder {
 public:
  /// Checks the options, creates the file and subscribes the named topics (or, with all,
  /// every existing topic). Fails with kInvalidArgument, kIo or kBus.
  static BagResult<Recorder> create(const RecorderOptions& options);
  Recorder();
  ~Recorder();
  Recorder(Recorder&&) noexcept;
  Recorder& operator=(Recorder&&) noexcept;

  /// Records until request_stop() (or `stop` becomes true), then drains what is already
  /// published, writes the summary and closes the file.
  BagResult<RecorderStats> run(const std::atomic<bool>* stop = nullptr);
  /// One step: waits up to `timeout` for messages and writes them. For tests and benches.
  BagResult<void> spin_once(std::chrono::nanoseconds timeout);
  /// Closes the file (summary); run() does this itself.
  BagResult<RecorderStats> finish();
  void request_stop();
  RecorderStats stats() const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::bag
