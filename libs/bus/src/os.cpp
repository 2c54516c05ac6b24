#include "os.h"

#include <linux/futex.h>
#include <signal.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>

namespace argraph::bus::detail {

namespace {
bool plain_char(unsigned char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-';
}
int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}
timespec to_timespec(std::int64_t ns) {
  timespec ts{};
  ts.tv_sec = time_t(ns / 1000000000LL);
  ts.tv_nsec = long(ns % 1000000000LL);
  return ts;
}
}  // namespace

std::string segment_prefix(std::string_view graph) {
  std::string out = "argraph.";
  out.append(graph);
  out.push_back('.');
  return out;
}

std::string escape_topic(std::string_view topic) {
  static const char* kHex = "0123456789ABCDEF";
  std::string out;
  out.reserve(topic.size() * 3);
  for (unsigned char c : topic) {
    if (plain_char(c)) {
      out.push_back(char(c));
    } else {
      out.push_back('%');
      out.push_back(kHex[c >> 4]);
      out.push_back(kHex[c & 15]);
    }
  }
  return out;
}

std::string unescape_topic(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size()) {
      int hi = hex_value(s[i + 1]);
      int lo = hex_value(s[i + 2]);
      if (hi >= 0 && lo >= 0) {
        out.push_back(char(hi * 16 + lo));
        i += 2;
        continue;
      }
    }
    out.push_back(s[i]);
  }
  return out;
}

std::string segment_name(std::string_view graph, std::string_view topic) {
  std::string out = "/";
  out.append(segment_prefix(graph));
  out.append(escape_topic(topic));
  return out;
}

bool check_graph(std::string_view graph, std::string* why) {
  if (graph.empty() || graph.size() > 64) {
    *why = "graph name '" + std::string(graph) + "' must have 1 to 64 characters";
    return false;
  }
  for (unsigned char c : graph) {
    if (!plain_char(c)) {
      *why = "graph name '" + std::string(graph) +
             "' may contain only letters, digits, '_' and '-'";
      return false;
    }
  }
  return true;
}

bool check_topic(std::string_view topic, std::string* why) {
  std::string t(topic);
  if (topic.empty() || topic[0] != '/') {
    *why = "topic '" + t + "' must start with '/'";
    return false;
  }
  if (topic.size() > 200) {
    *why = "topic '" + t.substr(0, 40) + "...' is longer than 200 characters";
    return false;
  }
  if (topic.size() > 1 && topic.back() == '/') {
    *why = "topic '" + t + "' must not end with '/'";
    return false;
  }
  if (topic.size() == 1) {
    *why = "topic '/' needs a name after '/'";
    return false;
  }
  for (std::size_t i = 0; i < topic.size(); ++i) {
    unsigned char c = topic[i];
    if (!plain_char(c) && c != '/' && c != '.') {
      *why = "topic '" + t + "' may contain only letters, digits, '_', '-', '.' and '/'";
      return false;
    }
    if (c == '/' && i + 1 < topic.size() && topic[i + 1] == '/') {
      *why = "topic '" + t + "' has an empty component ('//')";
      return false;
    }
  }
  return true;
}

void init_shared_mutex(pthread_mutex_t* m) {
  pthread_mutexattr_t attr;
  pthread_mutexattr_init(&attr);
  pthread_mutexattr_setpshared(&attr, PTHREAD_PROCESS_SHARED);
  pthread_mutexattr_setrobust(&attr, PTHREAD_MUTEX_ROBUST);
  pthread_mutex_init(m, &attr);
  pthread_mutexattr_destroy(&attr);
}

bool lock_robust(pthread_mutex_t* m) {
  int rc = pthread_mutex_lock(m);
  if (rc == EOWNERDEAD) {
    pthread_mutex_consistent(m);
    return true;
  }
  if (rc != 0) {
    // ENOTRECOVERABLE cannot happen (we always make it consistent); EDEADLK would be a bug.
    std::fprintf(stderr, "argraph::bus: pthread_mutex_lock failed: %s\n", std::strerror(rc));
    std::abort();
  }
  return false;
}

void unlock_robust(pthread_mutex_t* m) { pthread_mutex_unlock(m); }

int futex_wait(std::atomic<std::uint32_t>* word, std::uint32_t expected, std::int64_t timeout_ns) {
  timespec ts{};
  timespec* tsp = nullptr;
  if (timeout_ns >= 0) {
    ts = to_timespec(timeout_ns);
    tsp = &ts;
  }
  long rc = syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAIT, expected, tsp,
                    nullptr, 0);
  if (rc == 0) return 0;
  if (errno == EAGAIN) return 0;
  return errno;
}

void futex_wake(std::atomic<std::uint32_t>* word, int n) {
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAKE, n, nullptr, nullptr, 0);
}

namespace {
struct KernelWaitv {  // struct futex_waitv of linux/futex.h (kernel >= 5.16)
  std::uint64_t val;
  std::uint64_t uaddr;
  std::uint32_t flags;
  std::uint32_t reserved;
};
constexpr long kSysFutexWaitv = 449;
constexpr std::uint32_t kFutex2SizeU32 = 0x02;
}  // namespace

int futex_waitv(const WaitvEntry* entries, std::size_t n, std::int64_t timeout_ns) {
  KernelWaitv w[128];
  if (n > 128) return EINVAL;
  for (std::size_t i = 0; i < n; ++i) {
    w[i].val = entries[i].expected;
    w[i].uaddr = reinterpret_cast<std::uint64_t>(entries[i].word);
    w[i].flags = kFutex2SizeU32;  // shared (no FUTEX2_PRIVATE): words live in shm
    w[i].reserved = 0;
  }
  timespec ts{};
  timespec* tsp = nullptr;
  if (timeout_ns >= 0) {
    ts = to_timespec(mono_ns() + timeout_ns);  // absolute, CLOCK_MONOTONIC
    tsp = &ts;
  }
  long rc = syscall(kSysFutexWaitv, w, (unsigned)n, 0u, tsp, CLOCK_MONOTONIC);
  if (rc >= 0) return 0;
  if (errno == EAGAIN) return 0;
  return errno;
}

namespace {
// Reads /proc/<pid>/stat once: the state letter (field 3) and starttime (field 22).
bool read_proc_stat(pid_t pid, char* state, std::uint64_t* start_ticks) {
  char path[64];
  std::snprintf(path, sizeof path, "/proc/%d/stat", int(pid));
  FILE* f = std::fopen(path, "re");
  if (!f) return false;
  char buf[1024];
  std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  buf[n] = 0;
  // The command name (field 2) is in parentheses and may contain spaces: skip to the last ')'.
  char* p = std::strrchr(buf, ')');
  if (!p) return false;
  ++p;
  int field = 2;
  char* save = nullptr;
  *start_ticks = 0;
  for (char* tok = strtok_r(p, " ", &save); tok; tok = strtok_r(nullptr, " ", &save)) {
    ++field;
    if (field == 3) *state = tok[0];
    if (field == 22) {
      *start_ticks = std::strtoull(tok, nullptr, 10);
      return true;
    }
  }
  return false;
}
}  // namespace

std::uint64_t process_start_ticks(pid_t pid) {
  char state = 0;
  std::uint64_t ticks = 0;
  return read_proc_stat(pid, &state, &ticks) ? ticks : 0;
}

pid_t self_pid() { return getpid(); }

std::uint64_t self_start_ticks() { return process_start_ticks(getpid()); }

bool process_alive(std::uint32_t pid, std::uint64_t start_ticks) {
  if (pid == 0) return false;
  if (kill(pid_t(pid), 0) != 0 && errno == ESRCH) return false;
  char state = 0;
  std::uint64_t now = 0;
  if (!read_proc_stat(pid_t(pid), &state, &now)) {
    // /proc unreadable (hidepid, another namespace) or the process just exited.
    return !(kill(pid_t(pid), 0) != 0 && errno == ESRCH);
  }
  if (state == 'Z' || state == 'X') return false;  // a zombie never touches the segment again
  if (start_ticks != 0 && now != 0 && now != start_ticks) return false;  // pid reused
  return true;
}

std::int64_t wall_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::string errno_text(int e) { return std::strerror(e); }

}  // namespace argraph::bus::detail
