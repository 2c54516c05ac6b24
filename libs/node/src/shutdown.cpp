#include <argraph/node/shutdown.h>

#include <signal.h>

#include <atomic>
#include <mutex>

namespace argraph::node {
namespace {

// Process-global by nature: a signal handler can only reach static storage.
std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void on_shutdown_signal(int sig) { g_signal.store(sig, std::memory_order_relaxed); }

}  // namespace

void install_shutdown_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction sa {};
    sa.sa_handler = on_shutdown_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: blocking calls return EINTR and the loop looks
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
  });
}

bool shutdown_requested() { return g_signal.load(std::memory_order_relaxed) != 0; }

int shutdown_signal() { return g_signal.load(std::memory_order_relaxed); }

}  // namespace argraph::node
