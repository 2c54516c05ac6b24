#include <gtest/gtest.h>

#include <argraph/msgs/all.h>
#include <argraph/node/reflect.h>

namespace argraph::node {
namespace {

std::vector<std::byte> bytes_of(flatbuffers::FlatBufferBuilder& fbb) {
  auto s = std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize()));
  return {s.begin(), s.end()};
}

TEST(Reflect, JsonHasFieldsInOrderWithStructsEnumsAndSummarisedBytes) {
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<std::uint8_t> px(1000, 9);
  foxglove::Time t(5, 6);
  fbb.Finish(foxglove::CreateRawImageDirect(fbb, &t, "left", 10, 100, "mono8", 10, &px));
  auto json = message_to_json(msgs::type_info<foxglove::RawImage>(), bytes_of(fbb));
  ASSERT_TRUE(json) << json.error().message;
  EXPECT_EQ(*json,
            "{\"timestamp\":{\"sec\":5,\"nsec\":6},\"frame_id\":\"left\",\"width\":10,"
            "\"height\":100,\"encoding\":\"mono8\",\"step\":10,\"data\":\"<1000 bytes>\"}");
}

TEST(Reflect, ShortVectorsAndEnumsArePrinted) {
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<flatbuffers::Offset<argraph::TopicStats>> topics{argraph::CreateTopicStatsDirect(
      fbb, "/a", "argraph.Clock", argraph::TopicDirection::SUBSCRIBE, 3, 1, 0, 2.5)};
  fbb.Finish(argraph::CreateNodeStatusDirect(fbb, 42, "/relay", 7, argraph::NodeState::RUNNING,
                                             &topics, 0.25, ""));
  auto json = message_to_json(msgs::type_info<argraph::NodeStatus>(), bytes_of(fbb));
  ASSERT_TRUE(json) << json.error().message;
  EXPECT_NE(json->find("\"node\":\"/relay\""), std::string::npos) << *json;
  EXPECT_NE(json->find("\"state\":\"RUNNING\""), std::string::npos) << *json;
  EXPECT_NE(json->find("\"direction\":\"SUBSCRIBE\""), std::string::npos) << *json;
  EXPECT_NE(json->find("\"rate_hz\":2.5"), std::string::npos) << *json;
  EXPECT_NE(json->find("\"mean_callback_ms\":0.25"), std::string::npos) << *json;
}

TEST(Reflect, JsonRoundTripsThroughTheParser) {
  const auto& ti = msgs::type_info<argraph::LockstepAck>();
  auto buf = message_from_json(ti, R"({node: "/a", topic: "/in", sequence: 18446744073709551615, stamp_ns: 5})");
  ASSERT_TRUE(buf) << buf.error().message;
  const auto* ack = flatbuffers::GetRoot<argraph::LockstepAck>(buf->data());
  EXPECT_EQ(ack->node()->str(), "/a");
  EXPECT_EQ(ack->sequence(), 18446744073709551615ull);
  auto json = message_to_json(ti, std::as_bytes(std::span(*buf)));
  ASSERT_TRUE(json);
  EXPECT_EQ(*json, R"({"node":"/a","topic":"/in","sequence":18446744073709551615,"stamp_ns":5})");
}

TEST(Reflect, BadJsonAndMalformedBytesAreErrorsNotCrashes) {
  const auto& ti = msgs::type_info<foxglove::RawImage>();
  auto bad = message_from_json(ti, "{width: \"wide\"}");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, Error::kMalformed);
  std::vector<std::byte> garbage(100, std::byte{0x7f});
  EXPECT_EQ(message_to_json(ti, garbage).error().code, Error::kMalformed);
  EXPECT_EQ(verify_message(ti, {}).error().code, Error::kMalformed);
}

TEST(Reflect, CorruptedBuffersNeverCrashTheDecoder) {
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<flatbuffers::Offset<argraph::TopicStats>> topics;
  for (int i = 0; i < 3; ++i)
    topics.push_back(argraph::CreateTopicStatsDirect(fbb, "/t", "argraph.Clock",
                                                     argraph::TopicDirection::PUBLISH, 1, 2, 3, 4));
  fbb.Finish(argraph::CreateNodeStatusDirect(fbb, 1, "/n", 2, argraph::NodeState::RUNNING,
                                             &topics, 0.5, "err"));
  const auto good = bytes_of(fbb);
  const auto& ti = msgs::type_info<argraph::NodeStatus>();
  std::uint32_t rng = 12345;
  auto next = [&] { return rng = rng * 1664525u + 1013904223u; };
  int decoded = 0, rejected = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    auto bad = good;
    if (trial % 3 == 0) bad.resize(next() % good.size());  // truncated
    for (int k = 0; k < 1 + int(next() % 4) && !bad.empty(); ++k)
      bad[next() % bad.size()] = std::byte(next() & 0xff);  // flipped bytes
    auto json = message_to_json(ti, bad);
    if (json) {
      ++decoded;
    } else {
      EXPECT_EQ(json.error().code, Error::kMalformed);
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);
  EXPECT_EQ(decoded + rejected, 2000);
}

}  // namespace
}  // namespace argraph::node
