#pragma once
// Clean shutdown on SIGINT / SIGTERM.
//
// Signals are process-wide, so this is the one piece of process-global state of the node
// runtime: install_shutdown_handlers() makes SIGINT and SIGTERM set an async-signal-safe
// flag (and nothing else); executors and tools poll shutdown_requested() at least every
// poll period and return, so destructors run and segments are released.
//
// Thread-safety: all functions are thread-safe and idempotent.

namespace argraph::node {

/// Installs the SIGINT/SIGTERM handlers (once per process; later calls do nothing).
void install_shutdown_handlers();
/// True once SIGINT or SIGTERM arrived (after install_shutdown_handlers()).
bool shutdown_requested();
/// The signal that requested shutdown, 0 when none.
int shutdown_signal();

}  // namespace argraph::node
