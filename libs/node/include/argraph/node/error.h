#pragma once
// Errors of the node runtime (argraph::node). Every fallible call returns
// Result<T, node::Error> whose message names the input (parameter, topic, flag) and what was
// expected.

#include <argraph/core/expected.h>

namespace argraph::node {

enum class Error {
  kInvalidArgument,  // bad option, topic name, remap rule or command-line flag
  kUnknownParam,     // --param names a parameter the node did not declare
  kBadParam,         // a parameter value of the wrong type or out of its range
  kBus,              // the bus failed; the message carries the bus error
  kTooLarge,         // a message did not fit in its topic's slot
  kMalformed,        // bytes failed FlatBuffers verification
  kUnknownType,      // a type name that is not in the msgs registry
};

template <class T>
using NodeResult = Result<T, Error>;

/// A short name for the error code ("invalid argument", ...). Thread-safe.
const char* to_string(Error e);

}  // namespace argraph::node
