#include "segment.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <functional>
#include <new>
#include <thread>

#include "os.h"

namespace argraph::bus::detail {

// Why a header's geometry is unusable ("" when it is consistent): guards every offset the
// readers compute from it.
std::string check_layout(const SegmentHeader& h) {
  if (h.slots < 2 || h.slots > kMaxSlots) return "slots " + std::to_string(h.slots);
  if (h.log_len < 4 * h.slots || (h.log_len & (h.log_len - 1)) != 0)
    return "log_len " + std::to_string(h.log_len);
  if (h.slot_bytes == 0 || h.slot_stride < h.slot_bytes) return "slot_bytes/stride";
  if (h.participants_offset < sizeof(SegmentHeader) ||
      h.log_offset < h.participants_offset + kMaxParticipants * sizeof(ParticipantEntry) ||
      h.slot_headers_offset < h.log_offset + 8ull * h.log_len ||
      h.payload_offset < h.slot_headers_offset + std::uint64_t(h.slots) * sizeof(SlotHeader))
    return "section offsets";
  if (h.slot_stride > (std::uint64_t(64) << 30) / h.slots ||
      h.total_bytes < h.payload_offset + h.slot_stride * h.slots)
    return "total_bytes";
  if (h.history_depth + 2 > h.slots) return "history_depth";
  return "";
}

namespace {

std::uint64_t round_up(std::uint64_t v, std::uint64_t a) { return (v + a - 1) / a * a; }

struct Layout {
  std::uint64_t participants_offset, log_offset, slot_headers_offset, payload_offset;
  std::uint64_t slot_stride, total;
  std::uint32_t log_len;
};

Layout compute_layout(const TopicOptions& o) {
  Layout l{};
  l.participants_offset = round_up(sizeof(SegmentHeader), 64);
  std::uint32_t log_len = 64;
  while (log_len < 4 * o.slots) log_len *= 2;
  l.log_len = log_len;
  l.log_offset = l.participants_offset + kMaxParticipants * sizeof(ParticipantEntry);
  l.slot_headers_offset = round_up(l.log_offset + 8ull * log_len, 64);
  l.payload_offset = round_up(l.slot_headers_offset + o.slots * sizeof(SlotHeader), kPage);
  l.slot_stride = o.slot_bytes >= kPage ? round_up(o.slot_bytes, kPage) : round_up(o.slot_bytes, 64);
  l.total = l.payload_offset + l.slot_stride * o.slots;
  return l;
}

std::string shm_path(const std::string& shm_name) { return "/dev/shm" + shm_name; }

std::string hex64(std::uint64_t v) {
  char b[32];
  std::snprintf(b, sizeof b, "0x%016llx", (unsigned long long)v);
  return b;
}

std::string describe_type(const char* name, std::uint64_t hash) {
  if (!name || !*name) return "raw bytes (no type)";
  return std::string(name) + " (schema " + hex64(hash) + ")";
}

std::string describe_options(std::uint64_t slot_bytes, std::uint32_t slots, std::uint32_t depth) {
  return "slot_bytes=" + std::to_string(slot_bytes) + " slots=" + std::to_string(slots) +
         " history_depth=" + std::to_string(depth);
}

const char* role(std::uint32_t kind) {
  return kind == kKindPublisher ? "publisher" : "subscriber";
}

// Creates and initialises a new segment; returns nullptr with *exists set on EEXIST.
// `fill`, when given, fills the participant table before the magic is stored.
BusResult<std::shared_ptr<Mapping>> create_segment(
    const std::string& shm_name, const std::string& topic, const TopicOptions& o,
    const TypeId& type, bool provisional, bool* exists,
    const std::function<void(const View&)>& fill = {}) {
  *exists = false;
  int fd = shm_open(shm_name.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, o.mode & 0777);
  if (fd < 0) {
    if (errno == EEXIST) {
      *exists = true;
      return std::shared_ptr<Mapping>();
    }
    return fail(Error::kSystem, "topic '" + topic + "': shm_open(" + shm_name +
                                    ", O_CREAT) failed: " + errno_text(errno));
  }
  auto m = std::make_shared<Mapping>();
  m->shm_name = shm_name;
  m->topic = topic;
  m->fd = fd;
  // umask applies to shm_open's mode: set the asked bits explicitly.
  if (fchmod(fd, o.mode & 0777) != 0) {
    int e = errno;
    shm_unlink(shm_name.c_str());
    return fail(Error::kSystem, "topic '" + topic + "': fchmod failed: " + errno_text(e));
  }
  Layout l = compute_layout(o);
  if (ftruncate(fd, off_t(l.total)) != 0) {
    int e = errno;
    shm_unlink(shm_name.c_str());
    return fail(Error::kSystem, "topic '" + topic + "': ftruncate(" + std::to_string(l.total) +
                                    " bytes) failed: " + errno_text(e));
  }
  // Reserve the pages now: a full /dev/shm (Docker's default is 64 MiB) then fails here with
  // a clear error instead of a SIGBUS when a slot is first written.
  if (int e = posix_fallocate(fd, 0, off_t(l.total)); e != 0 && e != EOPNOTSUPP && e != EINVAL) {
    shm_unlink(shm_name.c_str());
    return fail(Error::kSystem,
                "topic '" + topic + "': cannot reserve " + std::to_string(l.total) +
                    " bytes in /dev/shm (" + errno_text(e) +
                    "): free space there (docker run --shm-size) or lower slot_bytes x slots");
  }
  void* addr = mmap(nullptr, l.total, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (addr == MAP_FAILED) {
    int e = errno;
    shm_unlink(shm_name.c_str());
    return fail(Error::kSystem, "topic '" + topic + "': mmap(" + std::to_string(l.total) +
                                    " bytes) failed: " + errno_text(e));
  }
  m->addr = addr;
  m->size = l.total;
  m->v.base = static_cast<unsigned char*>(addr);
  struct stat st {};
  fstat(fd, &st);
  m->dev = st.st_dev;
  m->ino = st.st_ino;

  // The file is zero-filled by ftruncate; construct the header's objects in place.
  auto* h = new (addr) SegmentHeader();
  h->layout_version = kLayoutVersion;
  h->header_bytes = sizeof(SegmentHeader);
  h->slots = o.slots;
  h->slot_bytes = o.slot_bytes;
  h->slot_stride = l.slot_stride;
  h->total_bytes = l.total;
  h->participants_offset = l.participants_offset;
  h->log_offset = l.log_offset;
  h->slot_headers_offset = l.slot_headers_offset;
  h->payload_offset = l.payload_offset;
  h->log_len = l.log_len;
  h->history_depth = o.history_depth;
  h->mode = o.mode & 0777;
  h->single_publisher = o.single_publisher ? 1 : 0;
  h->creator_pid = std::uint32_t(self_pid());
  h->provisional.store(provisional ? 1 : 0, std::memory_order_relaxed);
  h->created_ns = wall_ns();
  std::snprintf(h->topic, sizeof h->topic, "%s", topic.c_str());
  std::snprintf(h->type_name, sizeof h->type_name, "%s", type.name.c_str());
  h->schema_hash = type.name.empty() ? 0 : type.schema_hash;
  init_shared_mutex(&h->registry_lock);
  init_shared_mutex(&h->publish_lock);
  auto* parts = reinterpret_cast<ParticipantEntry*>(m->v.base + l.participants_offset);
  for (std::uint32_t i = 0; i < kMaxParticipants; ++i) new (&parts[i]) ParticipantEntry();
  auto* log = reinterpret_cast<std::atomic<std::uint64_t>*>(m->v.base + l.log_offset);
  for (std::uint32_t i = 0; i < l.log_len; ++i) new (&log[i]) std::atomic<std::uint64_t>(0);
  auto* slots = reinterpret_cast<SlotHeader*>(m->v.base + l.slot_headers_offset);
  for (std::uint32_t i = 0; i < o.slots; ++i) new (&slots[i]) SlotHeader();
  if (fill) fill(m->v);
  h->magic.store(kMagic, std::memory_order_release);
  return m;
}

// Opens an existing segment, waiting (bounded) for its creator to finish initialising.
BusResult<std::shared_ptr<Mapping>> open_segment(const std::string& shm_name,
                                                 const std::string& topic, bool* gone) {
  *gone = false;
  int fd = shm_open(shm_name.c_str(), O_RDWR | O_CLOEXEC, 0);
  if (fd < 0) {
    if (errno == ENOENT) {
      *gone = true;
      return std::shared_ptr<Mapping>();
    }
    return fail(Error::kSystem, "topic '" + topic + "': shm_open(" + shm_name +
                                    ") failed: " + errno_text(errno) +
                                    (errno == EACCES ? " (segment owned by another user?)" : ""));
  }
  auto m = std::make_shared<Mapping>();
  m->shm_name = shm_name;
  m->topic = topic;
  m->fd = fd;
  struct stat st {};
  std::int64_t deadline = mono_ns() + 2'000'000'000LL;
  for (;;) {
    if (fstat(fd, &st) != 0)
      return fail(Error::kSystem, "topic '" + topic + "': fstat failed: " + errno_text(errno));
    if (std::uint64_t(st.st_size) >= sizeof(SegmentHeader)) {
      void* a = mmap(nullptr, sizeof(SegmentHeader), PROT_READ, MAP_SHARED, fd, 0);
      if (a == MAP_FAILED)
        return fail(Error::kSystem, "topic '" + topic + "': mmap failed: " + errno_text(errno));
      auto* h = static_cast<const SegmentHeader*>(a);
      std::uint32_t magic = h->magic.load(std::memory_order_acquire);
      std::uint32_t version = h->layout_version;
      std::uint32_t header_bytes = h->header_bytes;
      std::uint64_t total = h->total_bytes;
      std::string bad_layout;
      if (magic == kMagic && version == kLayoutVersion && header_bytes == sizeof(SegmentHeader))
        bad_layout = check_layout(*h);
      munmap(a, sizeof(SegmentHeader));
      if (magic == kMagic) {
        if (version != kLayoutVersion || header_bytes != sizeof(SegmentHeader))
          return fail(Error::kCorrupt,
                      "topic '" + topic + "': segment " + shm_name + " has layout version " +
                          std::to_string(version) + " (header " + std::to_string(header_bytes) +
                          " bytes), this program expects version " +
                          std::to_string(kLayoutVersion) + " (" +
                          std::to_string(sizeof(SegmentHeader)) +
                          " bytes); stop the old processes and run `argraph clean`");
        if (!bad_layout.empty())
          return fail(Error::kCorrupt, "topic '" + topic + "': segment " + shm_name +
                                           " has an inconsistent header (" + bad_layout + ")");
        if (std::uint64_t(st.st_size) < total)
          return fail(Error::kCorrupt, "topic '" + topic + "': segment " + shm_name + " is " +
                                           std::to_string(st.st_size) + " bytes, header says " +
                                           std::to_string(total));
        void* addr = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
        if (addr == MAP_FAILED)
          return fail(Error::kSystem, "topic '" + topic + "': mmap(" + std::to_string(total) +
                                          " bytes) failed: " + errno_text(errno));
        m->addr = addr;
        m->size = total;
        m->v.base = static_cast<unsigned char*>(addr);
        m->dev = st.st_dev;
        m->ino = st.st_ino;
        return m;
      }
      if (magic != 0)
        return fail(Error::kCorrupt, "topic '" + topic + "': segment " + shm_name +
                                         " has a wrong magic number (not an argraph segment?)");
    }
    if (mono_ns() > deadline) {
      // The creator died between O_CREAT and publishing the magic: remove the husk (only if
      // the name still points to it) and let the caller create a fresh segment.
      struct stat now {};
      if (stat(shm_path(shm_name).c_str(), &now) == 0 && now.st_ino == st.st_ino &&
          now.st_dev == st.st_dev)
        shm_unlink(shm_name.c_str());
      *gone = true;
      return std::shared_ptr<Mapping>();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

// Checks type compatibility and adopts a type into an untyped segment (registry_lock held).
BusResult<bool> check_type_locked(SegmentHeader* h, const AttachRequest& r) {
  if (r.type.name.empty()) return true;
  if (h->type_name[0] == 0) {
    std::snprintf(h->type_name, sizeof h->type_name, "%s", r.type.name.c_str());
    h->schema_hash = r.type.schema_hash;
    return true;
  }
  bool same_name = r.type.name == h->type_name;
  bool same_hash = h->schema_hash == 0 || r.type.schema_hash == 0 ||
                   h->schema_hash == r.type.schema_hash;
  if (same_name && same_hash) return true;
  return fail(Error::kTypeMismatch,
              "topic '" + r.topic + "' carries " + describe_type(h->type_name, h->schema_hash) +
                  " but this " + role(r.kind) + " uses " +
                  describe_type(r.type.name.c_str(), r.type.schema_hash));
}

void wake_all_subscribers(SegmentHeader* h) {
  h->notify.fetch_add(1, std::memory_order_seq_cst);
  futex_wake(&h->notify, INT_MAX);
  signal_progress(h);
}

// Replaces the provisional segment `old` (its registry_lock held, still linked, no
// publisher, nothing published) by one with the publisher's options. The new segment is built
// under a temporary name with every live participant of `old` carried over to the same index
// (kind, pid, start time, registered_ns; read position 1, so a reliable one protects every
// message from the first on) and the publisher registered, then renamed over the topic's name
// (the name never goes missing), and only then `old` is marked superseded. So the publisher
// counts and waits for the subscribers from its first message on, also before they notice
// the replacement, and nothing is published before they are in the table.
BusResult<std::shared_ptr<Attachment>> replace_provisional_locked(
    const std::shared_ptr<Mapping>& old, const AttachRequest& r, const TopicOptions& o,
    const std::string& shm_name) {
  SegmentHeader* oh = old->h();
  const ParticipantEntry* op = old->v.participants();
  std::uint32_t mine = kMaxParticipants;
  for (std::uint32_t i = 0; i < kMaxParticipants && mine == kMaxParticipants; ++i)
    if (op[i].pid.load(std::memory_order_acquire) == 0) mine = i;
  if (mine == kMaxParticipants)
    return fail(Error::kNoSlot, "topic '" + r.topic + "' already has " +
                                    std::to_string(kMaxParticipants) +
                                    " participants (the most a segment holds)");
  // check_type_locked() already merged the publisher's type into the old header.
  const TypeId type{std::string(oh->type_name, strnlen(oh->type_name, kTypeNameBytes)),
                    oh->schema_hash};
  const std::uint32_t self = std::uint32_t(self_pid());
  const std::int64_t now = wall_ns();
  auto fill = [&](const View& v) {
    ParticipantEntry* np = v.participants();
    std::uint32_t reliable = 0;
    for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
      const std::uint32_t pid = op[i].pid.load(std::memory_order_acquire);
      if (pid == 0) continue;
      const std::uint32_t kind = op[i].kind.load(std::memory_order_acquire);
      np[i].kind.store(kind, std::memory_order_relaxed);
      np[i].start_ticks.store(op[i].start_ticks.load(std::memory_order_relaxed),
                              std::memory_order_relaxed);
      np[i].read_seq.store(1, std::memory_order_relaxed);
      np[i].registered_ns.store(op[i].registered_ns.load(std::memory_order_relaxed),
                                std::memory_order_relaxed);
      np[i].carried.store(1, std::memory_order_relaxed);
      np[i].pid.store(pid, std::memory_order_relaxed);
      if (kind == kKindReliableSubscriber) ++reliable;
    }
    ParticipantEntry& e = np[mine];
    e.kind.store(kKindPublisher, std::memory_order_relaxed);
    e.start_ticks.store(self_start_ticks(), std::memory_order_relaxed);
    e.read_seq.store(1, std::memory_order_relaxed);
    e.registered_ns.store(now, std::memory_order_relaxed);
    e.pid.store(self, std::memory_order_relaxed);
    v.header()->reliable_count.store(reliable, std::memory_order_relaxed);
  };
  static std::atomic<std::uint32_t> counter{0};
  std::string temp = "/";
  temp.append(segment_prefix(r.graph));
  temp.push_back(kTempMark);
  temp.append(std::to_string(self)).append("-").append(std::to_string(counter.fetch_add(1)));
  std::shared_ptr<Mapping> m;
  for (int attempt = 0; attempt < 2 && !m; ++attempt) {
    bool exists = false;
    auto created = create_segment(temp, r.topic, o, type, false, &exists, fill);
    if (!created) return fail(created.error().code, created.error().message);
    if (exists) {
      shm_unlink(temp.c_str());  // left behind by a killed process that had our pid
      continue;
    }
    m = *created;
  }
  if (!m)
    return fail(Error::kSystem, "topic '" + r.topic + "': replacement segment " + temp +
                                    " exists and cannot be removed");
  if (rename(shm_path(temp).c_str(), shm_path(shm_name).c_str()) != 0) {
    const int e = errno;
    shm_unlink(temp.c_str());
    return fail(Error::kSystem, "topic '" + r.topic + "': cannot rename the replacement segment " +
                                    shm_path(temp) + " to " + shm_path(shm_name) + ": " +
                                    errno_text(e));
  }
  m->shm_name = shm_name;
  oh->superseded.store(1, std::memory_order_seq_cst);
  wake_all_subscribers(oh);
  auto att = std::make_shared<Attachment>();
  att->map = m;
  att->index = mine;
  att->kind = kKindPublisher;
  att->pid = self;
  att->registered_ns = now;
  return att;
}

}  // namespace

Mapping::~Mapping() {
  if (addr) munmap(addr, size);
  if (fd >= 0) close(fd);
}

bool Mapping::still_linked() const {
  struct stat st {};
  if (stat(shm_path(shm_name).c_str(), &st) != 0) return false;
  return st.st_ino == ino && st.st_dev == dev;
}

void sleep_enter(const Attachment& a) {
  a.v().participants()[a.index].sleeping.fetch_add(1, std::memory_order_seq_cst);
  a.map->h()->sleepers.fetch_add(1, std::memory_order_seq_cst);
}

void sleep_exit(const Attachment& a) {
  a.map->h()->sleepers.fetch_sub(1, std::memory_order_seq_cst);
  a.v().participants()[a.index].sleeping.fetch_sub(1, std::memory_order_seq_cst);
}

void signal_progress(SegmentHeader* h) {
  h->progress.fetch_add(1, std::memory_order_seq_cst);
  if (h->progress_waiters.load(std::memory_order_seq_cst) > 0) futex_wake(&h->progress, INT_MAX);
}

std::uint32_t reclaim_dead_locked(const View& v) {
  SegmentHeader* h = v.header();
  ParticipantEntry* parts = v.participants();
  SlotHeader* slots = v.slots();
  std::uint32_t reclaimed = 0;
  for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
    std::uint32_t pid = parts[i].pid.load(std::memory_order_acquire);
    if (pid == 0) continue;
    if (process_alive(pid, parts[i].start_ticks.load(std::memory_order_relaxed))) continue;
    std::uint64_t bit = std::uint64_t(1) << i;
    std::uint64_t head = h->head.load(std::memory_order_acquire);
    for (std::uint32_t s = 0; s < h->slots; ++s) {
      slots[s].lease_mask.fetch_and(~bit, std::memory_order_seq_cst);
      if (slots[s].owner.load(std::memory_order_acquire) == i + 1) {
        // A slot the dead publisher had loaned: keep it only if its message was committed.
        std::uint64_t seq = slots[s].seq.load(std::memory_order_acquire);
        bool committed = seq != 0 && seq <= head &&
                         v.log()[seq & (h->log_len - 1)].load(std::memory_order_acquire) ==
                             pack_log(seq, s);
        if (!committed) slots[s].seq.store(0, std::memory_order_release);
        slots[s].owner.store(0, std::memory_order_release);
      }
    }
    if (parts[i].kind.load(std::memory_order_relaxed) == kKindReliableSubscriber)
      h->reliable_count.fetch_sub(1, std::memory_order_relaxed);
    if (std::uint32_t n = parts[i].sleeping.exchange(0)) h->sleepers.fetch_sub(n);
    parts[i].kind.store(kKindNone, std::memory_order_relaxed);
    parts[i].pid.store(0, std::memory_order_release);
    ++reclaimed;
  }
  // The table is authoritative: recount, so a participant killed inside this critical
  // section (robust mutex recovered) cannot leave reliable_count off by one.
  std::uint32_t reliable = 0;
  for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
    if (parts[i].pid.load(std::memory_order_acquire) != 0 &&
        parts[i].kind.load(std::memory_order_relaxed) == kKindReliableSubscriber)
      ++reliable;
  h->reliable_count.store(reliable, std::memory_order_seq_cst);
  if (reclaimed) signal_progress(h);
  return reclaimed;
}

std::uint32_t reclaim_dead(const View& v) {
  RobustGuard g(&v.header()->registry_lock);
  return reclaim_dead_locked(v);
}

Attachment::~Attachment() {
  if (!map) return;
  // A forked child that inherited this object must not deregister its parent's entry.
  if (std::uint32_t(self_pid()) != pid) return;
  const View& vv = map->v;
  SegmentHeader* h = vv.header();
  {
    RobustGuard g(&h->registry_lock);
    ParticipantEntry& e = vv.participants()[index];
    SlotHeader* slots = vv.slots();
    for (std::uint32_t s = 0; s < h->slots; ++s) {
      if (slots[s].lease_mask.load(std::memory_order_relaxed) & bit())
        slots[s].lease_mask.fetch_and(~bit(), std::memory_order_seq_cst);
      if (slots[s].owner.load(std::memory_order_relaxed) == index + 1) {
        slots[s].seq.store(0, std::memory_order_release);
        slots[s].owner.store(0, std::memory_order_release);
      }
    }
    if (e.kind.load(std::memory_order_relaxed) == kKindReliableSubscriber)
      h->reliable_count.fetch_sub(1, std::memory_order_relaxed);
    e.kind.store(kKindNone, std::memory_order_relaxed);
    e.pid.store(0, std::memory_order_release);
    reclaim_dead_locked(vv);
    std::uint32_t live = 0;
    for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
      if (vv.participants()[i].pid.load(std::memory_order_acquire) != 0) ++live;
    if (live == 0 && !h->superseded.load() && map->still_linked()) {
      shm_unlink(map->shm_name.c_str());
    }
    signal_progress(h);
  }
}

void release_carried(const std::string& graph, const std::string& topic, std::uint32_t index,
                     std::int64_t registered_ns) {
  std::string why;
  if (index >= kMaxParticipants || !check_graph(graph, &why) || !check_topic(topic, &why)) return;
  bool gone = false;
  auto opened = open_segment(segment_name(graph, topic), topic, &gone);
  if (!opened || gone) return;
  std::shared_ptr<Mapping> m = *opened;
  SegmentHeader* h = m->h();
  RobustGuard g(&h->registry_lock);
  ParticipantEntry& e = m->v.participants()[index];
  if (e.carried.load() == 0 || e.pid.load() != std::uint32_t(self_pid()) ||
      e.start_ticks.load() != self_start_ticks() || e.registered_ns.load() != registered_ns)
    return;
  // The subscriber never used this entry: it holds no lease and no loan here.
  e.carried.store(0, std::memory_order_relaxed);
  e.kind.store(kKindNone, std::memory_order_relaxed);
  e.pid.store(0, std::memory_order_release);
  reclaim_dead_locked(m->v);  // also recounts reliable_count
  std::uint32_t live = 0;
  for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
    if (m->v.participants()[i].pid.load(std::memory_order_acquire) != 0) ++live;
  if (live == 0 && !h->superseded.load() && m->still_linked()) shm_unlink(m->shm_name.c_str());
  signal_progress(h);
}

BusResult<std::shared_ptr<Attachment>> attach(const AttachRequest& r, std::uint64_t* start_seq) {
  std::string why;
  if (!check_graph(r.graph, &why)) return fail(Error::kInvalidArgument, why);
  if (!check_topic(r.topic, &why)) return fail(Error::kInvalidArgument, why);
  if (r.type.name.size() >= kTypeNameBytes)
    return fail(Error::kInvalidArgument, "type name '" + r.type.name + "' is longer than " +
                                             std::to_string(kTypeNameBytes - 1) + " characters");
  TopicOptions create_opts = r.wanted ? *r.wanted : TopicOptions{};
  if (!create_opts.IsValid(&why))
    return fail(Error::kInvalidArgument, "topic '" + r.topic + "': " + why);
  const std::string shm_name = segment_name(r.graph, r.topic);
  const bool provisional = r.wanted == nullptr;

  const std::int64_t prefer_until = r.prefer_existing_ns > 0 ? mono_ns() + r.prefer_existing_ns : 0;
  for (int attempt = 0; attempt < 1000; ++attempt) {
    if (prefer_until != 0) {
      struct stat st {};
      while (stat(shm_path(shm_name).c_str(), &st) != 0 && mono_ns() < prefer_until)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    bool exists = false;
    auto created = create_segment(shm_name, r.topic, create_opts, r.type, provisional, &exists);
    if (!created) return fail(created.error().code, created.error().message);
    std::shared_ptr<Mapping> m = *created;
    if (exists) {
      bool gone = false;
      auto opened = open_segment(shm_name, r.topic, &gone);
      if (!opened) return fail(opened.error().code, opened.error().message);
      if (gone) continue;
      m = *opened;
    }
    SegmentHeader* h = m->h();
    auto att = std::make_shared<Attachment>();
    bool retry = false;
    {
      RobustGuard g(&h->registry_lock);
      if (h->superseded.load()) {
        retry = true;
      } else {
        reclaim_dead_locked(m->v);
        std::uint32_t live = 0;
        for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
          if (m->v.participants()[i].pid.load() != 0) ++live;
        const bool options_differ =
            r.wanted && !r.wanted->adopt_existing &&
            (r.wanted->slot_bytes != h->slot_bytes || r.wanted->slots != h->slots ||
             r.wanted->history_depth != h->history_depth);
        const bool type_differs =
            !r.type.name.empty() && h->type_name[0] != 0 &&
            (r.type.name != h->type_name ||
             (h->schema_hash != 0 && r.type.schema_hash != 0 &&
              h->schema_hash != r.type.schema_hash));
        if (live == 0 && (options_differ || type_differs)) {
          // Left behind by processes that all died: nobody can be using it, so a restarted
          // participant with other options or another type replaces it.
          h->superseded.store(1);
          if (m->still_linked()) shm_unlink(shm_name.c_str());
          continue;  // (the guard unlocks) create afresh
        }
        // Type first: a publisher that would replace a provisional segment must still
        // match the type its subscribers asked for.
        auto typed = check_type_locked(h, r);
        if (!typed) return fail(typed.error().code, typed.error().message);
        // Options.
        if (r.wanted && !r.wanted->adopt_existing) {
          const TopicOptions& w = *r.wanted;
          bool same = w.slot_bytes == h->slot_bytes && w.slots == h->slots &&
                      w.history_depth == h->history_depth;
          if (!same) {
            bool has_publisher = false;
            for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
              if (m->v.participants()[i].pid.load() != 0 &&
                  m->v.participants()[i].kind.load() == kKindPublisher)
                has_publisher = true;
            if (h->provisional.load() && !has_publisher && h->head.load() == 0) {
              // Created by a subscriber with defaults: replace it with the publisher's
              // options, carrying its subscribers over; they see `superseded` and follow.
              if (!m->still_linked()) continue;  // unlinked by its last participant: afresh
              return replace_provisional_locked(m, r, create_opts, shm_name);
            } else {
              return fail(Error::kOptionsMismatch,
                          "topic '" + r.topic + "' exists with " +
                              describe_options(h->slot_bytes, h->slots, h->history_depth) +
                              " but this publisher asks for " +
                              describe_options(w.slot_bytes, w.slots, w.history_depth) +
                              " (set TopicOptions::adopt_existing to accept the existing ones)");
            }
          }
        }
        if (!retry) {
          ParticipantEntry* parts = m->v.participants();
          if (r.kind == kKindPublisher && h->single_publisher) {
            for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
              if (parts[i].pid.load() != 0 && parts[i].kind.load() == kKindPublisher)
                return fail(Error::kPublisherExists,
                            "topic '" + r.topic + "' allows a single publisher and pid " +
                                std::to_string(parts[i].pid.load()) + " publishes it");
            }
          }
          ParticipantEntry* carried = nullptr;  // ours, registered by the replacing publisher
          if (r.follow_index < kMaxParticipants) {
            ParticipantEntry& c = parts[r.follow_index];
            if (c.carried.load() != 0 && c.pid.load() == std::uint32_t(self_pid()) &&
                c.start_ticks.load() == self_start_ticks() &&
                c.registered_ns.load() == r.follow_registered_ns)
              carried = &c;
          }
          std::uint32_t index = kMaxParticipants;
          for (std::uint32_t i = 0; i < kMaxParticipants && !carried; ++i) {
            if (parts[i].pid.load(std::memory_order_relaxed) == 0) {
              index = i;
              break;
            }
          }
          if (index == kMaxParticipants && !carried)
            return fail(Error::kNoSlot, "topic '" + r.topic + "' already has " +
                                            std::to_string(kMaxParticipants) +
                                            " participants (the most a segment holds)");
          if (!m->still_linked()) {
            retry = true;  // unlinked by its last participant while we opened it
          } else if (carried) {
            // Already counted (and, if reliable, protecting) since the replacement: adopt it.
            if (carried->kind.load() != r.kind) {
              carried->kind.store(r.kind, std::memory_order_seq_cst);
              reclaim_dead_locked(m->v);  // recounts reliable_count
            }
            *start_seq = carried->read_seq.load(std::memory_order_acquire);
            carried->carried.store(0, std::memory_order_seq_cst);
            att->map = m;
            att->index = r.follow_index;
            att->kind = r.kind;
            att->pid = std::uint32_t(self_pid());
            att->registered_ns = carried->registered_ns.load();
          } else {
            std::uint64_t head = h->head.load(std::memory_order_acquire);
            std::uint64_t start = head + 1;
            if (r.history > 0) start = head >= r.history ? head - r.history + 1 : 1;
            *start_seq = start;
            ParticipantEntry& e = parts[index];
            e.kind.store(r.kind, std::memory_order_relaxed);
            e.start_ticks.store(self_start_ticks(), std::memory_order_relaxed);
            e.read_seq.store(start, std::memory_order_relaxed);
            e.registered_ns.store(wall_ns(), std::memory_order_relaxed);
            e.sleeping.store(0, std::memory_order_relaxed);
            e.carried.store(0, std::memory_order_relaxed);
            e.pid.store(std::uint32_t(self_pid()), std::memory_order_seq_cst);
            if (r.kind == kKindReliableSubscriber)
              h->reliable_count.fetch_add(1, std::memory_order_seq_cst);
            if (r.kind == kKindPublisher) h->provisional.store(0);
            att->map = m;
            att->index = index;
            att->kind = r.kind;
            att->pid = std::uint32_t(self_pid());
            att->registered_ns = e.registered_ns.load(std::memory_order_relaxed);
          }
        }
      }
    }
    if (retry) continue;
    return att;
  }
  return fail(Error::kSystem, "topic '" + r.topic + "': could not open segment " + shm_name +
                                  " (it kept disappearing)");
}

}  // namespace argraph::bus::detail
