#pragma once
// argraph::bus::type_id / verify_message: the bus TypeId of a registered message type, and
// the FlatBuffers check of a received message.
//
// Header-only; include it from code that links argraph::msgs (the bus library itself does
// not depend on the message registry). Thread-safe.

#include <flatbuffers/flatbuffers.h>

#include <cstdint>
#include <span>
#include <string>

#include <argraph/bus/bus.h>
#include <argraph/msgs/types.h>

namespace argraph::bus {

/// The TypeId of a registry entry: its stable name and the hash of its binary schema.
inline TypeId type_id(const msgs::TypeInfo& info) {
  return TypeId{std::string(info.name), info.schema_hash};
}

/// The TypeId of a generated FlatBuffers root table T, e.g. type_id<foxglove::RawImage>().
template <class T>
TypeId type_id() {
  return type_id(msgs::type_info<T>());
}

/// True when `bytes` (e.g. Sample::data()) is a well-formed FlatBuffers buffer of root table
/// T (flatbuffers::Verifier: offsets in bounds, alignment, nesting depth). Use it on messages
/// from untrusted or crashed peers before reading them; never reads outside `bytes`.
template <class T>
bool verify_message(std::span<const std::byte> bytes) {
  flatbuffers::Verifier v(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  return v.VerifyBuffer<T>(nullptr);
}

}  // namespace argraph::bus
