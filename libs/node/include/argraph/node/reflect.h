#pragma once
// Messages of any registered type through FlatBuffers reflection (the binary schemas of the
// msgs registry): verification of untrusted bytes, JSON text for `argraph topic echo`, and
// JSON to FlatBuffer for `argraph topic pub`.
//
// JSON produced: one object per table with fields in declaration order; scalars always
// (their default when absent), absent strings/tables/vectors left out; enums by name
// ("RUNNING"); 64-bit integers as numbers; non-finite floats as the strings "nan", "inf",
// "-inf"; vectors of scalars longer than JsonOptions::max_elements summarised as the string
// "<N bytes>" (byte vectors) or "<N elements>".
//
// Thread-safety: pure functions. Failure: kUnknownType for a type the registry lacks,
// kMalformed for bytes that fail verification or JSON that does not parse (with the
// parser's message).

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <argraph/msgs/types.h>
#include <argraph/node/error.h>

namespace argraph::node {

struct JsonOptions {
  /// Vectors of scalars longer than this are summarised ("<921600 bytes>").
  std::size_t max_elements = 32;
  /// Spaces per nesting level; 0 prints one line.
  int indent = 0;
};

/// Checks `bytes` against the type's binary schema with flatbuffers::Verifier.
NodeResult<void> verify_message(const msgs::TypeInfo& type, std::span<const std::byte> bytes);

/// Verifies, then renders the message as JSON.
NodeResult<std::string> message_to_json(const msgs::TypeInfo& type,
                                        std::span<const std::byte> bytes,
                                        const JsonOptions& options = {});

/// Parses JSON (flatc's JSON dialect: field names, enum names, nested tables and vectors)
/// into a finished FlatBuffer of the type.
NodeResult<std::vector<std::uint8_t>> message_from_json(const msgs::TypeInfo& type,
                                                        std::string_view json);

}  // namespace argraph::node
