#pragma once
// OS helpers of the bus: shm segment files, robust process-shared mutexes, futexes, process
// liveness. Internal to libs/bus.

#include <pthread.h>
#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <string>
#include <string_view>

namespace argraph::bus::detail {

/// "argraph.<graph>." : the prefix of every segment file of a graph under /dev/shm.
std::string segment_prefix(std::string_view graph);
/// The shm name ("/argraph.<graph>.<escaped topic>") of a topic.
std::string segment_name(std::string_view graph, std::string_view topic);
/// Percent-escapes every byte outside [A-Za-z0-9_-] (so '/' -> "%2F", '.' -> "%2E").
std::string escape_topic(std::string_view topic);
std::string unescape_topic(std::string_view escaped);
/// Checks a graph name ([A-Za-z0-9_-]{1,64}); on failure returns a reason.
bool check_graph(std::string_view graph, std::string* why);
/// Checks a topic name: starts with '/', [A-Za-z0-9_./-], no empty component, <= 200 bytes.
bool check_topic(std::string_view topic, std::string* why);

/// Initialises a robust, process-shared mutex in shared memory.
void init_shared_mutex(pthread_mutex_t* m);
/// Locks a robust mutex; recovers it (pthread_mutex_consistent) when its owner died and then
/// returns true so the caller may repair what the owner left half done.
bool lock_robust(pthread_mutex_t* m);
void unlock_robust(pthread_mutex_t* m);

struct RobustGuard {
  explicit RobustGuard(pthread_mutex_t* m) : m_(m) { owner_died = lock_robust(m_); }
  ~RobustGuard() { unlock_robust(m_); }
  RobustGuard(const RobustGuard&) = delete;
  RobustGuard& operator=(const RobustGuard&) = delete;
  bool owner_died = false;

 private:
  pthread_mutex_t* m_;
};

/// FUTEX_WAIT (shared) while *word == expected, up to timeout_ns (< 0: forever).
/// Returns 0 when woken or the value differed, ETIMEDOUT, or EINTR.
int futex_wait(std::atomic<std::uint32_t>* word, std::uint32_t expected, std::int64_t timeout_ns);
/// FUTEX_WAKE (shared) of up to n waiters.
void futex_wake(std::atomic<std::uint32_t>* word, int n);

struct WaitvEntry {
  std::atomic<std::uint32_t>* word;
  std::uint32_t expected;
};
/// futex_waitv (Linux >= 5.16) on several words up to timeout_ns (< 0: forever). Returns 0
/// when woken / a value differed, ETIMEDOUT, EINTR, or ENOSYS when the kernel lacks it.
int futex_waitv(const WaitvEntry* entries, std::size_t n, std::int64_t timeout_ns);

/// starttime (clock ticks since boot, field 22 of /proc/<pid>/stat), 0 when unreadable.
std::uint64_t process_start_ticks(pid_t pid);
/// The calling process's pid and starttime (cached; refreshed after fork()).
pid_t self_pid();
std::uint64_t self_start_ticks();
/// True when the process exists (kill(pid, 0) succeeds or says EPERM) and, when
/// start_ticks != 0, it is the same process (same starttime: guards against pid reuse).
bool process_alive(std::uint32_t pid, std::uint64_t start_ticks);

/// Wall time and monotonic time in ns.
std::int64_t wall_ns();
std::int64_t mono_ns();

/// strerror text of errno value e.
std::string errno_text(int e);

}  // namespace argraph::bus::detail
