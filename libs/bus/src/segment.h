#pragma once
// A mapped topic segment and a participant registered in it. Internal to libs/bus.

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>

#include "argraph/bus/bus.h"
#include "layout.h"

namespace argraph::bus::detail {

/// One mmap of one segment file. Unmaps and closes on destruction.
struct Mapping {
  std::string shm_name;  // "/argraph.<graph>.<escaped topic>"
  std::string topic;
  int fd = -1;
  void* addr = nullptr;
  std::size_t size = 0;
  dev_t dev = 0;
  ino_t ino = 0;
  View v;
  Mapping() = default;
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  ~Mapping();
  SegmentHeader* h() const { return v.header(); }
  /// True while /dev/shm still names this very file (not unlinked / replaced).
  bool still_linked() const;
};

/// A participant entry claimed in a segment. Destruction deregisters it and unlinks the
/// segment when it was the last live participant (clean exit).
struct Attachment {
  std::shared_ptr<Mapping> map;
  std::uint32_t index = 0;  // participant index (lease bit)
  std::uint32_t kind = kKindNone;
  std::uint32_t pid = 0;
  std::int64_t registered_ns = 0;  // the entry's registered_ns (identifies a carried copy)
  Attachment() = default;
  Attachment(const Attachment&) = delete;
  Attachment& operator=(const Attachment&) = delete;
  ~Attachment();
  std::uint64_t bit() const { return std::uint64_t(1) << index; }
  const View& v() const { return map->v; }
};

struct AttachRequest {
  std::string graph;
  std::string topic;
  TypeId type;
  std::uint32_t kind = kKindSubscriber;
  /// Options the participant insists on (publishers); null: adopt what exists, or create with
  /// default TopicOptions as a provisional segment (subscribers).
  const TopicOptions* wanted = nullptr;
  /// Subscribers: history requested (sets the start sequence of a reliable reader).
  std::uint32_t history = 0;
  /// When > 0: for up to this long, wait for someone else's segment instead of creating one
  /// (a subscriber following a replaced segment lets the replacing publisher create it).
  std::int64_t prefer_existing_ns = 0;
  /// A subscriber following a replaced segment: its index and registered_ns there. The
  /// replacing publisher copied its entry to the same index of the new segment (carried);
  /// attach() adopts that entry instead of registering afresh. kMaxParticipants: none.
  std::uint32_t follow_index = kMaxParticipants;
  std::int64_t follow_registered_ns = 0;
};

/// Frees the entry a replacing publisher carried over for a subscriber (index and
/// registered_ns in the replaced segment) that closes before following; unlinks the segment
/// when that leaves no live participant. No-op when there is no such entry.
void release_carried(const std::string& graph, const std::string& topic, std::uint32_t index,
                     std::int64_t registered_ns);

/// Segment files whose name (after the graph prefix) starts with this are replacements being
/// built (renamed over the topic's name when complete): never a topic.
inline constexpr char kTempMark = '~';

/// Why a mapped header's geometry is unusable, or "" when it is consistent.
std::string check_layout(const SegmentHeader& h);

/// Opens or creates the segment of r.topic and registers a participant in it.
/// On success *start_seq is the first sequence a subscriber should read.
BusResult<std::shared_ptr<Attachment>> attach(const AttachRequest& r, std::uint64_t* start_seq);

/// Under registry_lock: frees entries of dead processes, their lease bits and their loaned
/// slots. Returns how many entries were reclaimed.
std::uint32_t reclaim_dead_locked(const View& v);
/// Takes registry_lock and reclaims dead participants.
std::uint32_t reclaim_dead(const View& v);

/// Counts the attachment as sleeping on the notify word (before the last check + FUTEX_WAIT)
/// and back.
void sleep_enter(const Attachment& a);
void sleep_exit(const Attachment& a);

/// Bumps the progress futex word and wakes waiting publishers when there are any.
void signal_progress(SegmentHeader* h);

}  // namespace argraph::bus::detail
