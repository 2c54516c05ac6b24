// External 6-DOF tracker recordings read by the tracker node: MCAP files written with our
// bag writer (foxglove.FrameTransforms and foxglove.FrameTransform channels), CSV files.
#include "external_poses.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include <argraph/bag/mcap_writer.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/MarkerDetections_generated.h>
#include <argraph/msgs/types.h>

namespace argraph::tracker {
namespace {

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("argraph_" + std::to_string(getpid()) + "_" + name))
      .string();
}

scene::Pose at_x(double x) {
  scene::Pose T = scene::Pose::Identity();
  T.translation() = Eigen::Vector3d(x, 0.1, 0.5);
  return T;
}

template <class T>
std::uint16_t add_channel(bag::McapWriter& w, const std::string& topic) {
  const auto& ti = msgs::type_info<T>();
  auto sid = w.add_schema(ti.name, "flatbuffer", ti.bfbs);
  EXPECT_TRUE(sid) << sid.error().message;
  auto cid = w.add_channel(topic, "flatbuffer", *sid, {});
  EXPECT_TRUE(cid) << cid.error().message;
  return *cid;
}

std::vector<std::uint8_t> transforms_msg(const std::string& parent, const std::string& child,
                                         double x, std::int64_t stamp_ns) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<flatbuffers::Offset<foxglove::FrameTransform>> tfs = {
      convert::build_transform(b, at_x(x), parent, child, stamp_ns)};
  b.Finish(foxglove::CreateFrameTransformsDirect(b, &tfs));
  return {b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()};
}

// A recording: 10 readings of "wand" on /external/tf (FrameTransforms), 5 of "probe" on
// /probe (single FrameTransform), and marker detections that are not poses.
std::string write_recording(const std::string& name, bool close = true) {
  const std::string path = temp_path(name);
  bag::WriterOptions o;
  o.chunk_size_bytes = 512;  // several chunks, so a truncated file keeps the first ones
  auto w = bag::McapWriter::open(path, o);
  EXPECT_TRUE(w) << w.error().message;
  const auto tf_ch = add_channel<foxglove::FrameTransforms>(*w, "/external/tf");
  const auto one_ch = add_channel<foxglove::FrameTransform>(*w, "/probe");
  const auto mk_ch = add_channel<argraph::MarkerDetections>(*w, "/markers");
  for (int i = 0; i < 10; ++i) {
    const std::int64_t stamp = 2000000000LL + i * 50000000LL;
    const auto data = transforms_msg("tracker_base", "wand", 0.01 * i, stamp);
    EXPECT_TRUE(w->write_message(tf_ch, i, stamp + 1000, stamp + 1000, data));
    if (i % 2 == 0) {
      flatbuffers::FlatBufferBuilder b;
      b.Finish(convert::build_transform(b, at_x(-0.1 * i), "world", "probe", stamp + 10));
      EXPECT_TRUE(w->write_message(one_ch, i, stamp + 2000, stamp + 2000,
                                   {b.GetBufferPointer(), b.GetSize()}));
    }
    flatbuffers::FlatBufferBuilder mb;
    mb.Finish(
        argraph::CreateMarkerDetectionsDirect(mb, std::uint64_t(stamp), "cam", "DICT_6X6_250"));
    EXPECT_TRUE(w->write_message(mk_ch, i, stamp, stamp, {mb.GetBufferPointer(), mb.GetSize()}));
  }
  if (close) {
    EXPECT_TRUE(w->close());
  }
  return path;
}

TEST(ExternalPoses, McapTransformsOfEveryPoseChannelAreReadInStampOrder) {
  const auto path = write_recording("all.mcap");
  auto r = read_external_poses(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->warnings.empty());
  ASSERT_EQ(r->poses.size(), 15u);
  for (size_t i = 1; i < r->poses.size(); ++i)
    EXPECT_LE(r->poses[i - 1].stamp_ns, r->poses[i].stamp_ns);
  int wands = 0, probes = 0;
  for (const auto& p : r->poses) {
    if (p.child_frame == "wand") {
      EXPECT_EQ(p.parent_frame, "tracker_base");
      EXPECT_EQ(p.stamp_ns, 2000000000LL + wands * 50000000LL);  // the transform's own stamp
      EXPECT_NEAR(p.T_world_child.translation().x(), 0.01 * wands, 1e-12);
      ++wands;
    } else {
      EXPECT_EQ(p.child_frame, "probe");
      EXPECT_EQ(p.parent_frame, "world");
      EXPECT_NEAR(p.T_world_child.translation().x(), -0.2 * probes, 1e-12);
      ++probes;
    }
  }
  EXPECT_EQ(wands, 10);
  EXPECT_EQ(probes, 5);
}

TEST(ExternalPoses, TopicSelectsOneChannel) {
  const auto path = write_recording("topic.mcap");
  auto r = read_external_poses(path, "/probe");
  std::filesystem::remove(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->poses.size(), 5u);
  for (const auto& p : r->poses) EXPECT_EQ(p.child_frame, "probe");
}

TEST(ExternalPoses, McapWithoutPosesNamesItsChannels) {
  const auto path = write_recording("none.mcap");
  auto r = read_external_poses(path, "/nothing");
  std::filesystem::remove(path);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ExternalPosesError::kParse);
  EXPECT_NE(r.error().message.find("/markers (argraph.MarkerDetections)"), std::string::npos)
      << r.error().message;
  EXPECT_NE(r.error().message.find("on /nothing"), std::string::npos) << r.error().message;
}

TEST(ExternalPoses, TruncatedMcapGivesTheReadingsBeforeTheDamageAndSaysSo) {
  // A recorder killed mid-file: cut the file at every 2 % of its length. Each cut is read
  // without a crash; one that falls among the chunks gives some readings and a warning.
  const auto path = write_recording("cut.mcap");
  const auto size = std::filesystem::file_size(path);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(path);
  int partial = 0;
  for (int pct = 98; pct >= 2; pct -= 2) {
    const std::string cut = temp_path("cut" + std::to_string(pct) + ".mcap");
    std::ofstream(cut, std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(size * pct / 100));
    auto r = read_external_poses(cut);
    std::filesystem::remove(cut);
    if (!r) {  // nothing before the damage: an error that names the file
      EXPECT_NE(r.error().message.find(cut), std::string::npos) << r.error().message;
      continue;
    }
    ASSERT_FALSE(r->warnings.empty()) << pct << " %";
    EXPECT_NE(r->warnings[0].find("damage"), std::string::npos) << r->warnings[0];
    if (r->poses.size() < 15) ++partial;
  }
  EXPECT_GT(partial, 0);
}

TEST(ExternalPoses, CsvIsStillRead) {
  const auto path = temp_path("poses.csv");
  {
    std::ofstream f(path);
    f << "stamp_ns,child_frame,x,y,z,qx,qy,qz,qw\n1000,pointer,0.1,0,0.5,0,0,0,1\n2000,pointer,0.2,"
         "0,0.5,0,0,0,1\n";
  }
  auto r = read_external_poses(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->poses.size(), 2u);
  EXPECT_TRUE(r->poses[0].parent_frame.empty());
  EXPECT_NEAR(r->poses[1].T_world_child.translation().x(), 0.2, 1e-12);
}

TEST(ExternalPoses, MissingFileIsAnIoError) {
  auto r = read_external_poses(temp_path("absent.mcap"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ExternalPosesError::kIo);
}

}  // namespace
}  // namespace argraph::tracker
