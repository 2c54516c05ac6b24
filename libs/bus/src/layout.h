#pragma once
// The on-memory layout of one topic segment (POSIX shm object "/argraph.<graph>.<topic>").
//
//   [SegmentHeader][ParticipantEntry x kMaxParticipants][log: atomic<u64> x log_len]
//   [SlotHeader x slots][pad to 4096][payload: slots x slot_stride bytes]
//
// Every offset is stored in the header, so readers never recompute it.
//
// VERSION BUMP: kLayoutVersion must change whenever any struct below changes size, field
// order, field meaning, or an algorithm's protocol on these fields changes (e.g. the packing
// of log entries, the meaning of lease bits, the lock used for a field). Openers refuse a
// segment with another version (Error::kCorrupt), so old and new binaries never share one.
//
// Protocol summary (details in bus.cpp):
// - A publisher claims a slot: CAS owner 0 -> its participant index + 1, hides the old message
//   (seq.exchange(0)), then checks lease_mask == 0 (seq_cst on both sides: a reader sets its
//   lease bit, then re-reads seq). It writes payload and metadata, and under publish_lock
//   takes the next sequence n, stores seq = n (release), log[n % log_len] = (n << 16 | slot)
//   and head = n (release). A killed publisher leaves seq == 0 (never readable) and a dead
//   owner, reclaimed by the next participant that scans for dead ones.
// - A subscriber looks for sequence n in log[n % log_len], sets its bit in the slot's
//   lease_mask, and accepts the slot only if seq is still n.
// - notify is the futex word subscribers sleep on (bumped by every publish; FUTEX_WAKE only
//   when sleepers > 0); progress is the futex word publishers wait on for reliable readers.

#include <pthread.h>

#include <atomic>
#include <cstddef>
#include <cstdint>

namespace argraph::bus::detail {

inline constexpr std::uint32_t kMagic = 0x41524742u;  // "ARGB", written last by the creator
// 2: ParticipantEntry::sleeping; 3: ParticipantEntry::carried (replacement carries subscribers)
inline constexpr std::uint32_t kLayoutVersion = 3;
inline constexpr std::uint32_t kMaxParticipants = 64;  // one lease bit each in a u64 mask
inline constexpr std::uint32_t kMaxSlots = 4096;       // slot index packs into 16 bits
inline constexpr std::size_t kTopicBytes = 256;
inline constexpr std::size_t kTypeNameBytes = 128;
inline constexpr std::size_t kPage = 4096;

enum Kind : std::uint32_t {
  kKindNone = 0,
  kKindPublisher = 1,
  kKindSubscriber = 2,
  kKindReliableSubscriber = 3,
};

/// One process-side participant (a Publisher or a Subscriber object). Claimed and freed
/// under registry_lock; pid == 0 means free.
struct alignas(64) ParticipantEntry {
  std::atomic<std::uint32_t> pid;
  std::atomic<std::uint32_t> kind;          // Kind
  std::atomic<std::uint64_t> start_ticks;   // starttime of /proc/<pid>/stat (pid reuse guard)
  std::atomic<std::uint64_t> read_seq;      // reliable subscribers: every seq < read_seq taken
  std::atomic<std::int64_t> registered_ns;  // wall time of registration
  // This participant's share of SegmentHeader::sleepers (subtracted when it is reclaimed, so
  // a subscriber killed inside FUTEX_WAIT does not make every later publish call FUTEX_WAKE).
  std::atomic<std::uint32_t> sleeping;
  // 1: registered on the subscriber's behalf by a publisher that replaced the provisional
  // segment the subscriber was in (same index, pid, start_ticks, registered_ns); the
  // subscriber adopts it (sets 0) when it follows, or frees it if it closes before that.
  std::atomic<std::uint32_t> carried;
};

struct alignas(64) SlotHeader {
  std::atomic<std::uint64_t> seq;         // committed sequence, 0 = empty or being written
  std::atomic<std::uint64_t> lease_mask;  // bit i: participant i holds a read lease
  std::atomic<std::uint32_t> owner;       // participant index + 1 of the loaning publisher
  std::uint32_t publisher_pid;            // written by the owner before seq (release)
  std::uint64_t offset;                   // message bytes [offset, offset + size) of the slot
  std::uint64_t size;
  std::int64_t stamp_ns;    // capture stamp given to publish()
  std::int64_t publish_ns;  // wall time of publish()
};

struct alignas(64) SegmentHeader {
  std::atomic<std::uint32_t> magic;  // kMagic once the creator finished initialising
  std::uint32_t layout_version;      // kLayoutVersion
  std::uint32_t header_bytes;        // sizeof(SegmentHeader)
  std::uint32_t slots;
  std::uint64_t slot_bytes;   // usable bytes per slot (TopicOptions::slot_bytes)
  std::uint64_t slot_stride;  // distance between two slots' payloads (>= slot_bytes)
  std::uint64_t total_bytes;  // size of the whole segment
  std::uint64_t participants_offset;
  std::uint64_t log_offset;
  std::uint64_t slot_headers_offset;
  std::uint64_t payload_offset;
  std::uint32_t log_len;  // power of two, >= 4 * slots
  std::uint32_t history_depth;
  std::uint32_t mode;
  std::uint32_t single_publisher;
  std::uint32_t creator_pid;
  // 1 while the segment was created by a subscriber with default options and no publisher
  // has attached yet: the first publisher may replace it (sets superseded) if it wants other
  // options. Guarded by registry_lock.
  std::atomic<std::uint32_t> provisional;
  // 1 once a newer segment replaced this one under the same name: participants reopen.
  std::atomic<std::uint32_t> superseded;
  std::uint32_t reserved0;
  std::int64_t created_ns;
  char topic[kTopicBytes];         // NUL-terminated topic name
  char type_name[kTypeNameBytes];  // NUL-terminated type name ("" = raw bytes / not yet set)
  std::uint64_t schema_hash;
  pthread_mutex_t registry_lock;  // robust, process-shared: participant table changes
  pthread_mutex_t publish_lock;   // robust, process-shared: sequence commit
  std::atomic<std::uint32_t> reliable_count;  // live reliable subscribers (registry_lock)

  // Hot line: written by every publish, read by waiting / spinning subscribers.
  alignas(64) std::atomic<std::uint64_t> head;  // last committed sequence (0 = none yet)
  std::atomic<std::int64_t> last_publish_ns;
  std::atomic<std::uint32_t> notify;    // futex word: bumped by every publish
  std::atomic<std::uint32_t> sleepers;  // subscribers inside FUTEX_WAIT on notify

  alignas(64) std::atomic<std::uint32_t> progress;  // futex word: bumped by reliable reads
  std::atomic<std::uint32_t> progress_waiters;      // publishers waiting on progress
};

static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
static_assert(std::atomic<std::uint32_t>::is_always_lock_free);
static_assert(sizeof(std::atomic<std::uint64_t>) == 8);

inline std::uint64_t pack_log(std::uint64_t seq, std::uint32_t slot) {
  return (seq << 16) | slot;
}
inline std::uint64_t log_seq(std::uint64_t entry) { return entry >> 16; }
inline std::uint32_t log_slot(std::uint64_t entry) { return std::uint32_t(entry & 0xffff); }

/// Pointers into a mapped segment.
struct View {
  unsigned char* base = nullptr;
  SegmentHeader* header() const { return reinterpret_cast<SegmentHeader*>(base); }
  ParticipantEntry* participants() const {
    return reinterpret_cast<ParticipantEntry*>(base + header()->participants_offset);
  }
  std::atomic<std::uint64_t>* log() const {
    return reinterpret_cast<std::atomic<std::uint64_t>*>(base + header()->log_offset);
  }
  SlotHeader* slots() const {
    return reinterpret_cast<SlotHeader*>(base + header()->slot_headers_offset);
  }
  unsigned char* payload(std::uint32_t slot) const {
    return base + header()->payload_offset + std::uint64_t(slot) * header()->slot_stride;
  }
};

}  // namespace argraph::bus::detail
