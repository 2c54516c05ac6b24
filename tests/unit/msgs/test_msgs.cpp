#include <gtest/gtest.h>

#include <set>

#include <argraph/msgs/all.h>
#include <flatbuffers/reflection.h>

namespace argraph::msgs {
namespace {

TEST(Msgs, EveryFoxgloveTypeIsRegisteredUnderItsWellKnownName) {
  for (const char* name : {"foxglove.RawImage", "foxglove.CameraCalibration",
                           "foxglove.FrameTransform", "foxglove.FrameTransforms",
                           "foxglove.SceneUpdate", "foxglove.PointCloud"}) {
    EXPECT_NE(find_type(name), nullptr) << name;
  }
  EXPECT_EQ(find_type("foxglove.NoSuchType"), nullptr);
}

TEST(Msgs, TypeInfoOfTemplateMatchesRegistry) {
  const TypeInfo& t = type_info<foxglove::RawImage>();
  EXPECT_EQ(t.name, "foxglove.RawImage");
  EXPECT_EQ(find_type("foxglove.RawImage"), &t);
}

TEST(Msgs, SchemaHashesDifferBetweenTypes) {
  std::set<std::uint64_t> hashes;
  for (const TypeInfo* t : all_types()) {
    EXPECT_NE(t->schema_hash, 0u) << t->name;
    hashes.insert(t->schema_hash);
  }
  EXPECT_EQ(hashes.size(), all_types().size());
}

TEST(Msgs, BinarySchemaNamesItsRootTable) {
  for (const TypeInfo* t : all_types()) {
    flatbuffers::Verifier v(t->bfbs.data(), t->bfbs.size());
    ASSERT_TRUE(reflection::VerifySchemaBuffer(v)) << t->name;
    const reflection::Schema* s = reflection::GetSchema(t->bfbs.data());
    ASSERT_NE(s->root_table(), nullptr) << t->name;
    EXPECT_EQ(s->root_table()->name()->string_view(), t->name);
  }
}

TEST(Msgs, RawImageRoundTripsThroughBuilderAndVerifier) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<std::uint8_t> px(12, 7);
  auto img = foxglove::CreateRawImageDirect(b, nullptr, "cam", 2, 2, "rgb8", 6, &px);
  b.Finish(img);
  flatbuffers::Verifier v(b.GetBufferPointer(), b.GetSize());
  ASSERT_TRUE(foxglove::VerifyRawImageBuffer(v));
  auto* r = foxglove::GetRawImage(b.GetBufferPointer());
  EXPECT_EQ(r->width(), 2u);
  EXPECT_EQ(r->encoding()->str(), "rgb8");
  EXPECT_EQ(r->data()->size(), 12u);
}

}  // namespace
}  // namespace argraph::msgs
