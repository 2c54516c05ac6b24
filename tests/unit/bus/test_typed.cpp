// type_id<T>() turns a registered message type into the bus TypeId.
#include <gtest/gtest.h>

#include <argraph/bus/typed.h>
#include <argraph/msgs/RawImage_generated.h>

namespace argraph::bus {
namespace {

TEST(BusTyped, TypeIdCarriesRegistryNameAndSchemaHash) {
  TypeId t = type_id<foxglove::RawImage>();
  EXPECT_EQ(t.name, "foxglove.RawImage");
  EXPECT_EQ(t.schema_hash, msgs::type_info<foxglove::RawImage>().schema_hash);
  EXPECT_NE(t.schema_hash, 0u);
}

}  // namespace
}  // namespace argraph::bus
