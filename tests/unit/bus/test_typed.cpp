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

namespace argraph::bus {
namespace {

TEST(BusTyped, VerifyMessageAcceptsBuiltBufferAndRejectsGarbage) {
  flatbuffers::FlatBufferBuilder fbb;
  auto enc = fbb.CreateString("rgb8");
  foxglove::RawImageBuilder b(fbb);
  b.add_width(2);
  b.add_height(1);
  b.add_encoding(enc);
  fbb.Finish(b.Finish());
  std::span<const std::byte> good(reinterpret_cast<const std::byte*>(fbb.GetBufferPointer()),
                                  fbb.GetSize());
  EXPECT_TRUE(verify_message<foxglove::RawImage>(good));
  std::vector<std::byte> bad(good.begin(), good.end());
  bad[0] = std::byte(0xff);  // root offset far out of bounds
  bad[1] = std::byte(0xff);
  EXPECT_FALSE(verify_message<foxglove::RawImage>(bad));
  EXPECT_FALSE(verify_message<foxglove::RawImage>(good.first(3)));
}

}  // namespace
}  // namespace argraph::bus
