#pragma once
// argraph::bus::type_id: the bus TypeId of a registered message type.
//
// Header-only; include it from code that links argraph::msgs (the bus library itself does
// not depend on the message registry). Thread-safe.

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

}  // namespace argraph::bus
